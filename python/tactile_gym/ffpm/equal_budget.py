"""``tactile-gym report equal-budget``: Table I with every model trained on the same windows for
the same time, scored on the same test split, with paired confidence intervals.

``report ffpm`` reports the models as they were trained over the project's history (different
budgets, data and widths). This report is the controlled comparison the force-model issue asks
for: every model under ``--models`` in :data:`ROWS` (``NAME.onnx`` + ``NAME.json`` from
``train-ffpm``; ``scripts/ffpm_v2_runs.sh`` trains them) is run through onnxruntime on every
T-window of ``--data``'s test split and scored on each window's last frame, exactly as ``report
ffpm`` scores (:func:`tactile_gym.ffpm.report._score`). A model whose record names another
dataset is not scored. The budget each row got is read from its record and printed beside its
scores, so an unequal row shows: the wall-clock cap (``--max-minutes``; it includes the
per-epoch validations, and the last validation runs after it), the minutes spent in optimiser
steps, torch threads, windows seen and epochs.

**Paired comparison.** FFPM against each other row, per test episode: the MAE over the frames
both models scored (a T-frame model scores each episode's frames from the T-th on), then the
mean of the per-episode differences with its 95 % paired-bootstrap interval over episodes
(:func:`tactile_gym.benchmarks.stats.paired_difference`). "FFPM beats" a row when that interval
lies wholly below zero.

``--reference`` adds one row that was *not* trained on this data (by default the shipped FFPM,
trained on the tactip-v1 sensor): what a model costs when the sensor's images change under it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.benchmarks.stats import Estimate, paired_difference
from tactile_gym.commands.subcommand import recorded_command, subcommand
from tactile_gym.reporting import git_commit, machine_info, produced_by, table, utc_now

from .dataset import SplitArrays
from .evaluate import predict_every_frame
from .fig1c_check import WINDOW_MM
from .metrics import force_metrics
from .report import Scored, _Data, _per_speed_compare, _score

__all__ = [
    "ROWS",
    "TABLE2",
    "TABLE3",
    "add_equal_budget_parser",
    "build_equal_budget_report",
    "episode_mae_difference",
    "paired_episode_mae",
]

HEAD = "ffpm_t4"
#: Table I: (file stem under --models, label), FFPM first. FFPM's seed rows are its own recipe
#: again (how far seeds differ), so they are not baselines FFPM must beat; CNN-GRU, its closest
#: baseline, has a second seed too, and so has the single-frame CNN of Fig. 1c.
ROWS = (
    (HEAD, "FFPM (T=4)"),
    ("ffpm_t4_seed1", "FFPM (T=4), seed 1"),
    ("ffpm_t4_seed2", "FFPM (T=4), seed 2"),
    ("mamba_sea", "Mamba-Sea (T=4, mambapy scan)"),
    ("cnn_gru", "CNN-GRU (T=4)"),
    ("cnn_gru_seed1", "CNN-GRU (T=4), seed 1"),
    ("cnn_vit", "CNN-ViT (T=4)"),
    ("cnn", "CNN, single frame"),
    ("cnn_seed1", "CNN, single frame, seed 1"),
    ("efficientvit", "EfficientViT-M0, single frame"),
)
SAME_RECIPE = ("ffpm_t4_seed1", "ffpm_t4_seed2")
#: CNN-GRU's seeds, each compared with every FFPM seed.
CNN_GRU_SEEDS = ("cnn_gru", "cnn_gru_seed1")
#: Table II: T → file stem (T = 4 is Table I's FFPM).
TABLE2 = {1: "ffpm_t1", 2: "ffpm_t2", 4: HEAD, 8: "ffpm_t8", 16: "ffpm_t16"}
#: Table III: (file stem, flow extractor, temporal attention); "both" is Table I's FFPM.
TABLE3 = (
    (HEAD, True, True),
    ("ffpm_no_attention", True, False),
    ("ffpm_no_extractor", False, True),
    ("ffpm_neither", False, False),
)
#: The paper's Table I figures for FFPM, the targets of the force-model issue.
TARGETS = {"mae_n": 0.08, "mape_pct": 12.54, "r2": 0.99}


def paired_episode_mae(data: _Data, a: Scored, b: Scored) -> Estimate:
    """Mean over test episodes of MAE(a) − MAE(b), each on the frames both scored, with its CI."""
    assert a.pred is not None and b.pred is not None
    return episode_mae_difference(data.test, a.pred, b.pred)


def episode_mae_difference(test: SplitArrays, pred_a: np.ndarray, pred_b: np.ndarray) -> Estimate:
    """``paired_episode_mae`` for two [N, 3] estimates over ``test``'s frames (NaN: unscored)."""
    true = test.force_true
    both = np.isfinite(pred_a[:, 0]) & np.isfinite(pred_b[:, 0])
    da: list[float | None] = []
    db: list[float | None] = []
    for k in range(len(test.episode_ids)):
        lo, hi = int(test.offsets[k]), int(test.offsets[k + 1])
        sel = np.arange(lo, hi)[both[lo:hi]]
        if sel.size == 0:
            da.append(None)
            db.append(None)
            continue
        da.append(float(np.abs(pred_a[sel] - true[sel]).mean()))
        db.append(float(np.abs(pred_b[sel] - true[sel]).mean()))
    return paired_difference(da, db)


