"""Numbers as the reports print them: fixed digits, and a mark where a value is missing."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["fixed", "signed_pct"]


def fixed(x: Any, digits: int = 3, missing: str = "–") -> str:
    """``x`` with ``digits`` decimals; ``missing`` for None, NaN or ±inf, ``str(x)`` for a
    value that is not a number."""
    if x is None:
        return missing
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return missing if not math.isfinite(v) else f"{v:.{digits}f}"


def signed_pct(x: float, missing: str = "–") -> str:
    """A signed percentage with one decimal, e.g. ``-12.3 %``."""
    return missing if not math.isfinite(x) else f"{x:+.1f} %"
