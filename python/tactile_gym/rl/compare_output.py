"""What ``tactile-gym compare`` writes: compare.md, the CSVs, the figures and the JSON result."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym._core import CONTROLLER_NAMES
from tactile_gym.plotting import shade_nut_regions
from tactile_gym.reporting import git_commit, machine_info, package_versions
from tactile_gym.rl.compare_result import PLOT_OBS_PREFERENCE, SCORE_KEYS, CompareResult

#: (column header, score key, format) of the markdown table.
MD_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("RMSE track (N)", "rmse_track_n", "{:.3f}"),
    ("RMSE (N)", "rmse_n", "{:.3f}"),
    ("MAE (N)", "mae_n", "{:.3f}"),
    ("RMSE nuts (N)", "rmse_nut_n", "{:.3f}"),
    ("RMSE off nuts (N)", "rmse_off_nut_n", "{:.3f}"),
    ("MAE nuts (N)", "mae_nut_n", "{:.3f}"),
    ("MAE off nuts (N)", "mae_off_nut_n", "{:.3f}"),
    ("max overshoot (N)", "nut_max_overshoot_n", "{:.2f}"),
    ("deepest drop (N)", "nut_deepest_drop_n", "{:.2f}"),
    ("out of contact (s)", "contact_loss_s", "{:.3f}"),
    ("within ±0.2 N (%)", "within_band_share", "{:.1f}"),
    ("track done (%)", "track_done", "{:.0f}"),
)


_PERCENT = ("within_band_share", "track_done")


def _cell(row: Mapping[str, Any], key: str, fmt: str) -> str:
    scale = 100.0 if key in _PERCENT else 1.0
    m, s = row[f"{key}_mean"], row[f"{key}_std"]
    if not math.isfinite(m):
        return "–"
    if row["episodes"] > 1:
        return f"{fmt.format(m * scale)} ± {fmt.format(s * scale)}"
    return fmt.format(m * scale)


def machine_description() -> str:
    m = machine_info()
    return f"{m.cpu}, {m.logical_cores} CPUs, {m.system} {m.release}, Python {m.python}"


def write_outputs(res: CompareResult, out_dir: str | Path) -> dict[str, Path]:
    """``compare.md``, ``compare.csv``, ``compare_episodes.csv`` and ``compare/force_<obs>.png``
    under ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": out / "compare.csv",
        "episodes_csv": out / "compare_episodes.csv",
        "md": out / "compare.md",
    }
    stat_keys = [k for k in SCORE_KEYS if k not in ("terminated", "samples")]
    with paths["csv"].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "controller",
                "obs",
                "speed_pct",
                "speed_mm_s",
                "episodes",
                "terminated",
                *[f"{k}_{s}" for k in stat_keys for s in ("mean", "std")],
            ]
        )
        for (name, obs, speed), row in res.rows.items():
            w.writerow(
                [
                    name,
                    obs,
                    f"{speed:g}",
                    f"{speed * 10:g}",
                    row["episodes"],
                    row["terminated"],
                    *[_num(row[f"{k}_{s}"]) for k in stat_keys for s in ("mean", "std")],
                ]
            )
    with paths["episodes_csv"].open("w", newline="") as f:
        keys = ["controller", "obs", "speed_pct", "seed", *SCORE_KEYS]
        w = csv.writer(f)
        w.writerow(keys)
        for sc in res.episode_scores:
            w.writerow([_num(sc.get(k)) for k in keys])
    figures = plot_compare(res, out / "compare")
    paths.update({f"png_{o}": p for o, p in figures.items()})
    paths["md"].write_text(markdown(res, {o: p.relative_to(out) for o, p in figures.items()}))
    return paths