def _ffpm_beats(d: Estimate) -> bool:
    return d.excludes_zero and d.mean < 0


def _versus(data: _Data, head: Scored, s: Scored, name: str = "FFPM") -> str:
    """``head`` − row on paired per-episode MAE, with its interval and what it says."""
    if s is head:
        return "—"
    if not head.ok or head.pred is None or s.pred is None:
        return "n/a"
    d = paired_episode_mae(data, head, s)
    verdict = f"{name} better" if _ffpm_beats(d) else ("row better" if d.excludes_zero else "tie")
    return f"{d.mean:+.4f} [{d.low:+.4f}, {d.high:+.4f}] {verdict}"


def _reference(path: Path, data: _Data, threads: int) -> dict[str, Any]:
    """Test metrics of a model trained elsewhere (no dataset check: that is the point; its
    files' hashes are checked, as every scored model's are)."""
    pred = predict_every_frame(path, data.test, threads)
    scored = np.isfinite(pred[:, 0])
    return force_metrics(pred[scored], data.test.force_true[scored])


def _budget_cells(s: Scored) -> list[str]:
    """The wall-clock cap (minutes), the minutes spent in optimiser steps within it, torch
    threads, windows seen and epochs (windows seen / train windows)."""
    r = s.record
    seen = int(r.get("windows_seen", 0))
    train_windows = int(r.get("dataset", {}).get("train_windows") or 0)
    cap = r.get("args", {}).get("max_minutes")
    return [
        f"{float(cap):g}" if cap else "none",
        f"{float(r.get('step_time_s', float('nan'))) / 60:.1f}",
        str(r.get("args", {}).get("threads", "?")),
        f"{seen:,}",
        f"{seen / train_windows:.2f}" if train_windows else "?",
    ]


def _metric_cells(m: dict[str, Any]) -> list[str]:
    per_axis = m.get("per_axis") or {}
    axes = [per_axis.get(a, {}).get("mae_n", float("nan")) for a in ("x", "y", "z")]
    return [
        f"{m['mae_n']:.4f}",
        " / ".join(f"{v:.3f}" for v in axes),
        f"{m['mse_n2']:.4f}",
        f"{m['mape_pct']:.2f}",
        f"{m['r2']:.4f}",
    ]


def _plot(rows: Sequence[Scored], data: _Data, path: Path) -> None:
    """Test MAE per sliding speed, one line per model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    speeds = sorted(set(data.test.speed_mm_s.tolist()))
    for s in rows:
        if s.pred is None:
            continue
        ok = np.isfinite(s.pred[:, 0])
        err = np.abs(s.pred - data.test.force_true)
        mae = [float(err[ok & (data.speed == v)].mean()) for v in speeds]
        ax.plot(speeds, mae, marker="o", label=s.label)
    ax.set_xlabel("sliding speed (mm/s)")
    ax.set_ylabel("test MAE, 3 axes (N)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _table1(
    rows: Sequence[Scored], data: _Data, ref: dict[str, Any] | None, reference: Any
) -> list[str]:
    head = rows[0]
    header = [
        "model", "cap min", "step min", "threads", "windows seen", "epochs", "params", "ONNX MB",
        "latency ms (window)", "MAE (N)", "MAE x / y / z", "MSE", "MAPE %", "R²",
        "FFPM − row, per-episode MAE (95 % CI)",
    ]  # fmt: skip
    cells: list[list[str]] = []
    for s in rows:
        if not s.ok:
            cells.append([s.label, str(s.error), *["–"] * (len(header) - 2)])
            continue
        cells.append(
            [
                s.label,
                *_budget_cells(s),
                f"{s.record.get('parameters', 0):,}",
                f"{s.size_mb:.2f}",
                f"{s.latency_ms:.2f}",
                *_metric_cells(s.metrics),
                _versus(data, head, s),
            ]
        )
    if ref is not None:
        cells.append(
            [f"reference: `{reference}` (not trained on these frames)", *["–"] * 8]
            + _metric_cells(ref)
            + ["–"]
        )
    return table(header, cells)


def _table2(by_key: dict[str, Scored], data: _Data) -> list[str]:
    """The paper's Table II columns: MAE, inference time, FPS, test loss; plus the budget."""
    head = by_key[HEAD]
    header = [
        "T", "windows seen", "epochs", "MAE (N)", "latency ms (window)", "FPS",
        "stream ms per frame", "test loss", "T=4 − row, per-episode MAE (95 % CI)",
    ]  # fmt: skip
    cells: list[list[str]] = []
    for t, key in TABLE2.items():
        s = by_key[key]
        if not s.ok:
            cells.append([str(t), str(s.error), *["–"] * (len(header) - 2)])
            continue
        stream = f"{s.stream_latency_ms:.2f}" if s.stream_latency_ms is not None else "–"
        cells.append(
            [
                str(t),
                *_budget_cells(s)[3:],
                f"{s.metrics['mae_n']:.4f}",
                f"{s.latency_ms:.2f}",
                f"{1000.0 / s.latency_ms:.0f}",
                stream,
                f"{s.test_loss:.4f}",
                _versus(data, head, s, "T=4"),
            ]
        )
    return table(header, cells)


