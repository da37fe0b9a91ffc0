"""What one vector step of RLlib sampling costs besides the env, part by part: the parts of
``ArrayEnvRunner``'s step on one batch of ``--envs`` observations, timed in a loop (CPU time,
median of ``--rounds`` rounds of ``--repeats`` calls), and one env's reset (a new plate and
track), the figures behind docs/benchmarks.md's "Ray" section. RLlib's own calls (the module's
forward pass, the action distribution) beside the plain actor's (``rllib_actor.PlainActor``,
what the runner calls for PPO's default module); timed alone, so without the cache misses
an env step between them causes in the runner's loop. And the same parts inside that loop: the
wall µs per vector step of the action step, the filter, the env's step, the episode building
and the rest of the loop, from perf counters around each during ``--loop-steps`` sampled env
steps (median of ``--rounds`` ``sample()`` calls).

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


def in_loop(runner: Any, steps: int, rounds: int) -> dict[str, float]:
    """Wall µs per vector step of each part of ``runner.sample(num_timesteps=steps)``, timed
    by wrapping the runner's methods (median over ``rounds`` calls)."""
    base: Any = runner.env.env
    parts = {"act": (runner, "_act"), "filter": (runner, "_normalised"),
             "env_step": (base, "step"), "episodes": (runner, "_episodes")}  # fmt: skip
    spent = dict.fromkeys(parts, 0)

    def timed(name: str, fn: Any) -> Any:
        def call(*a: Any, **k: Any) -> Any:
            t = time.perf_counter_ns()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter_ns() - t

        return call

    for name, (obj, attr) in parts.items():
        setattr(obj, attr, timed(name, getattr(obj, attr)))
    per_round: list[dict[str, float]] = []
    try:
        for _ in range(rounds):
            spent.update(dict.fromkeys(parts, 0))
            t0 = time.perf_counter_ns()
            episodes = runner.sample(num_timesteps=steps, explore=True)
            total = time.perf_counter_ns() - t0
            vec_steps = sum(len(e) for e in episodes) / runner.num_envs
            row = {f"{k}_us": v / vec_steps / 1e3 for k, v in spent.items()}
            row["rest_us"] = (total - sum(spent.values())) / vec_steps / 1e3
            per_round.append(row)
    finally:
        for obj, attr in parts.values():
            vars(obj).pop(attr, None)  # the class's method again
    return {k: float(np.median([r[k] for r in per_round])) for k in per_round[0]}


def measure(envs: int, repeats: int, rounds: int, loop_steps: int) -> dict[str, Any]:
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
    loop = in_loop(runner, loop_steps, rounds)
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
    return {"alone_cpu_per_call": out, "in_loop_wall_per_vector_step": loop}


def main() -> None:
    from tactile_gym.fileio import atomic_write_text
    from tactile_gym.reporting import run_header

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/results/rllib_step_cost.json"))
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--repeats", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--loop-steps", type=int, default=8192, help="env steps per in-loop round")
    args = p.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # RLlib's deprecation notices
        parts = measure(args.envs, args.repeats, args.rounds, args.loop_steps)
    result = {
        **run_header(
            f"python scripts/rllib_step_cost.py --out {args.out} --envs {args.envs} "
            f"--repeats {args.repeats} --rounds {args.rounds} --loop-steps {args.loop_steps}"
        ),
        "env": ENV_KW,
        "envs": args.envs,
        **parts,
    }
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    for group, values in parts.items():
        print(group + ": " + ", ".join(f"{k} {v:,.1f}" for k, v in values.items()))


if __name__ == "__main__":
    main()
