"""Paper Fig. 1c as a figure: per sliding speed, each model's F_z trace SSIM and F_z MAE from
``ffpm.fig1c_check`` output, with issue 16's SSIM checks drawn in (at least 0.9 at the slowest
speed, at most 0.75 at the fastest).

Why a figure: Fig. 1c's claim is a shape (one frame holds the force at low speed and loses it at
high speed, a frame stack does not), which a plot shows at a glance and a table of 16 numbers
does not. Each series is ``LABEL=PATH:MODEL``, a model of one ``fig1c_check`` JSON file::

    python -m tactile_gym.ffpm.fig1c_plot --out docs/images/fig1c_v3.png \\
        --series "CNN=docs/results/sensor_memory/fig1c_v2lag100_rough30.json:cnn" \\
        --series "FFPM=docs/results/sensor_memory/fig1c_v2lag100_rough30.json:ffpm_t4"

The SSIM panel uses ``ssim_fz_distance`` (windows of equal sliding), else ``ssim_fz`` with
``--time-window``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tactile_gym.errors import config_error

__all__ = ["Series", "load_series", "main", "plot_fig1c"]

#: Issue 16's Fig. 1c checks on the single-frame CNN's F_z SSIM.
SLOW_SSIM_AT_LEAST = 0.9
FAST_SSIM_AT_MOST = 0.75


@dataclass
class Series:
    """One model's Fig. 1c numbers per speed (mm/s, ascending)."""

    label: str
    speeds: list[float]
    ssim: list[float]
    mae_n: list[float]


def load_series(spec: str, *, time_window: bool = False) -> Series:
    """Parses ``LABEL=PATH:MODEL`` and reads that model's rows; a malformed spec, a missing or
    unreadable file, or a model the file does not hold raises ``ConfigError`` (field
    ``series``) naming the spec."""
    label, eq, rest = spec.partition("=")
    path, colon, model = rest.rpartition(":")
    if not (eq and colon and label and path and model):
        raise config_error("series", f"{spec!r} is not LABEL=PATH:MODEL")
    try:
        rows = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise config_error("series", f"{spec!r}: cannot read {path}: {e}") from e
    if not isinstance(rows, dict) or not rows:
        raise config_error("series", f"{spec!r}: {path} is not a fig1c_check JSON")
    key = "ssim_fz" if time_window else "ssim_fz_distance"
    speeds = sorted(rows, key=float)
    missing = [v for v in speeds if not isinstance(rows[v], dict) or model not in rows[v]]
    if missing:
        held = sorted({m for r in rows.values() if isinstance(r, dict) for m in r} - {"true_fz"})
        raise config_error("series", f"{spec!r}: no model {model!r} at {missing} (has {held})")
    try:
        ssim = [float(rows[v][model][key]) for v in speeds]
        mae = [float(rows[v][model]["mae_fz_n"]) for v in speeds]
    except (KeyError, TypeError, ValueError) as e:
        raise config_error("series", f"{spec!r}: {path} lacks {e} for {model!r}") from e
    return Series(label, [float(v) for v in speeds], ssim, mae)


def plot_fig1c(series: Sequence[Series], out: str | Path, *, title: str | None = None) -> Path:
    """Two panels (F_z SSIM, F_z MAE against sliding speed), one line per series; writes
    ``out`` atomically (its format from the suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tactile_gym.plotting import save_figure

    fig, (ax_s, ax_m) = plt.subplots(1, 2, figsize=(9, 3.6), dpi=120)
    for s in series:
        ax_s.plot(s.speeds, s.ssim, marker="o", label=s.label)
        ax_m.plot(s.speeds, s.mae_n, marker="o", label=s.label)
    lo = min(min(s.speeds) for s in series)
    hi = max(max(s.speeds) for s in series)
    ax_s.plot([lo], [SLOW_SSIM_AT_LEAST], "k^", ms=9, mfc="none", label="check: CNN ≥ 0.9")
    ax_s.plot([hi], [FAST_SSIM_AT_MOST], "kv", ms=9, mfc="none", label="check: CNN ≤ 0.75")
    ax_s.set_ylabel("F_z trace SSIM")
    ax_m.set_ylabel("F_z MAE (N)")
    for ax in (ax_s, ax_m):
        ax.set_xlabel("sliding speed (mm/s)")
        ax.set_xticks(sorted({v for s in series for v in s.speeds}))
        ax.grid(alpha=0.3)
    ax_m.set_ylim(bottom=0.0)
    ax_s.legend(fontsize=7, loc="lower left")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--series", action="append", required=True, help="LABEL=PATH:MODEL (repeatable)")
    p.add_argument("--out", required=True, help="the figure (.png, .pdf, ...)")
    p.add_argument("--title", default=None)
    p.add_argument(
        "--time-window", action="store_true", help="SSIM over 0.5 s windows (ssim_fz) instead"
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing figure")
    p.set_defaults(func=_run)


def _run(a: argparse.Namespace) -> int:
    from tactile_gym.plotting import check_plot_path

    out = check_plot_path(a.out, overwrite=a.overwrite)
    series = [load_series(s, time_window=a.time_window) for s in a.series]
    print(f"wrote {plot_fig1c(series, out, title=a.title)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.fig1c_plot ...``: a bad input is one ``error:`` line."""
    from tactile_gym.cli import module_main

    return module_main(
        "tactile_gym.ffpm.fig1c_plot", _add_arguments, argv, __doc__.split("\n\n")[0]
    )


if __name__ == "__main__":
    raise SystemExit(main())