def _table3(by_key: dict[str, Scored], data: _Data) -> list[str]:
    head = by_key[HEAD]
    header = [
        "flow extractor (Eq. 1)", "temporal attention (Eq. 5–6)", "windows seen", "MAE (N)",
        "MSE", "R²", "test loss", "both − row, per-episode MAE (95 % CI)",
    ]  # fmt: skip
    cells: list[list[str]] = []
    for key, extractor, attention in TABLE3:
        s = by_key[key]
        flags = ["yes" if extractor else "no", "yes" if attention else "no"]
        if not s.ok:
            cells.append([*flags, str(s.error), *["–"] * (len(header) - 3)])
            continue
        m = s.metrics
        cells.append(
            [
                *flags,
                _budget_cells(s)[3],
                f"{m['mae_n']:.4f}",
                f"{m['mse_n2']:.4f}",
                f"{m['r2']:.4f}",
                f"{s.test_loss:.4f}",
                _versus(data, head, s, "both"),
            ]
        )
    return table(header, cells)


def _fig1c(by_key: dict[str, Scored], data: _Data) -> list[str]:
    """Fig. 1c on these frames: the single-frame CNN against FFPM per sliding speed, on the
    frames both scored, and the sensor issue's acceptance checks on them, with the F_z SSIM
    over 0.5 s windows and over windows of equal sliding (``fig1c_check``)."""
    cnn, head = by_key["cnn"], by_key[HEAD]
    if not (cnn.ok and head.ok and cnn.pred is not None and head.pred is not None):
        return ["Not drawn: the single-frame CNN or FFPM was not scored."]
    cmp = _per_speed_compare(data, cnn, head)
    speeds = [k for k in cmp if k != "all"]
    mm = f"{WINDOW_MM:g} mm"
    header = [
        "speed (mm/s)", "frames", "CNN MAE", "FFPM MAE", "CNN − FFPM", "CNN SSIM F_z",
        "FFPM SSIM F_z", f"CNN SSIM F_z, {mm}", f"FFPM SSIM F_z, {mm}", "CNN SSIM \\|F_xy\\|",
        "FFPM SSIM \\|F_xy\\|",
    ]  # fmt: skip
    cells = []
    for v in [*speeds, "all"]:
        r = cmp[v]
        a, b = r["a"], r["b"]
        cells.append(
            [
                v,
                str(r["n_frames"]),
                f"{a['mae_n']:.4f}",
                f"{b['mae_n']:.4f}",
                f"{a['mae_n'] - b['mae_n']:+.4f}",
                *(f"{m[k]:.3f}" for k in ("ssim_fz", "ssim_fz_distance") for m in (a, b)),
                f"{a['ssim_fxy']:.3f}",
                f"{b['ssim_fxy']:.3f}",
            ]
        )
    slow, fast = cmp[speeds[0]]["a"], cmp[speeds[-1]]["a"]
    cnn_mae = [cmp[v]["a"]["mae_n"] for v in speeds]
    gap = [cmp[v]["a"]["mae_n"] - cmp[v]["b"]["mae_n"] for v in speeds]

    def said(ok: bool) -> str:
        return "met" if ok else "missed"

    def ssim_check(row: dict[str, float], bound: str, ok: Callable[[float], bool]) -> str:
        time_w, dist_w = row["ssim_fz"], row["ssim_fz_distance"]
        text = f"{time_w:.3f} over 0.5 s windows, {said(ok(time_w))}"
        if np.isfinite(dist_w):
            text += f"; {dist_w:.3f} over {mm} windows, {said(ok(dist_w))}"
        return f"({bound}): {text}."

    rising = all(x < y for x, y in zip(cnn_mae, cnn_mae[1:], strict=False))
    growing = all(x < y for x, y in zip(gap, gap[1:], strict=False))
    return [
        *table(header, cells),
        "",
        "The sensor issue's Fig. 1c checks on these frames (SSIM: the per-episode mean of "
        "`report ffpm`'s 1-D SSIM of the F_z trace, on the frames both models scored, over "
        f"windows of 25 frames and of {mm} of sliding, `fig1c_check`'s two windows):",
        "",
        f"- CNN F_z SSIM at {speeds[0]} mm/s {ssim_check(slow, '≥ 0.9', lambda x: x >= 0.9)}",
        f"- CNN F_z SSIM at {speeds[-1]} mm/s {ssim_check(fast, '≤ 0.75', lambda x: x <= 0.75)}",
        f"- CNN MAE rising with speed ({' → '.join(f'{x:.3f}' for x in cnn_mae)}): {said(rising)}.",
        f"- FFPM's advantage growing with speed ({' → '.join(f'{x:+.3f}' for x in gap)}): "
        f"{said(growing)}.",
    ]


