"""The figures of ``report ffpm`` (matplotlib, imported when drawn)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .report import Scored, _Data


def _plot_traces(data: _Data, models: Sequence[Scored], speed: float, path: Path) -> str | None:
    """Predicted vs true force over one test episode at ``speed`` (a line episode if any)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ks = [k for k in np.flatnonzero(data.test.speed_mm_s == speed)]
    if not ks:
        return None
    lines = [k for k in ks if data.test.trajectory[k] == "line"]
    k = int((lines or ks)[0])
    lo, hi = int(data.test.offsets[k]), int(data.test.offsets[k + 1])
    t = data.test.time_s[lo:hi]
    eid = int(data.test.episode_ids[k])
    meta = next(e for e in data.ds.manifest["episodes"] if int(e["episode_id"]) == eid)
    runs = (meta.get("extra") or {}).get("in_nut_region_runs", [])
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    styles = {0: ("tab:blue", "-"), 1: ("tab:red", "--")}
    for j, (ax, name) in enumerate(zip(axes, ("F_x", "F_y", "F_z"), strict=True)):
        for a, b in runs:
            ax.axvspan(t[a], t[min(b, len(t)) - 1], color="0.9", lw=0)
        ax.plot(t, data.test.force_true[lo:hi, j], color="k", lw=1.6, label="true")
        for i, m in enumerate(models):
            assert m.pred is not None
            c, ls = styles.get(i, (None, ":"))
            ax.plot(t, m.pred[lo:hi, j], color=c, ls=ls, lw=1.1, label=m.label)
        ax.set_ylabel(f"${name}$ (N)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="upper center",
        ncol=len(labels),
        fontsize=8,
        bbox_to_anchor=(0.5, 0.955),
        frameon=False,
    )
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(
        f"test episode {eid} ({data.test.trajectory[k]}, {speed:g} mm/s, seed {meta['seed']}); "
        "grey: nut region",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return f"episode {eid} ({data.test.trajectory[k]}, seed {meta['seed']})"


def _plot_per_speed(cmp: dict[str, dict[str, Any]], a: Scored, b: Scored, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = [v for v in cmp if v != "all"]
    x = np.arange(len(speeds))
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4))
    for ax, key, title in zip(
        axes,
        ("mae_n", "r2", "ssim_fz", "ssim_fxy"),
        ("MAE (N)", "R²", "trace SSIM of $F_z$", "trace SSIM of $|F_{xy}|$"),
        strict=True,
    ):
        ax.bar(x - 0.2, [cmp[s]["a"][key] for s in speeds], 0.4, label=a.label, color="tab:blue")
        ax.bar(x + 0.2, [cmp[s]["b"][key] for s in speeds], 0.4, label=b.label, color="tab:red")
        ax.set_xticks(x, speeds)
        ax.set_xlabel("sliding speed (mm/s)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
