"""The native vector env's env steps/s and CPU time per env step against its ``threads``
(0: one per core; the Rust pool's workers and the lanes of the batched FFPM call), per
observation mode: how well the physics and the FFPM split over the cores.

    .venv/bin/python scripts/ffpm_vec_threads.py --out docs/results/ffpm_vec_threads.json

PID-VA on the estimate (residual mode, zero residual), reset with seed 0, 20 warm-up steps,
then the median of ``--repeats`` runs of ``--steps`` vector steps.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np


def bench(n_envs: int, mode: str, threads: int, steps: int, repeats: int) -> dict[str, float]:
    """Median env steps/s and CPU µs per env step (all threads of this process)."""
    from tactile_gym.vector import TactileForceVectorEnv

    env = TactileForceVectorEnv(n_envs, obs_mode=mode, action_mode="residual", threads=threads)
    env.reset(seed=0)
    a = np.zeros((n_envs, 1), np.float32)
    for _ in range(20):
        env.step(a)
    rates, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            env.step(a)
        rates.append(n_envs * steps / (time.perf_counter() - t0))
        cpu.append((time.process_time() - c0) * 1e6 / (n_envs * steps))
    env.close()
    rate, cpu_us = statistics.median(rates), statistics.median(cpu)
    return {"steps_per_s": rate, "cpu_us_per_step": cpu_us, "cores_busy": rate * cpu_us / 1e6}


def main() -> None:
    from tactile_gym.fileio import atomic_write_text
    from tactile_gym.reporting import git_commit, machine_info

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/results/ffpm_vec_threads.json"))
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--modes", nargs="+", default=["ffpm_ewrc", "ft"])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2, 0])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    rows = []
    for mode in args.modes:
        for threads in args.threads:
            r = bench(args.envs, mode, threads, args.steps, args.repeats)
            rows.append({"obs_mode": mode, "threads": threads, **r})
            print(
                f"{mode:10s} threads={threads}: {r['steps_per_s']:8,.0f} env steps/s, "
                f"{r['cpu_us_per_step']:6.1f} CPU µs / env step, {r['cores_busy']:.2f} cores busy"
            )
    import tactile_gym

    m = machine_info()
    result = {
        "command": "python scripts/ffpm_vec_threads.py "
        + " ".join(
            [
                f"--out {args.out}",
                f"--envs {args.envs}",
                "--modes",
                *args.modes,
                "--threads",
                *map(str, args.threads),
                f"--steps {args.steps}",
                f"--repeats {args.repeats}",
            ]
        ),  # fmt: skip
        "git_commit": git_commit(short=False),
        # the package that ran: another tree's (PYTHONPATH) when its commit is compared
        "package": str(Path(tactile_gym.__file__).parent),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "envs": args.envs,
        "rows": rows,
    }
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
