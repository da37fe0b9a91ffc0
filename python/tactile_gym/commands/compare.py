"""``tactile-gym compare``: every controller on the same nut track and seeds, per speed and
observation source, scored on the TRUE normal force.

Built-in laws (``pid-va``, ``admittance``, ``force-pi``) act on the observed force, on every
``--obs`` mode; a policy card (a name, see ``tactile_gym.rl.policies``, or a card / ``.onnx``
path) runs its ONNX actor with onnxruntime (no torch) through the benchmark runner's loop, on
its card's own obs mode only: its rows of the other modes stay empty, and ``compare.md`` says
why. Writes ``compare.md`` (one row per controller x speed x obs),
``compare.csv``, ``compare_episodes.csv`` and Fig. 8-style plots ``compare/force_<obs>.png``.
An observation mode the env cannot build yet (e.g. ``ffpm_ewrc`` without its model) is skipped,
with a note in ``compare.md``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from tactile_gym.fileio import OutputError, check_writable

from .options import (
    add_command,
    add_env_option,
    add_seed_option,
    add_speeds_pct_option,
    comma_list,
    json_object,
    positive_int,
)

__all__ = ["add_parser", "main", "run"]

HELP = "compare controllers and learned policies across speeds and observation sources"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    from tactile_gym.rl.evaluate import DEFAULT_OBS

    p = add_command(subparsers, "compare", HELP, __doc__)
    p.add_argument(
        "--controllers",
        type=comma_list(str),
        default=["all"],
        help="comma list: built-ins, policy card names, card (.json) or .onnx paths, 'policies' "
        "or 'all' (default all: pid-va, admittance, force-pi and every policy card found; a card "
        "runs on its own obs mode only)",
    )
    add_speeds_pct_option(p, "--speeds", "speeds")
    p.add_argument(
        "--obs",
        type=comma_list(str),
        default=list(DEFAULT_OBS),
        help="observation modes, best first (default ffpm_ewrc,ft,oracle; unavailable ones are "
        "skipped)",
    )
    p.add_argument(
        "--episodes", type=positive_int, default=3, help="episodes (seeds) per row (default 3)"
    )
    add_seed_option(p, "env seed of the first episode (default 0)")
    add_env_option(p)
    p.add_argument(
        "--env-kwargs",
        type=json_object("--env-kwargs"),
        default=None,
        metavar="JSON",
        help="extra gymnasium.make keyword arguments as a JSON object, the same for every row, "
        'e.g. \'{"nut_positions_m": [[-0.09, 0.0], [0.08, 0.0]], "roughness_rms_m": 1.5e-4}\' '
        "for a track no policy was selected on",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("results"),
        help="output folder (default results/; checked before the episodes run)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the aggregate rows as one JSON object on the last line",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from tactile_gym.rl.evaluate import result_json, run_compare, write_outputs

    if (args.out / "compare.md").is_dir() or (args.out.exists() and not args.out.is_dir()):
        raise OutputError(f"--out `{args.out}` must be a folder")
    check_writable(args.out / "compare.md", "--out")
    command = "tactile-gym compare " + " ".join(
        shlex.quote(a) for a in getattr(args, "argv", sys.argv[1:]) if a != "compare"
    )
    res = run_compare(
        args.controllers,
        args.speeds,
        args.obs,
        episodes=args.episodes,
        seed=args.seed,
        env_id=args.env,
        progress=not args.no_progress,
        env_kwargs=args.env_kwargs,
        log=lambda m: print(m, file=sys.stderr),
    )
    res.command = command.strip()
    paths = write_outputs(res, args.out)
    print(
        f"compare: {len(res.rows)} rows ({len(res.controllers)} controllers x "
        f"{len(res.speeds)} speeds x {len(res.obs_modes)} obs, {res.episodes} episodes each) "
        f"in {res.wall_s:.1f} s"
    )
    for kind, path in paths.items():
        print(f"  {kind}: {path}")
    if args.json:
        print(result_json(res))
    return 0


def main(argv: list[str] | None = None) -> int:
    from tactile_gym.cli import Parser, run_command

    parser = Parser(prog="tactile-gym")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(["compare", *argv])
    args.argv = argv

    return run_command(parser.prog, args.func, args)


if __name__ == "__main__":
    raise SystemExit(main())
