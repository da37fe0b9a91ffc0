"""The native vector env's env steps/s and CPU time per env step against its ``threads``
(0: one per core; the Rust pool's workers and the lanes of the batched FFPM call), per
observation mode: how well the physics and the FFPM split over the cores.

    .venv/bin/python scripts/ffpm_vec_threads.py --out docs/results/ffpm_vec_threads.json

Each row is ``scripts/ffpm_bench.py``'s vector-env measurement (PID-VA on the estimate,
residual mode with a zero residual, seed 0, 20 warm-up steps, the median of ``--repeats`` runs
of ``--steps`` vector steps) at one ``threads`` value.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ffpm_bench import bench_vector


def main() -> None:
    import tactile_gym
    from tactile_gym.fileio import atomic_write_text
    from tactile_gym.reporting import run_header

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
            rate, cpu_us = bench_vector(args.envs, mode, args.steps, args.repeats, threads)
            busy = rate * cpu_us / 1e6
            rows.append(
                {"obs_mode": mode, "threads": threads, "steps_per_s": rate,
                 "cpu_us_per_step": cpu_us, "cores_busy": busy}
            )  # fmt: skip
            print(
                f"{mode:10s} threads={threads}: {rate:8,.0f} env steps/s, "
                f"{cpu_us:6.1f} CPU µs / env step, {busy:.2f} cores busy"
            )
    flags = [f"--out {args.out}", f"--envs {args.envs}", "--modes", *args.modes]
    flags += ["--threads", *map(str, args.threads), f"--steps {args.steps}"]
    flags += [f"--repeats {args.repeats}"]
    result = {
        **run_header("python scripts/ffpm_vec_threads.py " + " ".join(flags)),
        # the package that ran: another tree's (PYTHONPATH) when its commit is compared
        "package": str(Path(tactile_gym.__file__).parent),
        "envs": args.envs,
        "rows": rows,
    }
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
