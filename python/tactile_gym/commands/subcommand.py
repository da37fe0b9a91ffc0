"""The two things every sub-command module repeats: mounting its arguments as a sub-command,
and the command line it records in its report or training record."""

from __future__ import annotations

import argparse
import inspect
import shlex
import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["add_subcommand", "entry_points", "keyword_args", "recorded_command", "subcommand"]


def add_subcommand(
    subparsers: argparse._SubParsersAction,  # type: ignore[type-arg]
    name: str,
    help: str,
    description: str | None,
    add_arguments: Callable[[argparse.ArgumentParser], None],
) -> argparse.ArgumentParser:
    """``name`` under ``subparsers``, its help text kept as written, its arguments added."""
    p = subparsers.add_parser(
        name,
        help=help,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    return p


def subcommand(
    name: str,
    help: str,
    description: str | None,
    add_arguments: Callable[[argparse.ArgumentParser], None],
) -> Callable[[argparse._SubParsersAction], argparse.ArgumentParser]:  # type: ignore[type-arg]
    """A module's ``add_parser`` in one line: ``add_parser = subcommand("name", ...)``."""

    def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
        return add_subcommand(subparsers, name, help, description, add_arguments)

    add_parser.__doc__ = f"Adds ``{name}`` to ``subparsers``."
    return add_parser


def entry_points(
    name: str,
    help: str,
    description: str | None,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    module: str,
) -> tuple[
    Callable[[argparse._SubParsersAction], argparse.ArgumentParser],  # type: ignore[type-arg]
    Callable[..., int],
]:
    """A command module's ``add_parser`` (for ``tactile-gym NAME``) and ``main`` (for
    ``python -m MODULE``) in one line: ``add_parser, main = entry_points(...)``."""

    def main(argv: Sequence[str] | None = None) -> int:
        from tactile_gym.cli import module_main

        return module_main(module, add_arguments, argv, description)

    main.__doc__ = f"``python -m {module} ...`` (= ``tactile-gym {name} ...``)."
    return subcommand(name, help, description, add_arguments), main


def recorded_command(args: argparse.Namespace) -> str:
    """The command line a report records: the ``python -m`` form ``cli.module_main`` set, else
    this process's own."""
    return getattr(args, "command_line", None) or shlex.join(sys.argv)


def keyword_args(
    func: Callable[..., Any], args: argparse.Namespace, **given: Any
) -> dict[str, Any]:
    """Every keyword-only argument of ``func``, from ``given`` or else from the option of the
    same name in ``args``: a command forwards its options without writing each one twice, and
    a parameter with no option behind it is a ``TypeError`` in that command's test, not a
    silently kept default."""
    names = [
        name
        for name, param in inspect.signature(func).parameters.items()
        if param.kind is inspect.Parameter.KEYWORD_ONLY and name not in given
    ]
    missing = [name for name in names if not hasattr(args, name)]
    if missing:
        raise TypeError(f"{func.__qualname__}: no command-line option for {', '.join(missing)}")
    return {name: getattr(args, name) for name in names} | given
