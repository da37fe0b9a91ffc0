"""``tactile-gym bench``: env steps per second, single and batched, per observation mode.

Measured: the single env from Python through ``gymnasium.make`` (with its checker and order
wrappers), the native vector env at 8 and 64 envs, the raw Rust ``VecEnv`` without the Python
wrapper, and a whole episode of the PID-VA controller in Rust. Every env runs in ``residual``
action mode with a zero residual, which is the PID variable-admittance law on the observed force:
the sensor holds 2 N along the whole nut track as under a real controller (physics out of
contact is cheaper, and an unstable policy would measure resets). Episodes run to their end and
reset. Prints a markdown table; with ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.fileio import atomic_write_text, check_writable

from .options import add_command, non_negative_int, positive_int

__all__ = ["add_parser", "run"]

MODES = ("oracle", "ft", "image")
VECTOR_SIZES = (8, 64)
ENV_ID = "tactile_gym/NutTrack-v0"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = add_command(
        subparsers, "bench", "measure env steps per second (single, vector, raw Rust)", __doc__
    )
    p.add_argument(
        "--steps", type=positive_int, default=3000, help="env steps per measurement (default 3000)"
    )
    p.add_argument(
        "--modes",
        nargs="+",
        choices=MODES,
        default=list(MODES),
        help="observation modes to measure",
    )
    sizes = "vector env sizes (default 8 64)"
    p.add_argument("--sizes", nargs="+", type=positive_int, default=list(VECTOR_SIZES), help=sizes)
    threads = "Rust pool threads of the vector envs (0: one per core)"
    p.add_argument("--threads", type=non_negative_int, default=0, help=threads)
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="also write the markdown table to this file (checked before the benchmark runs)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the results as one JSON object on the last line"
    )
    p.set_defaults(func=run)
    return p


ACTION_MODE = "residual"


def _timed(steps: int, body: Callable[[], int]) -> float:
    t0 = time.perf_counter()
    done = 0
    while done < steps:
        done += body()
    return done / (time.perf_counter() - t0)


def bench_single(mode: str, steps: int) -> float:
    import gymnasium as gym

    env = gym.make(ENV_ID, obs_mode=mode, action_mode=ACTION_MODE)
    env.reset(seed=0)
    action = np.zeros(1, dtype=np.float32)

    def body() -> int:
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
        return 1

    for _ in range(10):
        body()
    rate = _timed(steps, body)
    env.close()
    return rate


def bench_vector(mode: str, n: int, steps: int, threads: int) -> float:
    from tactile_gym.vector import TactileForceVectorEnv

    venv = TactileForceVectorEnv(n, obs_mode=mode, action_mode=ACTION_MODE, threads=threads)
    venv.reset(seed=0)
    actions = np.zeros((n, 1), dtype=np.float32)

    def body() -> int:
        venv.step(actions)
        return n

    for _ in range(3):
        body()
    rate = _timed(max(steps, 20 * n), body)
    venv.close()
    return rate


def bench_raw(n: int, steps: int, threads: int) -> float:
    from tactile_gym import _core

    core = _core.VecEnv(None, n, "ft", ACTION_MODE, threads)
    for i in range(n):
        core.reset_one(i, i)
    actions = np.zeros(n)

    def body() -> int:
        _, _, term, trunc, _ = core.step(actions)
        for i in np.flatnonzero(term | trunc):
            core.reset_one(int(i), int(i) + 1000)
        return n

    for _ in range(3):
        body()
    return _timed(max(steps, 20 * n), body)


def bench_rollout(steps: int) -> float:
    from tactile_gym import _core

    def body() -> int:
        return int(_core.rollout_controller(None, "pid-va", 0, "ft", max(steps, 200))["steps"])

    return _timed(steps, body)


def measure(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Every measurement ``args`` asks for, one row each, printed as it is taken."""
    rows: list[dict[str, Any]] = []

    def add(target: str, mode: str, envs: int, rate: float) -> None:
        rows.append(
            {
                "target": target,
                "obs": mode,
                "envs": envs,
                "steps_per_s": rate,
                "us_per_step": 1e6 / rate,
            }
        )
        print(f"  {target:<32} {mode:<7} {envs:>3} envs: {rate:>10.0f} steps/s", flush=True)

    for mode in args.modes:
        add("single env (gymnasium.make)", mode, 1, bench_single(mode, args.steps))
    for n in args.sizes:
        for mode in args.modes:
            rate = bench_vector(mode, n, args.steps, args.threads)
            add("vector env (TactileForceVectorEnv)", mode, n, rate)
    for n in args.sizes:
        add("raw Rust VecEnv (_core.VecEnv)", "ft", n, bench_raw(n, args.steps, args.threads))
    add("Rust PID-VA rollout (one episode)", "ft", 1, bench_rollout(args.steps))
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    table = ["| Target | Obs | Envs | Steps/s | µs/step |", "|---|---|---:|---:|---:|"]
    table += [
        f"| {r['target']} | {r['obs']} | {r['envs']} | {r['steps_per_s']:.0f} "
        f"| {r['us_per_step']:.1f} |"
        for r in rows
    ]
    return "\n".join(table)


def run(args: argparse.Namespace) -> int:
    import tactile_gym  # noqa: F401  (registers the ids)

    if args.out is not None:
        check_writable(args.out, "--out")
    machine = f"{os.cpu_count()} CPUs, {platform.machine()}, {args.steps} env steps each"
    print(
        f"tactile-gym bench on {platform.machine()} with {os.cpu_count()} CPUs, "
        f"{args.steps} env steps each"
    )
    rows = measure(args)
    table = markdown_table(rows)
    print()
    print(table)
    if args.out is not None:
        atomic_write_text(args.out, f"{machine}\n\n{table}\n")
        print(f"wrote {args.out}")
    if args.json:
        print(json.dumps({"cpu_count": os.cpu_count(), "steps": args.steps, "results": rows}))
    return 0
