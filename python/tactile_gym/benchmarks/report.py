"""The benchmark's outputs: ``benchmark.md`` (the leaderboard with CIs and provenance),
``benchmark.csv`` (one row per episode), ``benchmark.json`` (cells + provenance) and
``benchmark/force_<band>.png`` (Fig. 8-style force traces on the nominal track, per band); any
other stem than ``benchmark`` may be chosen. Every file is written beside its destination and
renamed into place when complete."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.benchmarks.leaderboard import BASELINE, Cell
from tactile_gym.benchmarks.runner import SCORE_FIELDS, EpisodeResult
from tactile_gym.benchmarks.stats import Estimate
from tactile_gym.fileio import atomic_path, atomic_write_text
from tactile_gym.plotting import shade_nut_regions
from tactile_gym.reporting.markdown import table
from tactile_gym.reporting.numbers import fixed

__all__ = ["BenchmarkRun", "write_outputs"]


@dataclass(frozen=True)
class BenchmarkRun:
    """Everything a report needs: the results, the cells, and how they were made."""

    suite: str
    split: str
    results: list[EpisodeResult]
    cells: list[Cell]
    provenance: dict[str, Any]


def _ci(e: Estimate | None, digits: int = 3, scale: float = 1.0) -> str:
    if e is None or e.n == 0 or not math.isfinite(e.mean):
        return "–"
    lo, hi = fixed(e.low * scale, digits), fixed(e.high * scale, digits)
    return f"{fixed(e.mean * scale, digits)} [{lo}, {hi}]"


def _vs(cell: Cell, metric: str) -> str:
    d = cell.vs_baseline.get(metric)
    if cell.entrant == BASELINE:
        return "(baseline)"
    if d is None or d.n == 0:
        return "–"
    mark = " **beats**" if d.excludes_zero and d.mean < 0 else ""
    return f"{d.mean:+.3f} [{d.low:+.3f}, {d.high:+.3f}]{mark}"


def _leaderboard_lines(cells: Sequence[Cell], row: str) -> list[str]:
    header = [
        "entrant",
        "obs",
        "band (%)",
        "n",
        "RMSE track (N)",
        "Δ vs PID-VA",
        "RMSE nuts (N)",
        "Δ nuts vs PID-VA",
        "RMSE off nuts (N)",
        "overshoot (N)",
        "drop (N)",
        "±0.2 N (%)",
        "stopped",
    ]
    rows = []
    for c in cells:
        if c.row != row:
            continue
        m = c.metrics
        rows.append(
            [
                f"`{c.entrant}`",
                f"`{c.obs_mode}`",
                c.band,
                str(c.episodes),
                _ci(m["rmse_track_n"]),
                _vs(c, "rmse_track_n"),
                _ci(m["rmse_nut_n"]),
                _vs(c, "rmse_nut_n"),
                _ci(m["rmse_off_nut_n"]),
                fixed(m["nut_max_overshoot_n"].mean, 2),
                fixed(m["nut_deepest_drop_n"].mean, 2),
                fixed(m["within_band_share"].mean * 100.0, 1),
                str(c.terminated),
            ]
        )
    return table(header, rows, "llrrrrrrrrrrr")


def headline_lines(cells: Sequence[Cell]) -> list[str]:
    """RMSE over the track per entrant x observation (rows) and speed band (columns), on the
    generated test tracks: the table the README quotes. ``**`` marks a paired win over PID-VA."""
    bands = list(dict.fromkeys(c.band for c in cells if c.row == "suite"))
    rows: dict[tuple[str, str], dict[str, str]] = {}
    for c in cells:
        if c.row != "suite":
            continue
        text = fixed(c.metrics["rmse_track_n"].mean, 3)
        rows.setdefault((c.entrant, c.obs_mode), {})[c.band] = (
            f"**{text}**" if c.beats_baseline else text
        )
    header = ["entrant", "obs", *(f"{b} %" for b in bands)]
    body = [[f"`{e}`", f"`{o}`", *(r.get(b, "–") for b in bands)] for (e, o), r in rows.items()]
    return table(header, body, "ll" + "r" * len(bands))


def card_lines(cards: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """How each learned entrant was trained (from its card): budget, seed, the checkpoint
    selected on validation and its validation score, the training env and wall time."""

    def text(v: Any, fmt: str = "{}") -> str:
        return "–" if v is None else fmt.format(v)

    body = [
        [
            f"`{name}`",
            text(c.get("algo")),
            f"`{c.get('obs_mode')}`",
            text(c.get("action_mode")),
            text(c.get("frame_stack")),
            text(c.get("timesteps"), "{:,}"),
            text(c.get("seed")),
            text(c.get("selected_timesteps"), "{:,}"),
            text(c.get("val_rmse_track_n"), "{:.3f}"),
            text(c.get("vector_env")),
            text(None if c.get("wall_s") is None else c["wall_s"] / 60, "{:.0f}"),
        ]
        for name, c in cards.items()
    ]
    header = [
        "entrant", "algo", "obs", "action", "frame stack", "budget (steps)", "seed",
        "selected at", "val RMSE (N)", "training env", "wall (min)",
    ]  # fmt: skip
    stops = [f"- `{n}`: {c['stopped_early']}." for n, c in cards.items() if c.get("stopped_early")]
    return [*table(header, body, "llllrrrrrlr"), *([""] + stops if stops else [])]


def markdown(run: BenchmarkRun, figures: Mapping[str, Path], out_dir: Path) -> str:
    p = run.provenance
    lines = [
        f"# Benchmark `{run.suite}`, {run.split} split",
        "",
        f"Made by `{p['command']}` on {p['machine']} (git {p['git_commit']}, {p['versions']}), "
        f"{p['date']}; {p['episodes']} episodes in {p['wall_s']:.0f} s on {p['jobs']} workers.",
        "",
        "Each cell: the mean over the split's tracks of that speed band, with its 95 % "
        "percentile-bootstrap CI in brackets. Δ: the paired difference against PID-VA on the "
        "same tracks and observation (negative is better); **beats** when its CI lies below "
        "zero. RMSE track counts an early stop as lost contact for the rest of the track; the "
        "nut columns cover tracks with nuts only. Entrants act on the env's observation alone.",
        "",
        f"## Headline: RMSE over the track (N), generated {run.split} tracks",
        "",
        "Bold: the paired 95 % CI against PID-VA on the same observation lies below zero.",
        "",
        *headline_lines(run.cells),
        "",
        f"## Generated {run.split} tracks",
        "",
        *_leaderboard_lines(run.cells, "suite"),
    ]
    if p.get("cards"):
        lines += [
            "",
            "## Learned entrants: how they were trained",
            "",
            "From each policy card: trained on the train split, the checkpoint with the lowest "
            "mean track RMSE on the validation tracks selected (no test track was used). "
            "Training env `native`: the Rust-batched vector env on the train split; `python`: "
            "one `SuiteTrackEnv` per env. Wall time on the machine that trained it (often "
            "shared with other work).",
            "",
            *card_lines(p["cards"]),
        ]
    if any(c.row == "fig8" for c in run.cells):
        lines += [
            "",
            "## The paper's Fig. 8 track (two M8 nuts at 1/3 and 2/3, nominal plate and sensor)",
            "",
            "Only the sensor noise differs between these episodes (F/T and camera, by reset "
            "seed), so an entrant on `oracle` repeats one trajectory: its interval has no width.",
            "",
            *_leaderboard_lines(run.cells, "fig8"),
        ]
    if figures:
        lines += ["", "## Force traces on the Fig. 8 track", ""]
        for band, path in figures.items():
            lines.append(f"![{band} %]({path.relative_to(out_dir).as_posix()})")
    return "\n".join(lines) + "\n"


def episodes_csv(results: Sequence[EpisodeResult]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["entrant", "obs_mode", "track_id", "band", "nut_count", "nut_size", *SCORE_FIELDS])
    for r in results:
        t = r.track
        vals = ["" if r.scores[k] is None else f"{float(r.scores[k]):.6g}" for k in SCORE_FIELDS]
        w.writerow(
            [r.entrant, r.obs_mode, t.track_id, t.band, t.nut_count, t.nut_size or "", *vals]
        )
    return buf.getvalue()


def plot_band(results: Sequence[EpisodeResult], band: str, path: Path, fd: float) -> Path | None:
    """The true normal force of every entrant on the first Fig. 8 episode of ``band``."""
    traced = [r for r in results if r.trace is not None and r.track.band == band]
    if not traced:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4), dpi=110)
    nut = np.asarray(traced[0].trace["in_nut_region"], bool)  # type: ignore[index]
    t0 = np.asarray(traced[0].trace["time_s"])  # type: ignore[index]
    shade_nut_regions(ax, t0, nut)
    # One colour per entrant, one line style per observation: 12 lines stay tellable apart.
    names = list(dict.fromkeys(r.entrant for r in traced))
    modes = list(dict.fromkeys(r.obs_mode for r in traced))
    styles = ["-", "--", ":", "-."]
    for r in traced:
        tr = r.trace
        assert tr is not None
        ax.plot(
            tr["time_s"],
            np.asarray(tr["force_true"])[:, 2],
            lw=1.0,
            color=plt.get_cmap("tab10")(names.index(r.entrant) % 10),
            ls=styles[modes.index(r.obs_mode) % len(styles)],
            label=f"{r.entrant} ({r.obs_mode})",
        )
    ax.axhline(fd, color="k", ls="--", lw=0.8, label="desired")
    ax.set(xlabel="time (s)", ylabel="true normal force (N)", title=f"Fig. 8 track, {band} %")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def write_outputs(
    run: BenchmarkRun, out_dir: str | Path, desired_n: float, name: str = "benchmark"
) -> dict[str, Path]:
    """Writes ``NAME.md``, ``NAME.csv``, ``NAME.json`` and ``NAME/force_<band>.png`` under
    ``out_dir`` (each renamed into place when complete)."""
    out = Path(out_dir)
    figures: dict[str, Path] = {}
    for band in dict.fromkeys(c.band for c in run.cells):
        p = plot_band(run.results, band, out / name / f"force_{band}.png", desired_n)
        if p is not None:
            figures[band] = p
    body = {
        "suite": run.suite,
        "split": run.split,
        "provenance": run.provenance,
        "cells": [c.to_json() for c in run.cells],
    }
    paths = {
        "md": atomic_write_text(out / f"{name}.md", markdown(run, figures, out)),
        "csv": atomic_write_text(out / f"{name}.csv", episodes_csv(run.results)),
        "json": atomic_write_text(out / f"{name}.json", json.dumps(body, indent=1) + "\n"),
    }
    return {**paths, **{f"plot_{b}": p for b, p in figures.items()}}
