"""``tactile-gym report ffpm``: builds ``docs/results/ffpm.md`` from the trained models and the
dataset.

Everything in the report is computed by this command from the test split (episodes, seeds and
plates never trained on): each model's ONNX file is run through onnxruntime on every T-window of
the test episodes and scored on each window's last frame (:mod:`tactile_gym.ffpm.evaluate`), and
latency is measured now, on this machine. The training records (``NAME.json``) supply only the
provenance: command, seed, dataset hash, epochs, wall time, machine. A model whose record names a
different dataset (by manifest sha256) than the one given is not scored.

Expected files under ``--models`` (a missing one is listed as not run):

- ``ffpm_t4.onnx``                         the headline FFPM (T = 4, MobileNetV3-Small width 0.5,
``--data``)
-
``baselines/{ffpm_t4_extra,ffpm_t4_base,ffpm_t4_w1,cnn,cnn_extra,cnn_ft,cnn_gru,cnn_vit,efficientvit}.onnx``
Table I: FFPM at the paper's width 1.0 and the baselines (``--data``)
- ``table2/ffpm_t{1,2,4,8,16}.onnx``        Table II (``--table2-data``)
- ``table3/ffpm_{no_extractor,no_attention,neither}.onnx``  Table III; "both" is table2's T = 4

Definitions
===========

- MAE, MSE, MAPE, R²: :mod:`tactile_gym.ffpm.metrics` (MAPE over (sample, axis) pairs with
  \\|F_true\\| ≥ 0.1 N; pooled R²).
- Latency: median over ``--latency-runs`` onnxruntime runs (1 intra-op thread, batch 1, after
  warm-up) of one T-frame window through the full model, i.e. one force estimate; for FFPM also
  the streaming cost per new frame, encoder (one frame pair) + head (T features). FPS = 1000 /
  latency (ms).
- Test loss: Eq. 9 on the last frame of each test window in the model's normalised units, i.e.
  mean over windows of Σ_axes ((F̂ − F) / s)², s the training set's per-axis force std.
- Trace similarity (Fig. 1c): per test episode, the 1-D SSIM of the predicted vs true trace of
  the normal force F_z(t) and, separately, of the shear magnitude |F_xy|(t) = √(F_x² + F_y²) (the
  paper's Fig. 1b: slip speed changes mostly the X–Y forces): SSIM = mean over sliding windows of 25
  samples (0.5 s, stride 1, uniform weights)
  of (2μ_pμ_t + C1)(2σ_pt + C2) / ((μ_p² + μ_t² + C1)(σ_p² + σ_t² + C2)), with C1 = (0.01 L)²,
  C2 = (0.03 L)² and L the true trace's range in that episode; 1 is a perfect match. Also the
  Pearson correlation r of the same traces. Per speed: the mean over that speed's test episodes.
  The single-frame CNN and FFPM are compared on the same frames (FFPM's: each episode's frames
  from the T-th on).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.subcommand import add_subcommand, recorded_command
from tactile_gym.reporting import fixed, machine_info, package_versions, table

from .dataset import (
    SPLITS,
    SplitArrays,
    TactileDataset,
    load_dataset,
    manifest_sha256,
    same_dataset,
)
from .evaluate import model_window_shape, open_session, predict_last_frames
from .metrics import force_metrics, per_speed_metrics

__all__ = ["add_parser", "build_report", "run", "ssim_1d"]

#: The paper's targets for FFPM (Table I, Sec. IV-B).
PAPER_MAPE_PCT = 12.54
PAPER_R2 = 0.99
PAPER_MAE_N = 0.08
MAX_COMMITTED_MB = 20.0
SSIM_WINDOW = 25

HEADLINE = ("ffpm_t4", "FFPM (T=4, MobileNetV3-Small width 0.5)")
BASELINES = (
    (
        "baselines/ffpm_t4_extra",
        "FFPM (T=4, width 0.5), base + first extra set, one cosine cycle (the headline's parent)",
    ),
    ("baselines/ffpm_t4_base", "FFPM (T=4, width 0.5), base training data only"),
    ("baselines/ffpm_t4_w1", "FFPM (T=4, MobileNetV3-Small width 1.0, the paper's)"),
    ("baselines/cnn", "CNN, single frame (MobileNetV3-Small)"),
    ("baselines/cnn_extra", "CNN, single frame, + the first extra set"),
    ("baselines/cnn_ft", "CNN, single frame, continued on both extra sets (as the headline)"),
    ("baselines/cnn_gru", "CNN-GRU"),
    ("baselines/cnn_vit", "CNN-ViT"),
    ("baselines/efficientvit", "EfficientViT-M0, single frame (timm)"),
)
#: Table I's single-frame CNN rows, the candidates for Fig. 1c's comparison.
SINGLE_FRAME_CNNS = ("baselines/cnn", "baselines/cnn_extra", "baselines/cnn_ft")
TABLE2_FRAMES = (1, 2, 4, 8, 16)
TABLE3 = (
    # (file, extractor, attention); "both" is Table II's T = 4 run.
    ("table2/ffpm_t4", True, True),
    ("table3/ffpm_no_attention", True, False),
    ("table3/ffpm_no_extractor", False, True),
    ("table3/ffpm_neither", False, False),
)


# ----------------------------------------------------------------------------------------------
# Measures


def streaming_paths(onnx: Path) -> tuple[Path, Path]:
    """``NAME.encoder.onnx``, ``NAME.head.onnx`` beside ``NAME.onnx`` (as
    :func:`export.streaming_paths`, which imports torch; this module must not)."""
    stem = onnx.name[: -len(".onnx")]
    return onnx.with_name(stem + ".encoder.onnx"), onnx.with_name(stem + ".head.onnx")


def ssim_1d(
    pred: np.ndarray, true: np.ndarray, window: int = SSIM_WINDOW, data_range: float | None = None
) -> float:
    """Mean SSIM of two 1-D traces over sliding ``window``-sample windows (module docstring)."""
    p = np.asarray(pred, np.float64)
    t = np.asarray(true, np.float64)
    if p.shape != t.shape or p.ndim != 1 or p.size == 0:
        raise ValueError(f"ssim_1d needs two equal 1-D traces; got {p.shape} and {t.shape}")
    L = float(np.ptp(t)) if data_range is None else float(data_range)
    L = max(L, 1e-6)
    c1, c2 = (0.01 * L) ** 2, (0.03 * L) ** 2
    w = min(window, p.size)
    k = np.ones(w) / w

    def mean(x: np.ndarray) -> np.ndarray:
        return np.convolve(x, k, mode="valid")

    mp, mt = mean(p), mean(t)
    vp = np.maximum(mean(p * p) - mp * mp, 0.0)
    vt = np.maximum(mean(t * t) - mt * mt, 0.0)
    cov = mean(p * t) - mp * mt
    s = ((2 * mp * mt + c1) * (2 * cov + c2)) / ((mp * mp + mt * mt + c1) * (vp + vt + c2))
    return float(np.mean(s))


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.size < 2 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def _median_latency_ms(
    session: Any, feeds: dict[str, np.ndarray], runs: int, warmup: int = 10
) -> tuple[float, float]:
    """(median wall-clock ms, median process-CPU ms) of one run; CPU time is robust to a shared
    machine."""
    out = [o.name for o in session.get_outputs()]
    for _ in range(warmup):
        session.run(out, feeds)
    wall, cpu = [], []
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        session.run(out, feeds)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall) * 1000.0), float(np.median(cpu) * 1000.0)


def cpu_description() -> dict[str, Any]:
    """CPU model (from /proc/cpuinfo), logical cores, and the platform."""
    m = machine_info()
    return {
        "cpu_model": m.cpu,
        "logical_cores": m.logical_cores,
        "platform": m.platform,
        "python": m.python,
        "onnxruntime": package_versions(["onnxruntime"]).get("onnxruntime", "not installed"),
    }


# ----------------------------------------------------------------------------------------------
# One model on one dataset


@dataclass
class Scored:
    """A trained model, its record, and what this command measured for it."""

    key: str
    label: str
    onnx: Path
    record: dict[str, Any]
    frames: int = 0
    metrics: dict[str, Any] = field(default_factory=dict)
    pred: np.ndarray | None = None  # [N, 3] over the split's samples, NaN where not scored
    latency_ms: float = float("nan")
    latency_cpu_ms: float = float("nan")
    stream_latency_ms: float | None = None
    size_mb: float = float("nan")
    stream_size_mb: float | None = None
    test_loss: float = float("nan")
    error: str | None = None
    #: Set when the metrics come from the training record because the ONNX file is not here.
    from_record: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None


class _Data:
    """A dataset and its test split, loaded once."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.ds: TactileDataset = load_dataset(path)
        self.sha = manifest_sha256(path)
        self.test: SplitArrays = self.ds.load_split("test")
        self.ep_of_sample = np.repeat(
            np.arange(len(self.test.episode_ids)), np.diff(self.test.offsets)
        )
        self.speed = self.test.speed_mm_s[self.ep_of_sample]