def _num(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    return str(v)


def _versions() -> str:
    names = ("tactile_gym", "gymnasium", "numpy", "onnxruntime")
    return ", ".join(f"{k} {v}" for k, v in package_versions(names).items())


def plot_obs(res: CompareResult) -> str | None:
    """The obs mode of the headline figure: the best of ffpm_ewrc > ffpm > ft > oracle that ran."""
    for o in PLOT_OBS_PREFERENCE:
        if o in res.obs_modes:
            return o
    return res.obs_modes[0] if res.obs_modes else None


def markdown(res: CompareResult, figures: Mapping[str, Path]) -> str:
    seeds = f"{res.seed}..{res.seed + res.episodes - 1}" if res.episodes > 1 else f"{res.seed}"
    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Force-tracking comparison",
        "",
        f"- Command: `{res.command or 'tactile-gym compare'}`",
        f"- Env: `{res.env_id}` (300 mm straight track over two M8 nuts, desired force 2 N), "
        f"{res.episodes} episode(s) per row, env seeds {seeds} (the same for every controller)"
        + (f"; env kwargs `{json.dumps(res.env_kwargs)}`" if res.env_kwargs else ""),
        f"- Machine: {machine_description()}",
        f"- Software: {_versions()}; git {git_commit()}",
        f"- Date: {now}; wall time {res.wall_s:.1f} s",
        "",
        "Every controller acts on the force of the row's observation mode (`oracle`: the true "
        "contact force; `ft`: the wrist F/T reading, 80 ms late, low-passed, noisy; `ffpm_ewrc`: "
        "the FFPM + EWRC estimate from the TacTip camera). Every metric is on the TRUE normal "
        "force. Speeds are % of the robot's 1000 mm/s (2 % = 20 mm/s).",
        "",
    ]
    if res.skipped_obs:
        lines += ["Observation modes not run:", ""]
        lines += [f"- `{o}`: {why}" for o, why in res.skipped_obs.items()]
        lines.append("")
    lines += ["## Controllers", "", "| Controller | What it is |", "|---|---|"]
    lines += [f"| `{n}` | {d} |" for n, d in res.described.items()]
    if res.obs_only:
        lines += ["", "Policy cards run on their own obs mode only:", ""]
        lines += [f"- `{n}` {why}." for n, why in res.obs_only.items()]
    lines += ["", "## Metrics", "", *METRIC_DOC, ""]
    summary = summary_lines(res)
    if summary:
        lines += ["## PID-VA against the best learned policy", "", *summary, ""]
    lines += ["## Results", ""]
    header = ["Controller", "Obs", "Speed (%)", *[c[0] for c in MD_COLUMNS], "terminated"]
    for obs in res.obs_modes:
        lines += [
            f"### obs `{obs}`",
            "",
            "| " + " | ".join(header) + " |",
            "|" + "|".join(["---"] * 3 + ["---:"] * (len(header) - 3)) + "|",
        ]
        for speed in res.speeds:
            for name in res.controllers:
                row = res.rows.get((name, obs, speed))
                if row is None:
                    continue
                cells = [_cell(row, key, fmt) for _, key, fmt in MD_COLUMNS]
                term = f"{row['terminated']}/{row['episodes']}"
                lines.append(
                    f"| `{name}` | {obs} | {speed:g} | " + " | ".join(cells) + f" | {term} |"
                )
        lines.append("")
    if figures:
        lines += [
            "## Force vs time (Fig. 8 style)",
            "",
            f"First episode (seed {res.seed}) of each controller; nut regions shaded, desired "
            "force dashed.",
            "",
        ]
        best = plot_obs(res)
        for obs in sorted(figures, key=lambda o: (o != best, o)):
            lines += [
                f"obs `{obs}`:",
                "",
                f"![force vs time, obs {obs}]({figures[obs].as_posix()})",
                "",
            ]
    return "\n".join(lines)


METRIC_DOC = (
    "All on the true normal force F against the desired F_d = 2 N, e = F − F_d, every control "
    "step (200 Hz) weighted equally, over the part of the episode that ran; mean ± std over the "
    "episodes (population std).",
    "",
    "- **RMSE**, **MAE**: sqrt(mean e²) and mean |e| over the episode.",
    "- **RMSE track**: the RMSE over the whole track, counting the steps an early-ended episode "
    "did not run as lost contact (e = −F_d): equal to RMSE for a completed episode, and the fair "
    "single number to rank controllers by (an early safety stop is not rewarded).",
    "- **RMSE / MAE nuts**, **off nuts**: the same over the steps inside / outside the nut regions "
    "(the env's `in_nut_region`: the dome is over a nut).",
    "- **max overshoot**: max(F − F_d) inside the nut regions (the force rise on impact).",
    "- **deepest drop**: max(F_d − F) inside the nut regions (the drop after the lift; 2 N = lost "
    "contact).",
    "- **out of contact**: time with F < 0.05 N (the env's contact threshold).",
    "- **within ±0.2 N**: share of steps with |e| ≤ 0.2 N (the paper's tracking error at 2 %).",
    "- **track done**: share of the track covered when the episode ended (100 % unless "
    "terminated).",
    "- **terminated**: episodes ended early by the env (true force > 25 N, or > 0.5 s out of "
    "contact); their other metrics cover only the part before the end, so compare them with care.",
)