def _targets(rows: Sequence[Scored], data: _Data) -> list[str]:
    head = rows[0]
    if not head.ok:
        return [f"- FFPM: {head.error}."]
    hm = head.metrics
    met = {
        "mae_n": hm["mae_n"] <= TARGETS["mae_n"],
        "mape_pct": hm["mape_pct"] < TARGETS["mape_pct"],
        "r2": hm["r2"] >= TARGETS["r2"],
    }

    def said(key: str) -> str:
        return "met" if met[key] else "missed"

    others = [
        s
        for s in rows[1:]
        if s.key not in SAME_RECIPE and s.ok and s.pred is not None and head.pred is not None
    ]
    beaten = [s for s in others if _ffpm_beats(paired_episode_mae(data, head, s))]
    return [
        f"- FFPM test MAE {hm['mae_n']:.4f} N (the paper's 0.08): {said('mae_n')}.",
        f"- MAPE {hm['mape_pct']:.2f} % (the paper's < 12.54 %): {said('mape_pct')}.",
        f"- R² {hm['r2']:.4f} (the paper's ≥ 0.99): {said('r2')}.",
        f"- FFPM beats {len(beaten)} of the {len(others)} baselines scored here on paired "
        f"per-episode MAE ({', '.join(s.label for s in beaten) or 'none'}).",
        *_seed_lines(rows, data),
    ]


def _seed_lines(rows: Sequence[Scored], data: _Data) -> list[str]:
    """Every FFPM seed against every CNN-GRU seed (the closest baseline), and FFPM's seeds
    against each other, on paired per-episode MAE: is the lead larger than the seed spread?"""
    by_key = {s.key: s for s in rows if s.ok and s.pred is not None}
    ffpm = [by_key[k] for k in (HEAD, *SAME_RECIPE) if k in by_key]
    gru = [by_key[k] for k in CNN_GRU_SEEDS if k in by_key]
    if len(ffpm) < 2 and len(gru) < 2:
        return []

    def pairs(rows: list[tuple[Scored, Scored]]) -> tuple[list[Estimate], str]:
        ds = [paired_episode_mae(data, a, b) for a, b in rows]
        text = "; ".join(
            f"{a.label} − {b.label} {d.mean:+.4f} [{d.low:+.4f}, {d.high:+.4f}]"
            for (a, b), d in zip(rows, ds, strict=True)
        )
        return ds, text

    cross, text = pairs([(a, b) for a in ffpm for b in gru])
    wins = sum(_ffpm_beats(d) for d in cross)
    lines = [f"- Over seeds, FFPM beats CNN-GRU in {wins} of the {len(cross)} seed pairs: {text}."]
    within = [(a, b) for i, a in enumerate(ffpm) for b in ffpm[i + 1 :]]
    if within:
        lines.append(f"- FFPM's seeds against each other: {pairs(within)[1]}.")
    return lines