def _score(key: str, label: str, models: Path, data: _Data, *, threads: int, runs: int) -> Scored:
    onnx = models / f"{key}.onnx"
    json_path = models / f"{key}.json"
    if not json_path.exists():
        return Scored(key, label, onnx, {}, error="not run (no record)")
    record = json.loads(json_path.read_text())
    s = Scored(key, label, onnx, record, frames=int(record.get("args", {}).get("frames", 0)))
    if not same_dataset(record.get("dataset", {}), data.path):
        trained_on = record.get("dataset", {}).get("path")
        s.error = f"trained on {trained_on}, not on {data.path} (dataset hash differs)"
        return s
    if not onnx.exists():
        t = record.get("test_metrics") or {}
        if t.get("mae_n") is None or t.get("split") != "test":
            s.error = "ONNX file not here, and its record has no test metrics"
            return s
        # The ablation ONNX files are not committed: fall back to the record's test metrics (the
        # same
        # eval_ffpm on the same test split, run by train-ffpm right after export); no latency.
        s.metrics, s.from_record = t, True
        return s
    session = open_session(onnx, threads)
    t, h, w = model_window_shape(session)
    s.frames = t
    pred, last = predict_last_frames(session, data.test, t)
    true = data.test.force_true[last]
    s.metrics = force_metrics(pred, true)
    s.metrics["per_speed"] = per_speed_metrics(pred, true, data.speed[last])
    full = np.full((len(data.test), 3), np.nan, np.float32)
    full[last] = pred
    s.pred = full
    scale = np.asarray(
        record.get("normalisation", {}).get("force_scale_n", [1.0, 1.0, 1.0]), np.float64
    )
    s.test_loss = float(np.mean(np.sum(((pred - true) / scale) ** 2, axis=1)))
    s.size_mb = onnx.stat().st_size / 1e6
    window = (
        data.test.frames[:t][None] if len(data.test) >= t else np.zeros((1, t, 3, h, w), np.uint8)
    )
    s.latency_ms, s.latency_cpu_ms = _median_latency_ms(
        session, {"frames": np.ascontiguousarray(window)}, runs
    )
    enc_path, head_path = streaming_paths(onnx)
    if enc_path.exists() and head_path.exists():
        enc, head = open_session(enc_path, threads), open_session(head_path, threads)
        pair = (
            np.ascontiguousarray(data.test.frames[[1, 0]][None])
            if len(data.test) > 1
            else np.zeros((1, 2, 3, h, w), np.uint8)
        )
        feat_dim = int(head.get_inputs()[0].shape[2])
        feats = np.zeros((1, t, feat_dim), np.float32)
        s.stream_latency_ms = (
            _median_latency_ms(enc, {"frame_pair": pair}, runs)[0]
            + _median_latency_ms(head, {"features": feats}, runs)[0]
        )
        s.stream_size_mb = (enc_path.stat().st_size + head_path.stat().st_size) / 1e6
    return s


# ----------------------------------------------------------------------------------------------
# Fig. 1c: per-speed comparison on common frames


