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
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.subcommand import recorded_command, subcommand
from tactile_gym.reporting import machine_info, package_versions

from .dataset import (
    SplitArrays,
    TactileDataset,
    load_dataset,
    manifest_sha256,
    same_dataset,
)
from .evaluate import model_window_shape, open_session, predict_last_frames
from .fig1c_check import WINDOW_MM, distance_window
from .metrics import force_metrics, per_speed_metrics
from .model_files import streaming_paths, verify_model_files
from .report_plots import _plot_per_speed, _plot_traces
from .report_records import _seen, _training_data_key
from .report_text import format_report

__all__ = ["add_parser", "build_report", "run", "ssim_1d"]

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
    verify_model_files(onnx)  # a set whose parts' hashes do not match is refused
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
    similarity; ``ssim_fz_distance`` over windows of ``fig1c_check.WINDOW_MM`` of sliding
    (NaN for a dataset with no frame rate)."""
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
                "ssim_fz_distance": [],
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
                if data.ds.fps is not None:
                    w = distance_window(WINDOW_MM, float(data.test.speed_mm_s[k]), data.ds.fps)
                    sim["ssim_fz_distance"].append(ssim_1d(p[:, 2], t[:, 2], window=w))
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


# ----------------------------------------------------------------------------------------------
# Markdown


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
    """Adds ``report`` (with its reports, ``ffpm`` and ``equal-budget``) to ``subparsers``;
    imports no torch."""
    from .equal_budget import add_equal_budget_parser

    p = subparsers.add_parser(
        "report", help="build a results report (ffpm, equal-budget)", description="Results reports."
    )
    reports = p.add_subparsers(dest="report", required=True, metavar="{ffpm,equal-budget}")
    add_ffpm_parser(reports)
    add_equal_budget_parser(reports)
    return p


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
    from tactile_gym.cli import group_main

    return group_main("tactile_gym.ffpm.report", "report", add_parser, argv)


add_ffpm_parser = subcommand(
    "ffpm", "FFPM results: Tables I–III and Fig. 1c on the simulator", __doc__, _add_ffpm_arguments
)


if __name__ == "__main__":
    raise SystemExit(main())