def summary_lines(res: CompareResult) -> list[str]:
    """Per obs and speed: PID-VA's RMSE (all / nuts) against the best policy's."""
    learned = [n for n in res.controllers if n not in CONTROLLER_NAMES]
    if "pid-va" not in res.controllers or not learned:
        return []
    lines = [
        "Best learned policy by RMSE over the whole track (lower is better; the part of the track "
        "an "
        "early-ended episode missed counts as lost contact).",
        "",
        "| Obs | Speed (%) | PID-VA RMSE track (N) | PID-VA RMSE nuts (N) | PID-VA track done (%) "
        "| best policy | its RMSE track (N) | its RMSE nuts (N) | its track done (%) | beats "
        "PID-VA |",
        "|---|---:|---:|---:|---:|---|---:|---:|---:|---|",
    ]
    for obs in res.obs_modes:
        for speed in res.speeds:
            pid = res.rows.get(("pid-va", obs, speed))
            cands = [(res.rows[(n, obs, speed)], n) for n in learned if (n, obs, speed) in res.rows]
            if pid is None or not cands:
                continue
            row, name = min(cands, key=lambda c: c[0]["rmse_track_n_mean"])
            better = row["rmse_track_n_mean"] < pid["rmse_track_n_mean"]
            lines.append(
                f"| {obs} | {speed:g} | {pid['rmse_track_n_mean']:.3f} | "
                f"{_fmt(pid['rmse_nut_n_mean'])} | "
                f"{100 * pid['track_done_mean']:.0f} | `{name}` | {row['rmse_track_n_mean']:.3f} | "
                f"{_fmt(row['rmse_nut_n_mean'])} | {100 * row['track_done_mean']:.0f} | "
                f"{'yes' if better else 'no'} |"
            )
    return lines


def _fmt(v: float) -> str:
    return "–" if not math.isfinite(v) else f"{v:.3f}"


def plot_compare(res: CompareResult, out_dir: Path) -> dict[str, Path]:
    """One figure per obs mode: a panel per speed, force vs time, one line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Path] = {}
    colors = [plt.get_cmap("tab10")(i) for i in range(10)]
    for obs in res.obs_modes:
        speeds = [s for s in res.speeds if any((n, obs, s) in res.traces for n in res.controllers)]
        if not speeds:
            continue
        fig, axes = plt.subplots(
            len(speeds), 1, figsize=(10, 2.6 * len(speeds) + 0.6), dpi=110, squeeze=False
        )
        for ax, speed in zip(axes[:, 0], speeds, strict=True):
            traces = [
                res.traces[(n, obs, speed)]
                for n in res.controllers
                if (n, obs, speed) in res.traces
            ]
            # The nut regions of the longest episode (an early-ended one may not reach them all).
            longest = max(traces, key=lambda tr: len(tr["time_s"]))
            t = np.asarray(longest["time_s"])
            shade_nut_regions(ax, t, longest["in_nut_region"], color="tab:red", alpha=0.10)
            ax.axhline(
                float(longest["desired_force_n"]), color="k", ls="--", lw=1.1, label="desired"
            )
            ax.set_xlim(t[0], t[-1])
            for i, name in enumerate(res.controllers):
                tr = res.traces.get((name, obs, speed))
                if tr is None:
                    continue
                t = np.asarray(tr["time_s"])
                end = " (terminated)" if tr["terminated"] else ""
                ax.plot(
                    t,
                    np.asarray(tr["force_true"])[:, 2],
                    lw=1.0,
                    color=colors[i % len(colors)],
                    label=f"{name}{end}",
                )
            ax.set_title(f"{speed:g} % ({speed * 10:g} mm/s), obs {obs}", fontsize=10)
            ax.set_ylabel("true Fz (N)")
            ax.grid(alpha=0.3)
            ax.set_ylim(bottom=0.0)
            ax.legend(loc="upper right", fontsize=7, ncols=3)
        axes[-1, 0].set_xlabel("time (s)")
        fig.tight_layout()
        path = out_dir / f"force_{obs}.png"
        fig.savefig(path)
        plt.close(fig)
        figures[obs] = path
    return figures


def result_json(res: CompareResult) -> str:
    """The aggregate rows as JSON (for ``--json``)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    rows = [{"controller": n, "obs": o, "speed_pct": s, **r} for (n, o, s), r in res.rows.items()]
    return json.dumps(
        clean(
            {
                "env": res.env_id,
                "seed": res.seed,
                "episodes": res.episodes,
                "wall_s": res.wall_s,
                "skipped_obs": res.skipped_obs,
                "obs_only": res.obs_only,
                "rows": rows,
            }
        ),
        allow_nan=False,
    )
