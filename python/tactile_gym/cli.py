"""The ``tactile-gym`` command line: a sub-command per module.

``run`` and ``bench`` are mounted directly. The others live in modules that may be missing
or need the ``[train]`` extra (torch), so they are mounted lazily: ``tactile-gym --help``
lists them without importing anything, and only running one imports its module; if that
fails the command says what to install.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

__all__ = ["main", "module_main", "run_command"]

#: Mounted eagerly: cheap to import, no optional dependencies.
EAGER = ("tactile_gym.commands.run", "tactile_gym.commands.bench")


@dataclass(frozen=True)
class LazyCommand:
    name: str
    module: str
    help: str
    #: The module's ``add_parser`` adds sub-commands of this group (``dataset import-recording``).
    group: bool = False


LAZY = (
    LazyCommand(
        "compare",
        "tactile_gym.commands.compare",
        "compare controllers and learned policies across speeds",
    ),
    LazyCommand(
        "train-policy",
        "tactile_gym.commands.train_policy",
        "train an SB3 policy and export it to ONNX (needs [train])",
    ),
    LazyCommand("train-ffpm", "tactile_gym.ffpm.train", "train FFPM (needs the [train] extra)"),
    LazyCommand(
        "export-ffpm",
        "tactile_gym.ffpm.reexport",
        "re-export a trained FFPM checkpoint to ONNX (needs [train])",
    ),
    LazyCommand(
        "eval-ffpm", "tactile_gym.ffpm.evaluate", "score an exported FFPM ONNX model on a dataset"
    ),
    LazyCommand(
        "dataset",
        "tactile_gym.ffpm.record",
        "record an FFPM dataset from the simulator, or import a real recording",
    ),
    LazyCommand(
        "report",
        "tactile_gym.ffpm.report",
        "write docs/results/ffpm.md from the trained models (report ffpm)",
    ),
    LazyCommand(
        "ewrc-eval",
        "tactile_gym.ffpm.ewrc_eval",
        "evaluate EWRC against raw FFPM (frame and control rate) and write docs/results/ewrc.md",
    ),
    LazyCommand(
        "ewrc-shift",
        "tactile_gym.ffpm.ewrc_shift",
        "EWRC on other sensor units (skin stiffness shifted); write docs/results/ewrc_shift.md",
    ),
)


def _parser() -> argparse.ArgumentParser:
    from tactile_gym import __version__

    parser = argparse.ArgumentParser(
        prog="tactile-gym", description="tactile_gym: TacTip force-tracking benchmark"
    )
    parser.add_argument("--version", action="version", version=f"tactile_gym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in EAGER:
        importlib.import_module(module).add_parser(sub)
    for cmd in LAZY:
        sub.add_parser(cmd.name, help=cmd.help, add_help=False)
    return parser


def _run_lazy(cmd: LazyCommand, argv: Sequence[str]) -> int:
    try:
        module = importlib.import_module(cmd.module)
    except ImportError as exc:
        missing = getattr(exc, "name", None) or str(exc)
        hint = (
            " (pip install 'tactile_gym[train]')"
            if missing and missing.split(".")[0] in ("torch", "torchvision", "onnx", "tensorboard")
            else ""
        )
        print(
            f"tactile-gym {cmd.name}: not available: cannot import {cmd.module}: {exc}{hint}",
            file=sys.stderr,
        )
        return 2
    parser = argparse.ArgumentParser(prog="tactile-gym")
    sub = parser.add_subparsers(dest="command", required=True)
    if cmd.group:
        group = sub.add_parser(cmd.name, help=cmd.help)
        module.add_parser(group.add_subparsers(dest="subcommand", required=True))
    else:
        module.add_parser(sub)
    args = parser.parse_args([cmd.name, *argv])
    func = getattr(args, "func", None) or module.run
    return run_command(f"tactile-gym {cmd.name}", func, args)


def run_command(
    name: str, func: Callable[[argparse.Namespace], int], args: argparse.Namespace
) -> int:
    """Runs a command; the project's own errors (bad values, files, models) become one line and rc 2.

    Also used by the modules' own ``python -m`` entry points."""
    from tactile_gym.errors import TactileGymError

    try:
        return int(func(args))
    except TactileGymError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2


def module_main(
    module: str,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    argv: Sequence[str] | None,
    description: str | None,
) -> int:
    """A module's own ``python -m MODULE`` entry point: its arguments, the command line it records
    in its report (when run from a shell), and :func:`run_command`'s error handling."""
    parser = argparse.ArgumentParser(
        prog=f"python -m {module}",
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    if not argv and len(sys.argv) > 0:
        args.command_line = shlex.join(["python", "-m", module, *sys.argv[1:]])
    return run_command(parser.prog, args.func, args)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    lazy = {c.name: c for c in LAZY}
    if argv and argv[0] in lazy:
        return _run_lazy(lazy[argv[0]], argv[1:])
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return run_command(f"tactile-gym {args.command}", args.func, args)


if __name__ == "__main__":
    raise SystemExit(main())
