"""What one vector step of RLlib sampling costs besides the env, part by part: the parts of
``ArrayEnvRunner``'s step on one batch of ``--envs`` observations, timed in a loop (CPU time,
median of ``--rounds`` rounds of ``--repeats`` calls), and one env's reset (a new plate and
track), the figures behind docs/benchmarks.md's "Ray" section. RLlib's own calls (the module's
forward pass, the action distribution) beside the plain actor's (``rllib_actor.PlainActor``,
what the runner calls for PPO's default module); timed alone, so without the cache misses
an env step between them causes in the runner's loop.

    .venv/bin/python scripts/rllib_step_cost.py --out docs/results/rllib_step_cost.json

The runner is ``scripts/ray_scaling.py``'s (obs ``ft``, residual actions, domain randomisation,
one Rust thread, the batched observation filter, PPO's 64 x 64 module), built in this process
(no Ray workers), one torch thread. Needs the ``[ray]`` extra.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from ray_scaling import ENV_KW


def _cpu_us(fn: Any, repeats: int, rounds: int) -> float:
    """Median over rounds of the CPU µs per call of ``fn``."""
    per_call = []
    for _ in range(rounds):
        c = time.process_time()
        for _ in range(repeats):
            fn()
        per_call.append((time.process_time() - c) / repeats * 1e6)
    return float(np.median(per_call))


def measure(envs: int, repeats: int, rounds: int) -> dict[str, float]:
    import torch
    from ray.rllib.core.columns import Columns

    from tactile_gym.distributed.rllib_config import algorithm_config, plan_rllib
    from tactile_gym.distributed.rllib_runner import ArrayEnvRunner

    torch.set_num_threads(1)
    plan = plan_rllib(
        "ppo", "tactile_gym/NutTrack-v0", ENV_KW, timesteps=0, num_env_runners=0,
        num_envs_per_runner=envs, seed=0,
    )  # fmt: skip
    runner = ArrayEnvRunner(config=algorithm_config(dataclasses.replace(plan, normalize_obs=True)))
    runner.sample(num_timesteps=256, explore=True)
    state: Any = runner._array_state
    obs = state["obs"]
    module: Any = runner.module
    module.eval()
    torch.distributions.Distribution.set_default_validate_args(False)
    batch = {Columns.OBS: torch.from_numpy(obs)}
    dist_cls = module.get_exploration_action_dist_cls()
    with torch.inference_mode():
        inputs = module._forward_exploration(batch, t=0)[Columns.ACTION_DIST_INPUTS]

        def distribution() -> None:
            dist = dist_cls.from_logits(inputs)
            dist.logp(dist.sample())

        actor: Any = runner._actor
        out = {
            "forward_us": _cpu_us(lambda: module._forward_exploration(batch, t=0), repeats, rounds),
            "distribution_us": _cpu_us(distribution, repeats, rounds),
            "plain_explore_us": _cpu_us(lambda: actor.explore(batch[Columns.OBS]), repeats, rounds),
        }
    out["filter_us"] = _cpu_us(lambda: runner._normalised(obs), repeats, rounds)
    out["act_us"] = _cpu_us(lambda: runner._act(obs, True, 0), repeats, rounds)
    base: Any = runner.env.env  # type: ignore[union-attr]
    mask = np.zeros(envs, bool)
    mask[0] = True
    out["one_env_reset_ms"] = (
        _cpu_us(lambda: base.reset(options={"reset_mask": mask}), 5, rounds) / 1e3
    )
    return out


def main() -> None:
    from tactile_gym.fileio import atomic_write_text
    from tactile_gym.reporting import git_commit, machine_info

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/results/rllib_step_cost.json"))
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--repeats", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # RLlib's deprecation notices
        parts = measure(args.envs, args.repeats, args.rounds)
    m = machine_info()
    result = {
        "command": f"python scripts/rllib_step_cost.py --out {args.out} --envs {args.envs} "
        f"--repeats {args.repeats} --rounds {args.rounds}",
        "git_commit": git_commit(short=False),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "env": ENV_KW,
        "envs": args.envs,
        "cpu_per_call": parts,
    }
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    for k, v in parts.items():
        print(f"{k}: {v:,.1f}")


if __name__ == "__main__":
    main()
