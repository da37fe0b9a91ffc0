"""argparse types shared by the sub-commands: every number finite, seeds in range, JSON objects
and comma lists, each refused with a message that names the bad text (argparse adds the
option's name), so a bad value stops the command before any work starts."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "add_command",
    "add_env_option",
    "add_seed_option",
    "comma_list",
    "finite_float",
    "json_object",
    "non_negative_float",
    "non_negative_int",
    "positive_float",
    "positive_int",
    "recorded_args",
    "seed",
]

#: Seeds are u64 on the Rust side.
SEED_MAX = 2**64 - 1


def finite_float(text: str) -> float:
    """A float that is neither NaN nor infinite."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be > 0")
    return value


def non_negative_float(text: str) -> float:
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 0")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 1")
    return value


def seed(text: str) -> int:
    """A seed: an integer in [0, 2**64)."""
    value = _int(text)
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"{text!r}: a seed must be in [0, 2**64)")
    return value


def json_object(option: str) -> Callable[[str], dict[str, Any]]:
    """argparse type for ``option``: a JSON object given inline, or the path of a ``.json``
    file holding one."""

    def parse(text: str) -> dict[str, Any]:
        path = Path(text)
        if path.suffix == ".json" and path.exists():
            try:
                raw = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as e:
                raise argparse.ArgumentTypeError(f"{option}: cannot read {path}: {e}") from None
        else:
            raw = text
        try:
            value = json.loads(raw)
        except json.JSONDecodeError as e:
            raise argparse.ArgumentTypeError(f"{option} is not valid JSON ({e})") from None
        if not isinstance(value, dict):
            raise argparse.ArgumentTypeError(
                f"{option} must be a JSON object, not {type(value).__name__}"
            )
        return value

    return parse


def comma_list(
    item: Callable[[str], Any], choices: Sequence[str] | None = None
) -> Callable[[str], list[Any]]:
    """argparse type for comma lists (``20,50``) of ``item`` values (with ``action="append"``
    the lists of repeated options are joined by the caller)."""

    def parse(text: str) -> list[Any]:
        items = [s.strip() for s in text.split(",") if s.strip()]
        if not items:
            raise argparse.ArgumentTypeError("empty list")
        try:
            values = [item(s) for s in items]
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        if choices is not None:
            bad = [s for s in values if s not in choices]
            if bad:
                raise argparse.ArgumentTypeError(f"{bad}: choose from {', '.join(choices)}")
        return values

    return parse


def add_command(
    subparsers: argparse._SubParsersAction,  # type: ignore[type-arg]
    name: str,
    help: str,
    description: str | None,
) -> argparse.ArgumentParser:
    """A sub-command whose ``--help`` shows its module docstring as written."""
    return subparsers.add_parser(  # type: ignore[no-any-return]
        name,
        help=help,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def non_negative_int(text: str) -> int:
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 0")
    return value


def add_seed_option(p: argparse.ArgumentParser, help: str = "seed, >= 0 (default 0)") -> None:
    p.add_argument("--seed", type=seed, default=0, help=help)


def add_speeds_pct_option(
    p: argparse.ArgumentParser, flag: str = "--speeds-pct", what: str = "sliding speeds"
) -> None:
    """A comma list of speeds in % of 1000 mm/s, the paper's four by default."""
    from tactile_gym.config import PAPER_SPEEDS_PCT

    p.add_argument(
        flag,
        type=comma_list(positive_float),
        default=list(PAPER_SPEEDS_PCT),
        help=f"{what}, %% of 1000 mm/s (default {','.join(f'{v:g}' for v in PAPER_SPEEDS_PCT)})",
    )


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    """``--quiet``, stored as ``progress`` (False when given), the name the work functions take."""
    p.add_argument(
        "--quiet", dest="progress", action="store_false", help="no progress bars or messages"
    )


def add_env_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--env",
        default="NutTrack-v0",
        help="env id, with or without 'tactile_gym/' (default NutTrack-v0)",
    )


def recorded_args(args: argparse.Namespace) -> dict[str, Any]:
    """The parsed options as a JSON-ready record of how a result was made: paths as strings,
    without the dispatch function and the command line that ``cli`` adds beside them."""
    return {
        k: (str(v) if isinstance(v, Path) else v)
        for k, v in vars(args).items()
        if k not in ("func", "command_line")
    }
