"""Checks of what the Rust side cannot see: the Python types of the env's keyword arguments
(a string where a number belongs, an int where a list belongs, NaN, numpy scalars). Ranges and
every config field are checked once, in Rust, when the config is validated."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tactile_gym.config import ROBOT_MAX_SPEED_MM_S, DomainRandomization
from tactile_gym.errors import config_error

_REAL = (int, float, np.integer, np.floating)


def choice(name: str, value: object, allowed: Sequence[str]) -> str:
    """``value`` if it is one of ``allowed``; else a ``ConfigError`` listing them."""
    if not isinstance(value, str) or value not in allowed:
        raise config_error(name, f"{value!r} is not one of {', '.join(repr(a) for a in allowed)}")
    return value


def finite(name: str, value: object, what: str = "a finite number") -> float:
    """A real, finite number (bools and strings refused) as a Python float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, _REAL):
        raise config_error(name, f"expected {what}, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise config_error(name, f"{v} is not finite; expected {what}")
    return v


def whole(name: str, value: object, lo: int, hi: int | None = None) -> int:
    """An int (numpy ints too, bools not) in ``[lo, hi]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise config_error(name, f"expected a whole number, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        bound = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise config_error(name, f"{v} is outside the allowed range {bound}")
    return v


def flag(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise config_error(name, f"expected True or False, got {value!r}")
    return bool(value)


def speed_mm_s(speed_pct: object, speed_mm_s: object) -> tuple[str, float]:
    """The tangential speed in mm/s from at most one of the two spellings (default: 2 %), and
    the argument it came from (so that a range error from Rust can name it)."""
    if speed_pct is not None and speed_mm_s is not None:
        raise config_error("speed_pct", "give speed_pct or speed_mm_s, not both")
    if speed_mm_s is not None:
        return "speed_mm_s", finite("speed_mm_s", speed_mm_s)
    pct = 2.0 if speed_pct is None else finite("speed_pct", speed_pct)
    return "speed_pct", pct * ROBOT_MAX_SPEED_MM_S / 100.0


def randomization(on: object, ranges: object) -> DomainRandomization | None:
    """The ranges drawn per reset when ``domain_randomization`` is on, else None."""
    if ranges is not None and not isinstance(ranges, DomainRandomization):
        raise config_error(
            "randomization", f"expected a DomainRandomization, got {type(ranges).__name__}"
        )
    if not flag("domain_randomization", on):
        return None
    dr = ranges or DomainRandomization()
    dr.check()
    return dr


def _sequence(value: object) -> bool:
    """A list, tuple or array: not a string (its characters are no coordinates), not a dict."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes))


def nut_entries(positions_m: object) -> list[dict[str, Any]]:
    """The config's ``nuts.nuts`` list for nuts centred at ``positions_m`` [(x, y), ...]; any
    other shape (a number, a string, a flat list, NaN) raises ``ConfigError`` naming it."""
    name = "nut_positions_m"
    if not _sequence(positions_m):
        raise config_error(name, f"expected a list of (x, y) pairs in metres, got {positions_m!r}")
    out = []
    pairs: Sequence[Any] = positions_m  # type: ignore[assignment]
    for i, p in enumerate(pairs):
        if not _sequence(p) or len(p) != 2:
            raise config_error(f"{name}[{i}]", f"expected an (x, y) pair in metres, got {p!r}")
        x, y = (finite(f"{name}[{i}][{j}]", p[j]) for j in (0, 1))
        out.append({"position_m": [x, y], "yaw_rad": 0.0})
    return out


def json_settings(name: str, value: object) -> dict[str, Any] | None:
    """A dict of settings (numpy scalars made Python) that JSON can carry, or None."""
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise config_error(name, f"expected a dict of settings, got {type(value).__name__}")
    out = {str(k): v.item() if isinstance(v, np.generic) else v for k, v in value.items()}
    try:
        json.dumps(out, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise config_error(name, f"settings must be finite numbers or booleans: {exc}") from None
    return out


def seed(value: object, name: str = "seed") -> int | None:
    """A reset seed: None or a whole number >= 0 (what ``np.random.SeedSequence`` takes)."""
    return None if value is None else whole(name, value, 0)


def seed_list(value: object, n: int) -> list[int | None]:
    """The vector env's per-env seeds: ``s`` gives ``s, s + 1, ...``; a list gives one each."""
    if value is None or not isinstance(value, (Sequence, np.ndarray)) or isinstance(value, str):
        first = seed(value)
        return [None if first is None else first + i for i in range(n)]
    seeds = [seed(s, f"seed[{i}]") for i, s in enumerate(value)]
    if len(seeds) != n:
        raise config_error("seed", f"{len(seeds)} seeds for {n} envs")
    return seeds
