"""``tactile-gym benchmark``: controllers on the frozen test split of a benchmark suite.

Every entrant acts on the env's Gymnasium observation alone: a built-in law (``pid-va``,
``admittance``, ``force-pi``) runs on each ``--obs`` mode; a policy card (``NAME.json`` with its
``NAME.onnx`` actor, by path or shipped name) brings its own ``obs_mode``, ``action_mode`` and
frame stack, and nothing else: the track comes from the suite. PID-VA runs on every observation
mode in use, as the paired baseline. Per cell (entrant x observation x speed band): the mean of
each metric with its 95 % bootstrap CI, and the paired difference against PID-VA on the same
tracks. Writes ``benchmark.md``, ``benchmark.csv`` (one row per episode), ``benchmark.json`` and
``benchmark/force_<band>.png`` (Fig. 8-style traces) under ``--out``.

``--engine ray`` runs the episodes as Ray tasks (a local Ray, or the cluster of ``--address`` /
``RAY_ADDRESS``; needs the ``[ray]`` extra); every episode depends on its track's seed only, so
the tables are bit-identical to the local engine's. Policy cards given by path must exist at
that path on every node.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from tactile_gym.commands.options import comma_list, non_negative_int
from tactile_gym.distributed.engine import add_engine_arguments

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "benchmark",
        help="score controllers on the benchmark suite's test split, with confidence intervals",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--controllers",
        type=comma_list(str),
        default=["all"],
        help="comma list of laws (pid-va, admittance, force-pi), policy cards (.json), ONNX "
        "actors with a card beside them, shipped policy names, or 'laws', 'policies', 'all', "
        "'best' (per observation mode, the shipped card with the lowest validation score) "
        "(default all: the laws and every shipped policy card)",
    )
    p.add_argument(
        "--obs",
        type=comma_list(str, ["oracle", "ft", "image", "ffpm", "ffpm_ewrc"]),
        default=["oracle", "ft", "ffpm_ewrc"],
        help="observation modes the laws run on (default oracle,ft,ffpm_ewrc)",
    )
    p.add_argument("--suite", default="nut_track_v1", help="suite version (default nut_track_v1)")
    p.add_argument(
        "--split",
        default="test",
        choices=["validation", "test"],
        help="test (reporting; the default) or validation (selection)",
    )
    p.add_argument(
        "--episodes",
        type=non_negative_int,
        default=None,
        help="tracks per speed band (default: all of the split's; the test split has 24)",
    )
    p.add_argument(
        "--fig8-episodes",
        type=non_negative_int,
        default=20,
        help="episodes per band on the paper's Fig. 8 track (default 20; 0: none)",
    )
    p.add_argument(
        "--jobs",
        type=non_negative_int,
        default=None,
        help="worker processes (default: one per core); with --engine ray on a local Ray, its CPUs",
    )
    add_engine_arguments(p, "the episodes")
    p.add_argument(
        "--out", type=Path, default=Path("results"), help="output folder (default results/)"
    )
    p.add_argument(
        "--name",
        default="benchmark",
        help="file stem of the outputs: NAME.md, NAME.csv, NAME.json, NAME/ (default benchmark)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from tactile_gym.benchmarks import run_benchmark, write_outputs
    from tactile_gym.distributed.engine import ray_engine_of
    from tactile_gym.fileio import check_writable

    for suffix in (".md", ".csv", ".json"):
        check_writable(args.out / f"{args.name}{suffix}", "--out")
    engine = ray_engine_of(args, args.jobs or None)
    argv = getattr(args, "argv", sys.argv[1:])
    command = "tactile-gym " + " ".join(shlex.quote(a) for a in argv)
    res = run_benchmark(
        args.controllers,
        obs_modes=args.obs,
        suite=args.suite,
        split=args.split,
        episodes=args.episodes,
        fig8_episodes=args.fig8_episodes,
        jobs=args.jobs or None,
        progress=not args.no_progress,
        command=command,
        engine=engine,
    )
    desired = float(res.results[0].track.env_kwargs.get("desired_force_n", 2.0))
    paths = write_outputs(res, args.out, desired, args.name)
    for c in res.cells:
        rm = c.metrics["rmse_track_n"]
        print(f"{c.row:5s} {c.entrant:12s} {c.obs_mode:10s} {c.band:>3s} %  RMSE {rm.mean:.3f} N")
    print(f"wrote {paths['md']}")
    return 0
