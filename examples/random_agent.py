"""A random agent on tactile_gym/NutTrack-v0 with the F/T observation: the floor any policy must
beat.

Run: python examples/random_agent.py [--steps N] [--seed S]
"""

import argparse

import gymnasium as gym
import numpy as np

import tactile_gym  # noqa: F401  (registers the envs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft", speed_pct=5)
    env.action_space.seed(args.seed)
    obs, info = env.reset(seed=args.seed)
    errors, episodes = [], 1
    for _ in range(args.steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        # Score on the true force, as the env's reward does.
        errors.append(abs(info["force_true"][2] - env.unwrapped.desired_force_n))
        if terminated or truncated:
            obs, info = env.reset()
            episodes += 1
    env.close()
    print(f"{args.steps} random steps over {episodes} episode(s)")
    print(f"mean |F - Fd| = {np.mean(errors):.3f} N")


if __name__ == "__main__":
    main()