def _nanmean(x: Sequence[float]) -> float:
    a = np.asarray(x, np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def _per_speed_compare(data: _Data, a: Scored, b: Scored) -> dict[str, dict[str, Any]]:
    """Per speed (and ``"all"``), for models a and b on the frames both scored: metrics and trace
    similarity."""
    assert a.pred is not None and b.pred is not None
    both = ~np.isnan(a.pred[:, 0]) & ~np.isnan(b.pred[:, 0])
    out: dict[str, dict[str, Any]] = {}
    true = data.test.force_true
    for v in [*sorted(set(data.test.speed_mm_s.tolist())), None]:
        sel = both & (data.speed == v) if v is not None else both
        ep_sel = (
            np.flatnonzero(data.test.speed_mm_s == v)
            if v is not None
            else np.arange(len(data.test.episode_ids))
        )
        row: dict[str, Any] = {"n_frames": int(sel.sum())}
        for tag, m in (("a", a), ("b", b)):
            assert m.pred is not None
            fm = force_metrics(m.pred[sel], true[sel])
            sim: dict[str, list[float]] = {
                "ssim_fz": [],
                "ssim_fxy": [],
                "pearson_fz": [],
                "pearson_fxy": [],
            }
            for k in ep_sel:
                lo, hi = int(data.test.offsets[k]), int(data.test.offsets[k + 1])
                idx = np.arange(lo, hi)[both[lo:hi]]
                if idx.size < 2:
                    continue
                p, t = m.pred[idx].astype(np.float64), true[idx].astype(np.float64)
                pxy, txy = np.hypot(p[:, 0], p[:, 1]), np.hypot(t[:, 0], t[:, 1])
                sim["ssim_fz"].append(ssim_1d(p[:, 2], t[:, 2]))
                sim["ssim_fxy"].append(ssim_1d(pxy, txy))
                sim["pearson_fz"].append(_pearson(p[:, 2], t[:, 2]))
                sim["pearson_fxy"].append(_pearson(pxy, txy))
            row[tag] = {
                "mae_n": fm["mae_n"],
                "r2": fm["r2"],
                "mape_pct": fm["mape_pct"],
                "episodes": len(sim["ssim_fz"]),
                **{k: _nanmean(x) for k, x in sim.items()},
            }
        out["all" if v is None else f"{v:g}"] = row
    return out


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


# ----------------------------------------------------------------------------------------------
# Markdown


def _f(x: Any, digits: int = 4) -> str:
    return fixed(x, digits, missing="—")


_table = table


def _lineage(record: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """A run's training records, oldest first: a ``--init-from`` run continues its parent's."""
    chain: list[Mapping[str, Any]] = []
    r: Mapping[str, Any] | None = record
    while r:
        chain.insert(0, r)
        r = (r.get("init_from") or {}).get("parent_record")
    return chain


def _run_budget(r: Mapping[str, Any]) -> str:
    a = r.get("args", {})
    cap = a.get("max_minutes")
    return (
        f"{r.get('epochs_run')}/{r.get('epochs_requested')} epochs"
        + (f", cap {cap:g} min" if cap else "")
        + (" (stopped by the cap)" if r.get("stopped_by_time_limit") else "")
        + f", train {r.get('train_time_s', float('nan')) / 60:.1f} min, wall "
        f"{r.get('wall_time_s', float('nan')) / 60:.1f} min"
    )


def _budget(s: Scored) -> str:
    chain = _lineage(s.record)
    if len(chain) == 1:
        return _run_budget(s.record)
    return " then ".join(
        f"{_run_budget(r)} (lr {r.get('args', {}).get('lr', float('nan')):g})" for r in chain
    )


def _epochs(record: Mapping[str, Any]) -> str:
    """Epochs run, "16+7" for a run continued from a checkpoint."""
    return "+".join(str(r.get("epochs_run")) for r in _lineage(record))


def _windows_seen(record: Mapping[str, Any]) -> float:
    """Training windows seen over the whole lineage (epochs over datasets of different sizes do not
    compare)."""
    return float(record.get("windows_seen_total") or record.get("windows_seen") or 0)


def _commands(record: Mapping[str, Any]) -> str:
    return " then ".join(f"`{r.get('command')}`" for r in _lineage(record))


def _budgets(runs: Sequence[Scored]) -> str:
    """The distinct (epochs, cap) budgets of some runs, in words."""
    seen: list[str] = []
    runs = list({s.key: s for s in runs}.values())
    for s in runs:
        if s.record:
            args = s.record.get("args", {})
            cap = args.get("max_minutes")
            b = (
                f"`--epochs {s.record.get('epochs_requested')} --batch-size "
                f"{args.get('batch_size')}" + (f" --max-minutes {cap:g}`" if cap else "`")
            )
            if b not in seen:
                seen.append(b)
    capped = [s.key for s in runs if s.record.get("stopped_by_time_limit")]
    done = [s for s in runs if s.record]
    which = (
        "all stopped by the cap"
        if capped and len(capped) == len(done)
        else (f"stopped by the cap: {', '.join(capped)}" if capped else "")
    )
    return (" / ".join(seen) or "no runs") + (f" ({which})" if which else "")


def _training_data_key(record: Mapping[str, Any]) -> frozenset[Any]:
    """The datasets whose train splits a run's weights have seen, over its whole lineage."""
    key: set[Any] = set()
    for r in _lineage(record):
        d = r.get("dataset", {})
        key.add(d.get("manifest_sha256"))
        key.update(e.get("manifest_sha256") for e in d.get("extra_train") or [])
    return frozenset(key)


def _fig1c_baseline(head: Scored, table1: Sequence[Scored]) -> Scored:
    """The single-frame CNN trained on the same data as the headline FFPM (Fig. 1c compares the
    two), else ``baselines/cnn``."""
    cnns = [s for s in table1 if s.key in SINGLE_FRAME_CNNS]
    same = [
        s
        for s in cnns
        if s.ok
        and s.record
        and head.record
        and _training_data_key(s.record) == _training_data_key(head.record)
    ]
    return same[0] if same else next(s for s in cnns if s.key == "baselines/cnn")


def _threads_used(scored: Sequence[Scored]) -> str:
    """The torch thread counts of the training runs, e.g. "1" or "1–2"."""
    n = sorted(
        {
            int(t)
            for s in scored
            if s.record
            for t in [s.record.get("machine", {}).get("torch_threads")]
            if t
        }
    )
    return "?" if not n else str(n[0]) if len(n) == 1 else f"{n[0]}–{n[-1]}"


def _run_train_data(record: Mapping[str, Any]) -> str:
    d = record.get("dataset", {})
    text = (
        f"`{d.get('path')}` train ({d.get('train_samples')} frames in all)"
        if d.get("extra_train")
        else f"`{d.get('path')}` train"
    )
    for e in d.get("extra_train") or []:
        text += (
            f" + `{e['path']}` ({len(e['train_episodes'])} episodes, {e['train_samples']} frames)"
        )
    return text


def _train_data(record: Mapping[str, Any]) -> str:
    """The train split(s) a run used: its dataset's, plus any ``--extra-train`` datasets', and
    for a run continued from a checkpoint, its parents' first."""
    chain = _lineage(record)
    if len(chain) == 1:
        return _run_train_data(record)
    return " then ".join(f"{_run_train_data(r)}" for r in chain)


def _dataset_section(d: _Data, name: str) -> list[str]:
    m = d.ds.manifest
    rows: dict[str, dict[str, list[int]]] = {}
    for e in m["episodes"]:
        cell = rows.setdefault(f"{e['speed_mm_s']:g}", {s: [0, 0] for s in SPLITS})
        cell[e["split"]][0] += 1
        cell[e["split"]][1] += e["n_samples"]
    lines = [
        f"**{name}** `{d.path}` — {len(m['episodes'])} episodes, {m['n_samples']} frames at "
        f"{m['resolution'][0]}×{m['resolution'][1]} px, {m['fps']:g} fps, master seed {m['seed']}, "
        f"manifest sha256 `{d.sha[:16]}…`; made by `{m['command']}`.",
        "",
    ]
    lines += _table(
        ["speed (mm/s)", *[f"{s} episodes / frames" for s in SPLITS]],
        [
            [v, *[f"{c[s][0]} / {c[s][1]}" for s in SPLITS]]
            for v, c in sorted(rows.items(), key=lambda kv: float(kv[0]))
        ],
    )
    return lines


def _seen(s: Scored) -> float:
    return _windows_seen(s.record)


@dataclass
class FfpmStudy:
    """What ``report ffpm`` measured: every expected model scored on its dataset, the per-speed
    comparison of Fig. 1c and the figures drawn; :func:`format_report` renders it."""

    models: Path
    main: _Data
    small: _Data | None
    table2_data: str | os.PathLike[str] | None
    head: Scored
    table1: list[Scored]
    table2: list[Scored]
    table3: list[tuple[Scored, bool, bool]]
    cnn: Scored
    latency_runs: int
    t_start: float
    #: Fig. 1c's per-speed CNN (``a``) vs FFPM (``b``) comparison; None without both predictions.
    cmp: dict[str, dict[str, Any]] | None = None
    #: Speed label → the test episode of its trace figure (None: no episode at that speed).
    traces: dict[str, str | None] = field(default_factory=dict)
    cpu: dict[str, Any] = field(default_factory=dict)
    now: str = ""

    @property
    def small_res(self) -> str:
        r = self.small.ds.resolution if self.small is not None else None
        return f"{r[0]}×{r[1]}" if r is not None else ""

    @property
    def short(self) -> list[Scored]:
        """Table I models trained on less than half the headline's windows."""
        head = self.head
        return [s for s in self.table1[1:] if s.ok and head.ok and _seen(s) < 0.5 * _seen(head)]


def score_models(
    models_dir: str | os.PathLike[str],
    data_dir: str | os.PathLike[str],
    table2_data: str | os.PathLike[str] | None,
    plots: Path,
    *,
    threads: int = 1,
    latency_runs: int = 200,
    progress: bool = True,
) -> FfpmStudy:
    """Scores every expected model, compares Fig. 1c's pair and draws the figures under
    ``plots``."""
    t_start = time.perf_counter()
    models = Path(models_dir)

    def say(msg: str) -> None:
        if progress:
            print(msg, file=sys.stderr)

    main = _Data(Path(data_dir))
    small = (
        _Data(Path(table2_data))
        if table2_data is not None and Path(table2_data, "manifest.json").exists()
        else None
    )

    def score(key: str, label: str, data: _Data) -> Scored:
        return _score(key, label, models, data, threads=threads, runs=latency_runs)

    say("scoring Table I models")
    head = score(*HEADLINE, main)
    table1 = [head] + [score(k, label, main) for k, label in BASELINES]
    table2: list[Scored] = []
    table3: list[tuple[Scored, bool, bool]] = []
    if small is not None:
        say("scoring Table II / III models")
        table2 = [score(f"table2/ffpm_t{t}", f"FFPM T={t}", small) for t in TABLE2_FRAMES]
        by_key = {s.key: s for s in table2}
        table3 = [(by_key.get(k) or score(k, k, small), e, a) for k, e, a in TABLE3]
    st = FfpmStudy(
        models,
        main,
        small,
        table2_data,
        head,
        table1,
        table2,
        table3,
        _fig1c_baseline(head, table1),
        latency_runs,
        t_start,
    )
    _draw(st, plots)
    st.cpu = cpu_description()
    st.now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    return st


def _draw(st: FfpmStudy, plots: Path) -> None:
    """Fig. 1c's comparison and its figures (per speed, and traces at 20 and 150 mm/s)."""
    cnn, head = st.cnn, st.head
    if head.pred is None or cnn.pred is None:
        return
    st.cmp = _per_speed_compare(st.main, cnn, head)
    _plot_per_speed(st.cmp, cnn, head, plots / "per_speed.png")
    for v in ("20", "150"):
        st.traces[v] = _plot_traces(st.main, [cnn, head], float(v), plots / f"trace_{v}mm_s.png")


def build_report(
    models_dir: str | os.PathLike[str] = "models",
    data_dir: str | os.PathLike[str] = "data/ffpm_sim64",
    table2_data: str | os.PathLike[str] | None = "data/ffpm_sim32",
    out_md: str | os.PathLike[str] = "docs/results/ffpm.md",
    *,
    threads: int = 1,
    latency_runs: int = 200,
    command: str | None = None,
    progress: bool = True,
) -> Path:
    """Scores every expected model and writes the Markdown report (and its plots); returns its
    path."""
    out_md = Path(out_md)
    plots = out_md.with_suffix("")  # docs/results/ffpm/
    plots.mkdir(parents=True, exist_ok=True)
    st = score_models(
        models_dir,
        data_dir,
        table2_data,
        plots,
        threads=threads,
        latency_runs=latency_runs,
        progress=progress,
    )
    text = format_report(st, command, out_md.parent)
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text(text)
    return out_md


def _intro_lines(st: FfpmStudy, command: str | None) -> list[str]:
    """Title, provenance and the datasets."""
    main, small = st.main, st.small
    table1, table2, table3 = st.table1, st.table2, st.table3
    cpu, now, latency_runs = st.cpu, st.now, st.latency_runs
    L: list[str] = []
    L += [
        "# FFPM results on the simulator",
        "",
        f"Generated {now} by `{command or 'build_report()'}` — do not edit by hand; rerun the "
        "command "
        "(every training command is in `scripts/ffpm_runs.sh`).",
        "",
        "## Provenance",
        "",
        f"- Report machine (latency measured here, now): {cpu['cpu_model']}, "
        f"{cpu['logical_cores']} logical cores, "
        f"{cpu['platform']}, Python {cpu['python']}, onnxruntime {cpu['onnxruntime']}; latency "
        "with 1 onnxruntime "
        f"thread, batch 1, median of {latency_runs} runs. The machine is shared with other jobs, "
        "so latency is indicative.",
        f"- Training: CPU only (no GPU), torch on {_threads_used([*table1, *table2])} thread(s), "
        "one training at a time, each with a wall-clock cap "
        "(`--max-minutes`); the cosine learning-rate schedule follows whichever of steps or wall "
        "time is further "
        "along, so a capped run still ends at the low rate. Far below the paper's 200 epochs: "
        "every number here "
        "is from a short, CPU-budgeted run.",
        "- Every number below is computed by this command from the **test split** (episodes with "
        "their own seeds "
        "and plates, never trained on or used for model selection), by running the exported ONNX "
        "files; "
        "each T-window's last frame is scored (the causal estimate a controller would get).",
        "",
    ]
    L += _dataset_section(main, "Table I / Fig. 1c dataset")
    if small is not None:
        L += ["", *_dataset_section(small, "Table II / III dataset (reduced budget)")]
    L += ["", "Training runs (command, seed, budget, training machine):", ""]
    runs = [*table1, *table2, *[s for s, _, _ in table3 if s.key.startswith("table3/")]]
    rows = []
    for s in runs:
        if not s.record:
            rows.append([f"`{s.key}`", "not run", "—", "—", "—"])
            continue
        mach = s.record.get("machine", {})
        rows.append(
            [
                f"`{s.key}`",
                _commands(s.record),
                str(s.record.get("args", {}).get("seed")),
                _budget(s),
                _train_data(s.record),
                f"{mach.get('processor')}, {mach.get('cpu_count')} cores, torch "
                f"{mach.get('torch')} on "
                f"{mach.get('torch_threads', '?')} thread(s) ({mach.get('device')})",
            ]
        )
    L += _table(["model", "command", "seed", "budget", "training data", "machine"], rows)

    return L


def _table1_lines(st: FfpmStudy) -> list[str]:
    """Table I: every model on the test split."""
    table1 = st.table1
    L: list[str] = []
    # Table I
    L += ["", "## Table I — force estimation on the simulated test split", ""]
    rows = []
    for s in table1:
        if not s.ok:
            rows.append([s.label, "—", "—", "—", "—", "—", "—", "—", "—", "—", "—", f"{s.error}"])
            continue
        m = s.metrics
        size = _f(s.size_mb, 2) + (
            f" (+{s.stream_size_mb:.2f} enc+head)" if s.stream_size_mb else ""
        )
        lat = _f(s.latency_ms, 2) + (
            f" ({s.stream_latency_ms:.2f} streaming)" if s.stream_latency_ms else ""
        )
        rows.append(
            [
                s.label + (" †" if s.from_record else ""),
                str(s.frames),
                _epochs(s.record),
                size,
                lat,
                _f(s.latency_cpu_ms, 2),
                _f(m["mae_n"]),
                _f(m["mse_n2"]),
                _f(m["mape_pct"], 2),
                _f(m["mape_magnitude_pct"], 2),
                _f(m["r2"]),
                str(m["n_samples"]),
            ]
        )
    L += _table(
        [
            "model",
            "T",
            "epochs",
            "ONNX MB",
            "latency ms/sample",
            "CPU ms/sample",
            "MAE N",
            "MSE N²",
            "MAPE %",
            "‖F‖ MAPE %",
            "R²",
            "scored frames",
        ],
        rows,
    )
    L += [
        "",
        "Latency: one estimate (batch 1, a full T-frame window), median wall-clock time; in "
        "parentheses FFPM's "
        "streaming cost per new frame (encoder on one frame pair + head on T features), what a "
        "live loop pays. CPU "
        "ms: median process CPU time of the same runs, which other jobs on a shared machine do not "
        "inflate. MAPE % is over (frame, axis) "
        "pairs with |F| ≥ 0.1 N, so near-zero shear components weigh heavily; ‖F‖ MAPE % is the "
        "force magnitude's.",
    ]

    return L


def _table1_warning_lines(st: FfpmStudy) -> list[str]:
    """Table I: short budgets, records that disagree, files too big."""
    head = st.head
    table1 = st.table1
    short, seen = st.short, _seen
    L: list[str] = []
    if short:
        L += [
            "",
            "⚠ "
            + ", ".join(f"{s.label} ({_budget(s)}; {seen(s) / 1e3:.0f}k windows)" for s in short)
            + f" had far less training than FFPM ({_epochs(head.record)} epochs, "
            f"{seen(head) / 1e3:.0f}k training "
            "windows seen): their rows understate what "
            "those architectures can do and rank them only under this budget"
            + (
                "; R² < 0.5 means a model is still near its untrained plateau."
                if any(s.metrics["r2"] < 0.5 for s in short)
                else "."
            ),
        ]
    for s in table1:
        if s.ok and not s.from_record and s.record.get("test_metrics", {}).get("mae_n") is not None:
            j = s.record["test_metrics"]["mae_n"]
            if abs(j - s.metrics["mae_n"]) > 1e-4:
                L += [
                    "",
                    f"⚠ `{s.key}`: the training record's test MAE {j:.4f} N differs from this "
                    f"command's {s.metrics['mae_n']:.4f} N.",
                ]
        if s.ok and s.size_mb > MAX_COMMITTED_MB:
            L += [
                "",
                f"⚠ `{s.key}.onnx` is {s.size_mb:.1f} MB (> {MAX_COMMITTED_MB:g} MB): do not "
                "commit it.",
            ]

    return L


def _target_lines(st: FfpmStudy) -> list[str]:
    """The headline model against the paper's targets."""
    main, head, cnn = st.main, st.head, st.cnn
    L: list[str] = []
    # Paper targets
    L += ["", "### Against the paper's targets (FFPM, T = 4)", ""]
    if head.ok:
        m = head.metrics
        targets = [
            ("MAPE %", f"< {PAPER_MAPE_PCT}", m["mape_pct"], m["mape_pct"] < PAPER_MAPE_PCT, 2),
            ("R²", f"≥ {PAPER_R2}", m["r2"], m["r2"] >= PAPER_R2, 4),
            ("MAE N", f"≤ {PAPER_MAE_N}", m["mae_n"], m["mae_n"] <= PAPER_MAE_N, 4),
        ]
        L += _table(
            ["metric", "paper", "here", "met?"],
            [[n, t, _f(v, d), "yes" if ok else "**no**"] for n, t, v, ok, d in targets],
        )
        if cnn.ok and cnn.pred is not None and head.pred is not None:
            al = _per_speed_compare(main, cnn, head)["all"]
            L += [
                "",
                "- FFPM vs the single-frame CNN on the same test frames: MAE "
                f"{_f(al['b']['mae_n'])} vs "
                f"{_f(al['a']['mae_n'])} N, R² {_f(al['b']['r2'])} vs {_f(al['a']['r2'])} — FFPM "
                "is "
                + ("**better**" if al["b"]["mae_n"] < al["a"]["mae_n"] else "**not better**")
                + " (per speed below).",
            ]
    else:
        L += [f"FFPM: {head.error}"]

    return L


def _fig1c_head_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: which CNN, on which data."""
    head, cnn = st.head, st.cnn
    L: list[str] = []
    # Fig. 1c
    L += ["", "## Fig. 1c — single-frame CNN vs FFPM per sliding speed", ""]
    same_data = bool(cnn.record and head.record) and _training_data_key(
        cnn.record
    ) == _training_data_key(head.record)
    L += [
        f"The CNN is `{cnn.key}`, trained on "
        + (_train_data(cnn.record) if cnn.record else "—")
        + (
            " (the same data as FFPM)."
            if same_data
            else " — ⚠ not the same data as FFPM "
            f"({_train_data(head.record) if head.record else '—'}), so the gap mixes model and "
            "data."
        ),
        "",
    ]
    return L


def _fig1c_table_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: per-speed metrics and trace similarity."""
    cmp = st.cmp
    assert cmp is not None
    L: list[str] = []
    rows, rows_sim = [], []
    for v, r in cmp.items():
        a, b = r["a"], r["b"]
        rows.append(
            [
                v,
                str(r["n_frames"]),
                str(a["episodes"]),
                _f(a["mae_n"]),
                _f(b["mae_n"]),
                _f(a["mae_n"] - b["mae_n"]),
                _f(a["r2"]),
                _f(b["r2"]),
                _f(a["mape_pct"], 2),
                _f(b["mape_pct"], 2),
            ]
        )
        rows_sim.append(
            [
                v,
                *[
                    _f(x[k], 3)
                    for k in ("ssim_fz", "ssim_fxy", "pearson_fz", "pearson_fxy")
                    for x in (a, b)
                ],
            ]
        )
    L += _table(
        [
            "speed mm/s",
            "frames",
            "episodes",
            "MAE CNN",
            "MAE FFPM",
            "gap (CNN − FFPM)",
            "R² CNN",
            "R² FFPM",
            "MAPE % CNN",
            "MAPE % FFPM",
        ],
        rows,
    )
    L += ["", "Trace similarity per speed (mean over the speed's test episodes):", ""]
    L += _table(
        [
            "speed mm/s",
            "SSIM F_z CNN",
            "SSIM F_z FFPM",
            "SSIM ‖F_xy‖ CNN",
            "SSIM ‖F_xy‖ FFPM",
            "r F_z CNN",
            "r F_z FFPM",
            "r ‖F_xy‖ CNN",
            "r ‖F_xy‖ FFPM",
        ],
        rows_sim,
    )
    L += [
        "",
        "Both models on the same test frames (each episode's frames from the 4th on). SSIM: the "
        "1-D "
        "structural similarity of the predicted vs true trace over 0.5 s windows, with constants "
        "scaled to the "
        "true trace's range in the episode; r: Pearson correlation; F_z the normal force, ‖F_xy‖ "
        "the shear "
        "magnitude (definitions: module docstring of `tactile_gym.ffpm.report`). The paper's Fig. "
        "1c reports "
        "> 95 % similarity at low speed falling to about 60 % at high speed for its CNN.",
        "",
        "![per-speed comparison](ffpm/per_speed.png)",
        "",
    ]
    return L


def _fig1c_gap_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: where FFPM is better, and what that says about the simulator."""
    cmp = st.cmp
    assert cmp is not None
    L: list[str] = []
    gaps = {v: r["a"]["mae_n"] - r["b"]["mae_n"] for v, r in cmp.items() if v != "all"}
    widest = max(gaps, key=lambda v: gaps[v])
    al = cmp["all"]
    ratio = al["a"]["mae_n"] / al["b"]["mae_n"] if al["b"]["mae_n"] > 0 else float("nan")
    better_all = all(g > 0 for g in gaps.values())
    L += [
        f"- On these common frames the CNN's MAE is {ratio:.2f}× FFPM's. FFPM is better at "
        + (
            "every speed"
            if better_all
            else f"{sum(g > 0 for g in gaps.values())} of {len(gaps)} speeds"
        )
        + f"; the gap is widest at {widest} mm/s ({_f(gaps[widest])} N)"
        + (
            " — as in the paper (widest at 150 mm/s)."
            if widest == "150"
            else " — the paper has it widest at 150 mm/s; here it is not."
        )
    ]
    if ratio < 1.1:
        how = (
            f"the CNN's MAE is within {100 * (ratio - 1):.0f} % of FFPM's"
            if ratio >= 1.0
            else f"the CNN's MAE is {100 * (1 - ratio):.0f} % *lower* than FFPM's"
        )
        L += [
            "- **Finding about the simulator:** a single frame is about as informative as a "
            "4-frame stack here "
            f"({how}): the rendered tactile image at one instant determines the force about as "
            "well as its "
            "recent history, so the simulator does not reproduce the paper's motivation (a static, "
            "single-frame "
            "estimate degrading with slip speed) to the same degree."
        ]
    else:
        L += [
            f"- FFPM does better: the single-frame CNN's error is {100 * (ratio - 1):.0f} % larger "
            "than FFPM's on "
            "this simulator (FFPM differs from the CNN in its frame stack *and* in its flow branch "
            "and LSTM; Table II's "
            "T = 1 row separates the two at a reduced budget)."
        ]
    lo_v, hi_v = sorted(gaps, key=float)[0], sorted(gaps, key=float)[-1]
    a_lo, a_hi = cmp[lo_v]["a"], cmp[hi_v]["a"]
    trend = "rises" if a_hi["mae_n"] > a_lo["mae_n"] else "falls"
    L += [
        f"- The single-frame CNN's MAE {trend} from {_f(a_lo['mae_n'])} N at {lo_v} mm/s to "
        f"{_f(a_hi['mae_n'])} N at "
        f"{hi_v} mm/s, and its F_z trace SSIM goes from {_f(a_lo['ssim_fz'], 3)} to "
        f"{_f(a_hi['ssim_fz'], 3)} "
        "(the paper: above 0.95 at low speed, about 0.6 at high speed). "
        + (
            "So here a static estimate does **not** degrade with slip speed the way the paper "
            "reports: the "
            "simulator's speed-dependent effects on the image are weaker than the real sensor's, "
            "or a short "
            "fast episode is easier (a higher SSIM also follows from its larger force range, which "
            "sets SSIM's constants)."
            if a_hi["mae_n"] <= a_lo["mae_n"] or a_hi["ssim_fz"] >= a_lo["ssim_fz"]
            else "So the static estimate degrades with slip speed, as in the paper."
        )
    ]
    return L


def _fig1c_trace_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: Table II's frame-stack row and the trace figures."""
    table2 = st.table2
    L: list[str] = []
    t2 = {s.frames: s for s in table2 if s.ok}
    if 1 in t2 and 4 in t2:
        L += [
            "- Frame stack alone (Table II, reduced budget, same architecture): FFPM T = 1 MAE "
            f"{_f(t2[1].metrics['mae_n'])} N "
            f"vs T = 4 {_f(t2[4].metrics['mae_n'])} N."
        ]
    for v in ("20", "150"):
        desc = st.traces.get(v)
        if desc:
            L += [
                "",
                f"Test {desc} at {v} mm/s, predicted vs true force:",
                "",
                f"![{v} mm/s trace](ffpm/trace_{v}mm_s.png)",
            ]
    return L


def _table2_row(s: Scored) -> list[str]:
    if not s.ok:
        return [str(s.key.rsplit("_t", 1)[-1]), *["—"] * 9, s.error or ""]
    fps = _f(1000.0 / s.latency_ms, 0)
    sfps = f"{1000.0 / s.stream_latency_ms:.0f}" if s.stream_latency_ms else "—"
    return [
        str(s.frames) + (" †" if s.from_record else ""),
        _f(s.metrics["mae_n"]),
        _f(s.metrics["mape_pct"], 2),
        _f(s.metrics["r2"]),
        _f(s.latency_ms, 2),
        _f(s.latency_cpu_ms, 2),
        fps,
        sfps,
        _f(s.test_loss),
        str(s.record.get("steps")),
        _budget(s),
    ]


def _table2_lines(st: FfpmStudy) -> list[str]:
    """Table II: frames per window."""
    small = st.small
    table2 = st.table2
    table2_data, small_res = st.table2_data, st.small_res
    L: list[str] = []
    # Table II
    L += ["", "## Table II — frames per window (reduced budget)", ""]
    if small is None:
        L += [f"Not run: no dataset at {table2_data}."]
    else:
        rows = [_table2_row(s) for s in table2]
        L += _table(
            [
                "T",
                "MAE N",
                "MAPE %",
                "R²",
                "latency ms",
                "CPU ms",
                "FPS (window)",
                "FPS (streaming)",
                "test loss",
                "steps",
                "budget",
            ],
            rows,
        )
        plateau = [s for s in table2 if s.ok and s.metrics["r2"] < 0.5]
        if plateau:
            L += [
                "",
                "⚠ "
                + ", ".join(f"T = {s.frames}" for s in plateau)
                + ": R² < 0.5, still near the untrained "
                "plateau — in the same wall-clock cap a longer window gets fewer optimiser steps "
                "(the steps column), "
                "so this row says the budget was too small for it, not that the setting is worse.",
            ]
        L += [
            "",
            f"{small_res} frames, {_budgets(table2)}; the paper trains 200 epochs at full "
            "resolution. These "
            "rows rank the settings under a small equal budget, they do not reproduce Table II's "
            "numbers. Test loss: Eq. 9 "
            "on the last frame of each window, in normalised units (module docstring).",
        ]

    return L


def _table3_lines(st: FfpmStudy) -> list[str]:
    """Table III: flow extractor × temporal attention."""
    table3 = st.table3
    small_res = st.small_res
    L: list[str] = []
    # Table III
    L += ["", "## Table III — flow extractor × temporal attention (MAPE %, reduced budget)", ""]
    if not table3:
        L += ["Not run."]
    else:
        cell = {(e, a): s for s, e, a in table3}

        def c(e: bool, a: bool) -> str:
            s = cell[(e, a)]
            mark = " †" if s.from_record else ""
            return (
                f"{_f(s.metrics['mape_pct'], 2)} (MAE {_f(s.metrics['mae_n'])}){mark}"
                if s.ok
                else f"— ({s.error})"
            )

        L += _table(
            ["", "attention", "no attention"],
            [
                ["extractor", c(True, True), c(True, False)],
                ["no extractor", c(False, True), c(False, False)],
            ],
        )
        L += [
            "",
            f'T = 4, {small_res}, {_budgets([x for x, _, _ in table3])}; "extractor" is Eq. 1\'s '
            "frame differences feeding the flow "
            'encoder (off: the raw frame), "attention" Eq. 5–6 (off: identity).',
        ]

    return L


def _not_run_lines(st: FfpmStudy) -> list[str]:
    """What was not run or not scored, and why."""
    small = st.small
    table1, table2, table3 = st.table1, st.table2, st.table3
    short, small_res = st.short, st.small_res
    L: list[str] = []
    # Not run
    recs = [
        x.key
        for x in {y.key: y for y in [*table1, *table2, *[z for z, _, _ in table3]]}.values()
        if x.from_record
    ]
    if recs:
        L += [
            "",
            "† ONNX file not here ("
            + ", ".join(f"`{k}`" for k in recs)
            + "): metrics from the model's training "
            "record — the same `eval_ffpm` on the same test split, run by `train-ffpm` right after "
            "export — and no "
            "latency or test loss; `scripts/ffpm_runs.sh` rebuilds the file.",
        ]
    missing = list(
        {s.key: s for s in [*table1, *table2, *[x for x, _, _ in table3]] if not s.ok}.values()
    )
    L += ["", "## Not run or not scored", ""]
    L += [f"- `{s.key}`: {s.error}" for s in missing] or [
        "- Every model listed above was run and scored."
    ]
    L += [f"- `{s.key}` at FFPM's budget: not run (only {_budget(s)} here)." for s in short]
    L += [
        "- Nothing at the paper's budget (200 epochs, GPU)"
        + (
            f"; Tables II–III only at {small_res} with "
            f"{_budgets([*table2, *[x for x, _, _ in table3]])}."
            if small
            else "."
        ),
        "- Mamba-Sea (Table I's fourth baseline): left out. Its reference code builds on the "
        "`mamba-ssm` CUDA "
        "selective-scan kernels, which have no CPU build; a CPU re-implementation of its "
        "architecture (pure-PyTorch "
        "scans exist) would be our guess at the model rather than the paper's baseline, and was "
        "not attempted.",
        "- EfficientViT at the paper's size: the row above is `efficientvit_m0` (2.2 M "
        "parameters), sized for the "
        "CPU budget; the paper's 49.42 MB matches `efficientvit_m5` (`train-ffpm --arch "
        "efficientvit "
        "--efficientvit efficientvit_m5`, about 3× the training time per window).",
        "- No real-sensor data: every number is on the simulator.",
    ]

    return L


def _superseded_lines(models: Path) -> list[str]:
    """Earlier runs replaced by the ones above."""
    L: list[str] = []
    attempts = sorted((models / "attempts").glob("**/*.json"))
    if attempts:
        L += [
            "",
            "## Superseded runs",
            "",
            "Earlier runs replaced by the ones above (their ONNX files are not kept; the numbers "
            "are from each run's "
            "own record, i.e. its test split scored by `train-ffpm` through ONNX right after "
            "training).",
        ]
        for folder in sorted({jp.parent for jp in attempts}):
            why = folder / "README.md"
            L += [
                "",
                f"`{folder.relative_to(models)}/`"
                + (": " + why.read_text().strip().split("\n\n")[0] if why.exists() else ""),
                "",
            ]
            rows = []
            for jp in (x for x in attempts if x.parent == folder):
                r = json.loads(jp.read_text())
                t = r.get("test_metrics", {})
                rows.append(
                    [
                        f"`{jp.name}`",
                        f"`{r.get('command')}`",
                        _budget(Scored(jp.stem, jp.stem, jp, r)),
                        _f(t.get("mae_n")),
                        _f(t.get("r2")),
                    ]
                )
            L += _table(["record", "command", "budget", "test MAE N", "test R²"], rows)
    return L


def _fig1c_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: the single-frame CNN against FFPM per sliding speed."""
    L = _fig1c_head_lines(st)
    if st.cmp is None:
        return L + [
            "Not available: "
            + "; ".join(f"{s.key}: {s.error}" for s in (st.cnn, st.head) if not s.ok)
        ]
    return L + _fig1c_table_lines(st) + _fig1c_gap_lines(st) + _fig1c_trace_lines(st)


def format_report(st: FfpmStudy, command: str | None, ewrc_dir: Path) -> str:
    """The markdown of ``ffpm.md`` from :func:`score_models`' study; the EWRC sections from
    ``ewrc.json`` / ``ewrc_shift.json`` in ``ewrc_dir`` where they are for the headline model."""
    L = _intro_lines(st, command) + _table1_lines(st) + _table1_warning_lines(st)
    L += _target_lines(st) + _fig1c_lines(st) + _table2_lines(st) + _table3_lines(st)
    L += _not_run_lines(st) + _superseded_lines(st.models)
    L += _ewrc_section(ewrc_dir / "ewrc.json", st.head.onnx)
    L += _ewrc_shift_section(ewrc_dir / "ewrc_shift.json", st.head.onnx)
    L += [""]
    L += [f"_Report built in {time.perf_counter() - st.t_start:.0f} s._", ""]
    return "\n".join(L)


def _made_for(header: Mapping[str, Any], model: Path) -> bool:
    """Whether a result's header names this very model file (by sha256)."""
    import hashlib

    return (
        model.exists()
        and header.get("model_sha256") == hashlib.sha256(model.read_bytes()).hexdigest()
    )


def _ewrc_section(summary_json: Path, model: Path) -> list[str]:
    """EWRC against raw FFPM on the test split, from ``ewrc-eval``'s summary (``ewrc.json``), if it
    is for this model file (by sha256); the full analysis stays in ``ewrc.md``."""
    L = ["", "## EWRC (Eq. 13–21) on the test split", ""]
    if not summary_json.exists():
        return L + [
            f"Not measured yet: run `tactile-gym ewrc-eval --data DATA --model {model}` (writes "
            f"`{summary_json.with_suffix('.md').name}` and `{summary_json.name}`), then this "
            "report again."
        ]
    s = json.loads(summary_json.read_text())
    if not _made_for(s["header"], model):
        return L + [
            f"⚠ `{summary_json.name}` was made for another model file than the current "
            f"`{model.name}` "
            "(sha256 differs): rerun `tactile-gym ewrc-eval` before quoting it."
        ]
    h = s["header"]
    L += [
        f"From `{h['command']}` ({h['date']}, {h['machine']}); details, tuning and the "
        "control-rate "
        "prediction (Eq. 16–21) in "
        f"[{summary_json.with_suffix('.md').name}]({summary_json.with_suffix('.md').name}). "
        "MAE per axis vs the true force, N; the F/T residual arrives 4 frames (80 ms) late, "
        "filtered and noisy.",
        "",
    ]
    paper = s["paper_mae_n"]
    rows = [
        ["paper FFPM (real bench)", *[f"{v:.2f}" for v in paper["ffpm"]], "", ""],
        ["paper FFPM + EWRC", *[f"{v:.2f}" for v in paper["ewrc"]], "", ""],
        ["FFPM raw", *[f"{v:.3f}" for v in s["raw"]["per_axis_mae_n"]], "", ""],
    ]
    for name in ("default", "tuned"):
        e, c = s[name], s[name]["config"]
        cut = e["reduction_pct"]["per_axis"]
        rows.append(
            [
                f"EWRC {name} (α {c['alpha']:g}, K {c['horizon']})",
                *[f"{v:.3f}" for v in e["per_axis_mae_n"]],
                " / ".join(f"{-v:+.1f} %" for v in cut),
                "yes" if e["target_met"] else "no",
            ]
        )
    L += _table(
        [
            "estimate",
            "MAE x",
            "MAE y",
            "MAE z",
            "change x / y / z",
            f"target (≥ {s['target_mae_cut_pct']:g} % every axis, max not raised)",
        ],
        rows,
    )
    c = s.get("ceiling")
    if c:
        L += [
            "",
            "The best linear correction from the same delayed residuals (free weights, fitted on "
            "val) changes test MAE "
            "by "
            + " / ".join(f"{-v:+.1f} %" for v in c["measured"]["mae_cut_pct"])
            + " (x / y / z); the FFPM error's "
            "correlation with itself 4 frames earlier is "
            + " / ".join(f"{v:.2f}" for v in c["autocorr_lag_d"])
            + ".",
        ]
    figs = [f for f in s["figures"] if "fig6" in f or "fig7" in f]
    if figs:
        L += [""] + [f"![{Path(f).stem}]({f})" for f in figs]
    return L


def _ewrc_shift_section(result_json: Path, model: Path) -> list[str]:
    """EWRC on other sensor units, from ``ewrc-shift``'s result (``ewrc_shift.json``), if it is for
    this model file; nothing if the study was not run."""
    if not result_json.exists():
        return []
    r = json.loads(result_json.read_text())
    h = r["header"]
    L = ["", "### EWRC on other sensor units (skin stiffness shifted)", ""]
    if not _made_for(h, model):
        return L + [
            f"⚠ `{result_json.name}` was made for another model file than the current "
            f"`{model.name}`: "
            "rerun `tactile-gym ewrc-shift` before quoting it."
        ]
    L += [
        f"From `{h['command']}` ({h['date']}); details in [{result_json.with_suffix('.md').name}]"
        f"({result_json.with_suffix('.md').name}). Each unit's own test split; α, K tuned on its "
        "val split.",
        "",
    ]
    rows = []
    for u in r["rows"]:
        d, t = u["default"], u["tuned"]
        rows.append(
            [
                f"{100 * u['shift']:+.0f} %",
                " / ".join(f"{v:.3f}" for v in u["raw_mae_n"]),
                " / ".join(f"{-v:+.1f} %" for v in d["cut_pct"]),
                "yes" if d["target_met"] else "no",
                " / ".join(f"{-v:+.1f} %" for v in t["cut_pct"]),
                "yes" if t["target_met"] else "no",
                " / ".join(f"{v:.2f}" for v in u["autocorr_lag_d"]),
            ]
        )
    L += _table(
        [
            "skin stiffness",
            "raw FFPM MAE x / y / z (N)",
            "default EWRC change",
            "target met?",
            "tuned EWRC change",
            "target met?",
            "lag-4 error autocorr.",
        ],
        rows,
    )
    return L


# ----------------------------------------------------------------------------------------------
# CLI: `tactile-gym report ffpm ...`


def _add_ffpm_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--models", type=Path, default=Path("models"), help="models folder (default models)"
    )
    p.add_argument(
        "--data", type=Path, default=Path("data/ffpm_sim64"), help="Table I / Fig. 1c dataset"
    )
    p.add_argument(
        "--table2-data", type=Path, default=Path("data/ffpm_sim32"), help="Table II / III dataset"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("docs/results/ffpm.md"),
        help="report file; plots go beside it in NAME/",
    )
    p.add_argument(
        "--threads", type=int, default=1, help="onnxruntime intra-op threads (default 1)"
    )
    p.add_argument(
        "--latency-runs", type=int, default=200, help="runs per latency median (default 200)"
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``report`` (with its one report, ``ffpm``) to ``subparsers``; imports no torch."""
    p = subparsers.add_parser(
        "report", help="build a results report (ffpm)", description="Results reports."
    )
    reports = p.add_subparsers(dest="report", required=True, metavar="{ffpm}")
    add_ffpm_parser(reports)
    return p


def add_ffpm_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``ffpm`` to a ``report`` group's sub-parsers (for a CLI that owns the group)."""
    return add_subcommand(
        subparsers,
        "ffpm",
        "FFPM results: Tables I–III and Fig. 1c on the simulator",
        __doc__,
        _add_ffpm_arguments,
    )


def run(args: argparse.Namespace) -> int:
    path = build_report(
        args.models,
        args.data,
        args.table2_data,
        args.out,
        threads=args.threads,
        latency_runs=args.latency_runs,
        command=recorded_command(args),
        progress=not args.quiet,
    )
    print(f"wrote {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.report ffpm ...`` (= ``tactile-gym report ffpm ...``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="python -m tactile_gym.ffpm.report")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args(["report", *argv])
    args.command_line = shlex.join(["python", "-m", "tactile_gym.ffpm.report", *argv])
    from tactile_gym.cli import run_command

    return run_command(parser.prog, args.func, args)


if __name__ == "__main__":
    raise SystemExit(main())
