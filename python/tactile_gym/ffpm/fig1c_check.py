"""Paper Fig. 1c on a dataset, for any pair of exported models: per sliding speed, each model's
F_z MAE and F_z trace SSIM on the test split, on the frames both score.

Why a separate check: ``ffpm.report`` builds the whole Table I report from ``models/``; the skin
memory study (docs/results/sensor_memory.md) needs the Fig. 1c numbers of two freshly trained
models on a fresh dataset, in seconds. Each model runs through onnxruntime on every T-window of
the test split (``evaluate.predict_every_frame``: the causal estimate of each window's last
frame); frames that both models score are kept (a T = 4 model scores an episode from its 4th
frame on); SSIM is ``report.ssim_1d`` per test episode, averaged per speed, over two windows:

- ``ssim_fz``: ``report``'s window of 25 frames (0.5 s at 50 fps), the same in time at every
  speed, so it spans 10 mm of the plate at 20 mm/s and 75 mm at 150 mm/s: a slow trace is
  scored on short, nearly flat stretches, where a frame's jitter weighs most;
- ``ssim_fz_distance``: a window of ``window_mm`` of sliding (default 75 mm, the 25 frames at
  150 mm/s), so every speed is scored on stretches of the same plate length, the same force
  content when the force comes from the plate: the paper's Fig. 1c compares one sliding
  experiment at several speeds.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from tactile_gym.commands.options import positive_float

__all__ = ["fig1c", "main"]


#: ``ssim_fz_distance``'s window, mm of sliding: 25 frames at 150 mm/s and 50 fps.
WINDOW_MM = 75.0


def distance_window(window_mm: float, speed_mm_s: float, fps: float) -> int:
    """Frames that span ``window_mm`` of sliding at ``speed_mm_s`` (at least 2)."""
    return max(2, round(window_mm / speed_mm_s * fps))


def _trace_content(arrays: Any, fz: np.ndarray, speed: float, fps: float) -> dict[str, float]:
    """What the true F_z traces at ``speed`` hold, as per-episode means: standard deviation (N),
    span (N) and mean |dF_z/dt| (N/s), so a report can say whether speeds differ in content or
    only in rate."""
    eps = [
        fz[int(arrays.offsets[k]) : int(arrays.offsets[k + 1])]
        for k in np.flatnonzero(arrays.speed_mm_s == speed)
    ]
    return {
        "std_n": float(np.mean([e.std() for e in eps])),
        "span_n": float(np.mean([np.ptp(e) for e in eps])),
        "rate_n_s": float(np.mean([np.abs(np.diff(e)).mean() * fps for e in eps])),
    }


def fig1c(
    data_dir: str, models: dict[str, str], threads: int = 1, window_mm: float = WINDOW_MM
) -> dict[str, Any]:
    """Per speed and model: F_z MAE and mean per-episode F_z trace SSIM over a window fixed in
    time and over one fixed in sliding distance (module docstring)."""
    from tactile_gym.ffpm.dataset import load_dataset
    from tactile_gym.ffpm.evaluate import predict_every_frame
    from tactile_gym.ffpm.report import ssim_1d

    ds = load_dataset(data_dir)
    if ds.fps is None:
        raise ValueError(f"{data_dir}: the dataset has no frame rate, so no distance window")
    arrays = ds.load_split("test")
    preds = {
        name: predict_every_frame(path, arrays, threads).astype(np.float64)
        for name, path in models.items()
    }
    true = np.asarray(arrays.force_true, np.float64)
    both = np.all([~np.isnan(p[:, 2]) for p in preds.values()], axis=0)
    out: dict[str, Any] = {}
    for v in sorted(set(arrays.speed_mm_s.tolist())):
        row: dict[str, Any] = {}
        window = distance_window(window_mm, v, ds.fps)
        row["true_fz"] = _trace_content(arrays, true[:, 2], v, ds.fps)
        for name, p in preds.items():
            sims, far, errs = [], [], []
            for k in np.flatnonzero(arrays.speed_mm_s == v):
                lo, hi = int(arrays.offsets[k]), int(arrays.offsets[k + 1])
                idx = np.arange(lo, hi)[both[lo:hi]]
                sims.append(ssim_1d(p[idx, 2], true[idx, 2]))
                far.append(ssim_1d(p[idx, 2], true[idx, 2], window=window))
                errs.append(np.abs(p[idx, 2] - true[idx, 2]))
            row[name] = {
                "mae_fz_n": float(np.concatenate(errs).mean()),
                "ssim_fz": float(np.mean(sims)),
                "ssim_fz_distance": float(np.mean(far)),
                "distance_window_frames": window,
                "episodes": len(sims),
            }
        out[f"{v:g}"] = row
    return out


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="dataset folder (test split scored)")
    p.add_argument("--model", action="append", required=True, help="NAME=path.onnx (repeat)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--window-mm",
        type=positive_float,
        default=WINDOW_MM,
        help=f"ssim_fz_distance's window, mm of sliding (default {WINDOW_MM:g})",
    )
    p.set_defaults(func=_run)


def _run(a: argparse.Namespace) -> int:
    models = dict(m.split("=", 1) for m in a.model)
    print(json.dumps(fig1c(a.data, models, a.threads, a.window_mm), indent=1))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.fig1c_check ...``: a bad input is one ``error:`` line."""
    from tactile_gym.cli import module_main

    return module_main("tactile_gym.ffpm.fig1c_check", _add_arguments, argv, None)


if __name__ == "__main__":
    raise SystemExit(main())