def build_equal_budget_report(
    models_dir: str | Path,
    data_dir: str | Path,
    out_md: str | Path,
    *,
    reference: str | Path | None = None,
    threads: int = 1,
    latency_runs: int = 200,
    command: str | None = None,
    note: str = "",
    progress: bool = True,
) -> Path:
    """Scores every model of Tables I–III found under ``models_dir`` and writes the report (and
    its JSON and plot beside it, each written whole and then renamed into place)."""
    t0 = time.perf_counter()
    models, out_md = Path(models_dir), Path(out_md)
    data = _Data(Path(data_dir))
    labels = dict(ROWS)
    labels.update({key: f"FFPM T={t}" for t, key in TABLE2.items() if key not in labels})
    labels.update({key: key for key, _, _ in TABLE3 if key not in labels})
    by_key: dict[str, Scored] = {}
    for key, label in labels.items():
        if progress:
            print(f"scoring {key}", file=sys.stderr)
        by_key[key] = _score(key, label, models, data, threads=threads, runs=latency_runs)
    rows = [by_key[k] for k, _ in ROWS]
    ref = _reference(Path(reference), data, threads) if reference else None
    plots = out_md.with_suffix("")
    _plot([s for s in rows if s.ok], data, plots / "per_speed_mae.png")

    m = machine_info()
    header = {
        "seed": 0,
        "commit": git_commit(),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": utc_now().strftime("%Y-%m-%d %H:%M UTC"),
    }
    cmd = command or "tactile-gym report equal-budget"
    L = ["# Tables I–III at an equal budget", ""]
    L += [
        f"{produced_by(cmd, header, time.perf_counter() - t0)} Test split of `{data.path}` "
        f"({len(data.test.episode_ids)} episodes, {len(data.test)} frames; episodes, seeds and "
        "plates that no model trained or was selected on); every row trained with seed 0 but those "
        "that say otherwise. The module docstring of `tactile_gym.ffpm.equal_budget` has "
        "the definitions.",
        "",
    ]
    if note:
        L += [note, ""]
    L += ["## Table I", "", *_table1(rows, data, ref, reference), ""]
    L += [f"![test MAE per speed]({plots.name}/per_speed_mae.png)", ""]
    L += ["## Table II: frames per window", "", *_table2(by_key, data), ""]
    L += ["## Table III: flow extractor × temporal attention (T = 4)", ""]
    L += [*_table3(by_key, data), ""]
    L += ["## Fig. 1c: one frame against a frame stack, per speed", ""]
    L += [*_fig1c(by_key, data), ""]
    L += ["## Targets", "", *_targets(rows, data), ""]
    out_md.parent.mkdir(parents=True, exist_ok=True)
    staged = out_md.with_name(out_md.name + ".partial")
    staged.write_text("\n".join(L))
    staged.replace(out_md)
    out_json = out_md.with_suffix(".json")
    payload = {
        "data": str(data.path),
        "manifest_sha256": data.sha,
        "models": [
            {"key": s.key, "label": s.label, "error": s.error, "metrics": s.metrics,
             "latency_ms": s.latency_ms, "stream_latency_ms": s.stream_latency_ms,
             "size_mb": s.size_mb, "test_loss": s.test_loss,
             "train_time_s": s.record.get("train_time_s"),
             "windows_seen": s.record.get("windows_seen")}
            for s in by_key.values()
        ],
        "reference": {"path": str(reference), "metrics": ref} if ref is not None else None,
    }  # fmt: skip
    staged_json = out_json.with_name(out_json.name + ".partial")
    staged_json.write_text(json.dumps(payload, indent=1, default=float))
    staged_json.replace(out_json)
    return out_md


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--models", type=Path, required=True, help="folder of the ROWS' NAME.onnx/.json")
    p.add_argument("--data", type=Path, required=True, help="dataset whose test split scores them")
    p.add_argument("--out", type=Path, required=True, help="report file (.md; .json beside it)")
    p.add_argument(
        "--reference",
        type=Path,
        default=None,
        help="a model trained elsewhere to score on the same split (e.g. models/ffpm_t4.onnx)",
    )
    p.add_argument("--note", default="", help="a paragraph to put under the provenance line")
    p.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    p.add_argument("--latency-runs", type=int, default=200, help="runs per latency median")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    path = build_equal_budget_report(
        args.models,
        args.data,
        args.out,
        reference=args.reference,
        threads=args.threads,
        latency_runs=args.latency_runs,
        command=recorded_command(args),
        note=args.note,
        progress=not args.quiet,
    )
    print(f"wrote {path}")
    return 0


add_equal_budget_parser = subcommand(
    "equal-budget", "Table I with every model at one training budget", __doc__, _add_arguments
)
