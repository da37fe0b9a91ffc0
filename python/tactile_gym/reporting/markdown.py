"""Markdown tables, as every report writes them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["produced_by", "row", "rule", "table"]


def rule(columns: int, align: str | None = None) -> str:
    """The ``|---|---:|`` line under a header; ``align`` has an ``l`` or ``r`` per column."""
    marks = align or "l" * columns
    if len(marks) != columns:
        raise ValueError(f"align {align!r} has {len(marks)} columns, the table {columns}")
    return "|" + "|".join("---:" if m == "r" else "---" for m in marks) + "|"


def row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def table(
    header: Sequence[str], rows: Sequence[Sequence[str]], align: str | None = None
) -> list[str]:
    """The lines of a markdown table: the header, the rule (:func:`rule`), one line per row."""
    return [row(header), rule(len(header), align), *(row(r) for r in rows)]


def produced_by(command: str, header: Mapping[str, Any], wall_s: float) -> str:
    """A report's provenance sentence: what made it (``header``'s ``seed``, ``commit``,
    ``machine`` and ``date``), so every report says it the same way."""
    return (
        f"Produced by `{command}` (seed {header['seed']}) at commit {header['commit']} on "
        f"{header['machine']}, {header['date']}, in {wall_s:.0f} s."
    )
