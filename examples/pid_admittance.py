"""The paper's PID variable-admittance controller (Eq. 25-26) holding 2 N on
tactile_gym/NutTrack-v0, driven step by step through the Gymnasium API.

The controller sees the observed force of the chosen mode (``--obs ft``: the delayed, noisy F/T
sensor; ``--obs oracle``: the true force) and commands a normal velocity, which becomes the
velocity-mode action ``command / task.max_action_velocity_m_s`` (0.1 m/s). ``tactile-gym run``
does the same loop in Rust.

Run: python examples/pid_admittance.py [--obs oracle|ft] [--speed-pct 2] [--seed 0]
"""

import argparse

import gymnasium as gym
import numpy as np

import tactile_gym  # noqa: F401  (registers the envs)
from tactile_gym.controllers import Controller


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--obs", choices=("oracle", "ft"), default="oracle")
    parser.add_argument("--speed-pct", type=float, default=2.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = gym.make("tactile_gym/NutTrack-v0", obs_mode=args.obs, speed_pct=args.speed_pct)
    base = env.unwrapped
    law = Controller("pid-va")
    v_max = base.episode_config["task"]["max_action_velocity_m_s"]
    fd, dt = base.desired_force_n, base.control_dt

    obs, info = env.reset(seed=args.seed)
    errors = []
    while True:
        command = law.command(float(obs[2]), fd, dt)  # obs[2]: the observed normal force, N
        obs, reward, terminated, truncated, info = env.step(
            np.array([np.clip(command / v_max, -1.0, 1.0)])
        )
        errors.append(abs(info["force_true"][2] - fd))
        if terminated or truncated:
            break
    env.close()
    end = "terminated" if terminated else "end of track"
    print(f"PID-VA, obs {args.obs}, {base.speed_mm_s:g} mm/s: {len(errors)} steps ({end})")
    print(f"mean |F - Fd| = {np.mean(errors):.3f} N")


if __name__ == "__main__":
    main()
