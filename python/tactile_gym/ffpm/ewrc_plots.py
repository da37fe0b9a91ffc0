"""The EWRC report's figures (matplotlib, imported when drawn)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .ewrc_common import AXES

# ----------------------------------------------------------------------------------------------
# Figures


def _plot_episode(
    ep: Mapping[str, Any], raw: np.ndarray, cor: np.ndarray, skip: int, out_dir: Path, label: str
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(ep["time_s"])[skip:]
    true = ep["force_true"][skip:]
    raw, cor = raw[skip:], cor[skip:]
    title = f"test episode {ep['episode_id']} ({ep['trajectory']}, {ep['speed_mm_s']:g} mm/s)"
    files = []
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, true[:, j], color="k", lw=1.4, label="measured (true) force")
        ax.plot(t, raw[:, j], color="tab:blue", lw=0.9, label="FFPM (raw)")
        ax.plot(t, cor[:, j], color="tab:red", lw=0.9, label=f"EWRC corrected ({label})")
        ax.set_ylabel(f"F{AXES[j]} (N)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[0].set_title(f"Fig. 6 style: forces, {title}")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = out_dir / "fig6_forces.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p.name)

    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for j, ax in enumerate(axes):
        er, ec = raw[:, j] - true[:, j], cor[:, j] - true[:, j]
        ax.plot(
            t, er, color="tab:blue", lw=0.9, label=f"FFPM error (MAE {np.abs(er).mean():.3f} N)"
        )
        ax.plot(t, ec, color="tab:red", lw=0.9, label=f"EWRC error (MAE {np.abs(ec).mean():.3f} N)")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel(f"error {AXES[j]} (N)")
        ax.legend(loc="upper right", fontsize=8, ncol=2)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Fig. 7 style: estimate − true, {title}")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = out_dir / "fig7_errors.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p.name)
    return files


def _plot_control(control: Mapping[str, Any], out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfgs = control["configs"]
    traces = {
        k: cfgs[k]["_trace"]
        for k in ("raw", "hold", "consistent", "printed-paper")
        if "_trace" in cfgs.get(k, {})
    }
    if "raw" not in traces:
        return []
    dt = 0.005
    r0 = traces["raw"]
    n = len(r0["true"])
    # 0.4 s around the largest change of the true Fz between two control steps.
    centre = int(np.argmax(np.abs(np.diff(r0["true"][:, 2])))) + 1
    a, b = max(1, centre - 40), min(n, centre + 40)
    t = np.arange(n)[a:b] * dt
    colors = {
        "raw": "tab:blue",
        "hold": "tab:green",
        "consistent": "tab:red",
        "printed-paper": "tab:purple",
    }
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for j, ax in zip((0, 2), axes[:2], strict=True):
        ax.plot(t, r0["true"][a:b, j], color="k", lw=1.4, label="true")
        for k, r in traces.items():
            ax.step(
                t,
                r["estimate"][a:b, j],
                where="post",
                color=colors[k],
                lw=0.9,
                label=cfgs[k]["what"] if k != "raw" else "raw FFPM",
            )
        ax.set_ylabel(f"F{AXES[j]} (N)")
    for k, r in traces.items():
        axes[2].step(
            t,
            np.abs(r["estimate"][a:b, 2] - r["true"][a:b, 2]),
            where="post",
            color=colors[k],
            lw=0.9,
        )
    axes[2].set_ylabel("|error z| (N)")
    for ax in axes:
        for i in np.flatnonzero(r0["ticked"][a:b]):
            ax.axvline(t[i], color="0.85", lw=0.5, zorder=0)
        ax.grid(alpha=0.2)
    axes[0].legend(loc="best", fontsize=7)
    speed = min(control["speeds_mm_s"])
    axes[0].set_title(
        f"control rate (200 Hz; grey lines: camera frames), {speed:g} mm/s, seed "
        f"{control['eval_seeds'][0]}, paired drive,\n"
        "0.4 s around the largest step change of the true Fz"
    )
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = out_dir / "control_rate.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p.name]
