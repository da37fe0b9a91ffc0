"""SB3 PPO's rollout collection on the native vector env, measured as ``scripts/ray_scaling.py``
measures RLlib's env runners: env steps per CPU second, and the share of the process's CPU
time spent inside the vector env's own ``step`` (the same env work without the trainer around
it). The context for RLlib's "/ raw, same env work" column in docs/benchmarks.md ("Ray").

    .venv/bin/python scripts/sb3_sampling.py --out docs/results/sb3_sampling.json

The env and policy are ``train-policy``'s PPO setup from ``hyperparams/ppo.yml``: obs ``ft``,
residual actions, domain randomisation, seed 0, one Rust thread, ``VecNormalize`` on the
observation and reward, ``MlpPolicy`` 64 x 64 tanh with ``log_std_init=-1``, one torch thread.
Each round collects one PPO rollout of 8,192 env steps (``n_steps`` = 8,192 / envs) after one
warm-up rollout; the median of the rounds is reported. Needs the ``[train]`` extra.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

ENV_KW: dict[str, Any] = {
    "obs_mode": "ft",
    "action_mode": "residual",
    "domain_randomization": True,
    "threads": 1,
}
STEPS = 8192


def collect(num_envs: int, rounds: int) -> dict[str, Any]:
    """``rounds`` timed PPO rollouts on ``num_envs`` envs: env steps per CPU second and the
    vector env's share of the CPU time, per round."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from tactile_gym.sb3 import TactileForceSB3VecEnv

    torch.set_num_threads(1)
    raw = TactileForceSB3VecEnv("tactile_gym/NutTrack-v0", num_envs, **ENV_KW)
    env_cpu = [0.0]
    step_async, step_wait = raw.step_async, raw.step_wait

    def timed(fn: Any) -> Any:
        def call(*args: Any) -> Any:
            c = time.process_time()
            try:
                return fn(*args)
            finally:
                env_cpu[0] += time.process_time() - c

        return call

    raw.step_async, raw.step_wait = timed(step_async), timed(step_wait)  # type: ignore[method-assign]
    venv = VecNormalize(raw, norm_obs=True, norm_reward=True, gamma=0.99)
    model = PPO(
        "MlpPolicy", venv, n_steps=STEPS // num_envs, batch_size=256, seed=0, device="cpu",
        policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.0}, verbose=0,
    )  # fmt: skip
    _, callback = model._setup_learn(STEPS * (rounds + 1), None)
    callback.on_training_start(locals(), globals())
    out = []
    for r in range(rounds + 1):
        env_cpu[0] = 0.0
        c0 = time.process_time()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
        cpu = time.process_time() - c0
        if r > 0:  # the first rollout is the warm-up
            out.append({"steps": STEPS, "cpu_s": cpu, "env_cpu_s": env_cpu[0]})
    venv.close()
    return {
        "num_envs": num_envs,
        "rounds": out,
        "steps_per_cpu_s": float(np.median([x["steps"] / x["cpu_s"] for x in out])),
        "env_share_of_cpu": float(np.median([x["env_cpu_s"] / x["cpu_s"] for x in out])),
    }


def main() -> None:
    import os

    from tactile_gym.fileio import atomic_write_text
    from tactile_gym.reporting import run_header

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/results/sb3_sampling.json"))
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--envs", type=int, nargs="+", default=[8, 64])
    args = p.parse_args()
    load = os.getloadavg()[0]
    rows = [collect(n, args.rounds) for n in args.envs]
    result = {
        **run_header(
            f"python scripts/sb3_sampling.py --out {args.out} --rounds {args.rounds} "
            f"--envs {' '.join(map(str, args.envs))}"
        ),
        "load_avg_start": round(load, 2),
        "load_avg_end": round(os.getloadavg()[0], 2),
        "env": ENV_KW,
        "rows": rows,
    }
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    for r in rows:
        print(
            f"SB3 PPO, {r['num_envs']} envs: {r['steps_per_cpu_s']:,.0f} env steps per CPU s, "
            f"vector env {r['env_share_of_cpu']:.0%} of the CPU"
        )


if __name__ == "__main__":
    main()
