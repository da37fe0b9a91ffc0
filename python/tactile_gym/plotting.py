"""Plots of rollouts (matplotlib with the Agg backend, imported only when a plot is drawn)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.fileio import OutputError, atomic_path, check_writable

__all__ = ["check_plot_path", "plot_force_trace", "plot_formats", "save_figure"]


def plot_formats() -> list[str]:
    """File suffixes (without the dot) matplotlib can write."""
    from matplotlib.backend_bases import FigureCanvasBase

    return sorted(FigureCanvasBase.get_supported_filetypes())


def check_plot_path(path: str | Path, *, overwrite: bool = False) -> Path:
    """``path`` if a plot can be written there (checked before the work that makes it): a
    format matplotlib knows by the suffix, a writable place, and no existing file unless
    ``overwrite``. Raises ``OutputError`` naming the path."""
    out = Path(path)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in plot_formats():
        raise OutputError(
            f"plot `{out}`: unknown format {out.suffix or '(no suffix)'!r}; "
            f"use one of {', '.join('.' + f for f in plot_formats())}"
        )
    check_writable(out, "plot")
    if out.exists() and not overwrite:
        raise OutputError(f"plot `{out}` exists; pass --overwrite to replace it")
    return out


def shade_nut_regions(
    ax: Any, t: Any, in_nut_region: Any, color: str = "tab:orange", alpha: float = 0.15
) -> None:
    """Shades the time spans where the dome is over a nut (one legend entry for all)."""
    t = np.asarray(t)
    nut = np.asarray(in_nut_region, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], nut.astype(int), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        label = "nut region" if k == 0 else None
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=color, alpha=alpha, lw=0, label=label)


def plot_force_trace(
    trace: Mapping[str, Any], path: str | Path, *, title: str | None = None
) -> Path:
    """Normal force vs time: true, measured (F/T) and the controller's estimate, the desired force
    dashed, the nut regions shaded. Writes ``path`` (PNG, PDF, ... by its suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(trace["time_s"])
    fd = float(trace["desired_force_n"])
    fig, ax = plt.subplots(figsize=(10, 4), dpi=120)
    shade_nut_regions(ax, t, trace["in_nut_region"])
    ax.plot(t, np.asarray(trace["force_measured"])[:, 2], color="0.6", lw=0.8, label="F/T sensor")
    if not np.array_equal(trace["force_estimate"], trace["force_true"]) and not np.array_equal(
        trace["force_estimate"], trace["force_measured"]
    ):
        ax.plot(
            t,
            np.asarray(trace["force_estimate"])[:, 2],
            color="tab:green",
            lw=0.9,
            label="estimate",
        )
    ax.plot(t, np.asarray(trace["force_true"])[:, 2], color="tab:blue", lw=1.2, label="true force")
    ax.axhline(fd, color="tab:red", ls="--", lw=1.2, label=f"desired {fd:g} N")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normal force (N)")
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(bottom=min(0.0, float(np.min(np.asarray(trace["force_true"])[:, 2]))))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, ncols=3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def save_figure(fig: Any, path: str | Path) -> Path:
    """Writes matplotlib figure ``fig`` to ``path`` atomically (the old file stays whole until
    the new one is complete), in the format of ``path``'s suffix, and closes the figure."""
    import matplotlib.pyplot as plt

    out = Path(path)
    try:
        with atomic_path(out) as tmp:  # the format comes from out's suffix, not tmp's
            fig.savefig(tmp, format=out.suffix.lower().lstrip(".") or None)
    finally:
        plt.close(fig)
    return out
