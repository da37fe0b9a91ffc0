"""Paper Fig. 1c on a dataset, for any pair of exported models: per sliding speed, each model's
F_z MAE and F_z trace SSIM on the test split, on the frames both score.

Why a separate check: ``ffpm.report`` builds the whole Table I report from ``models/``; the skin
memory study (docs/results/sensor_memory.md) needs the Fig. 1c numbers of two freshly trained
models on a fresh dataset, in seconds. Each model runs through onnxruntime on every T-window of
the test split (``evaluate.predict_every_frame``: the causal estimate of each window's last
frame); frames that both models score are kept (a T = 4 model scores an episode from its 4th
frame on); SSIM is ``report.ssim_1d`` per test episode, averaged per speed.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["fig1c", "main"]


def fig1c(data_dir: str, models: dict[str, str], threads: int = 1) -> dict[str, Any]:
    """Per speed and model: F_z MAE and mean per-episode F_z trace SSIM (module docstring)."""
    from tactile_gym.ffpm.dataset import load_dataset
    from tactile_gym.ffpm.evaluate import predict_every_frame
    from tactile_gym.ffpm.report import ssim_1d

    arrays = load_dataset(data_dir).load_split("test")
    preds = {
        name: predict_every_frame(path, arrays, threads).astype(np.float64)
        for name, path in models.items()
    }
    true = np.asarray(arrays.force_true, np.float64)
    both = np.all([~np.isnan(p[:, 2]) for p in preds.values()], axis=0)
    out: dict[str, Any] = {}
    for v in sorted(set(arrays.speed_mm_s.tolist())):
        row: dict[str, Any] = {}
        for name, p in preds.items():
            sims, errs = [], []
            for k in np.flatnonzero(arrays.speed_mm_s == v):
                lo, hi = int(arrays.offsets[k]), int(arrays.offsets[k + 1])
                idx = np.arange(lo, hi)[both[lo:hi]]
                sims.append(ssim_1d(p[idx, 2], true[idx, 2]))
                errs.append(np.abs(p[idx, 2] - true[idx, 2]))
            row[name] = {
                "mae_fz_n": float(np.concatenate(errs).mean()),
                "ssim_fz": float(np.mean(sims)),
                "episodes": len(sims),
            }
        out[f"{v:g}"] = row
    return out


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m tactile_gym.ffpm.fig1c_check")
    p.add_argument("--data", required=True, help="dataset folder (test split scored)")
    p.add_argument("--model", action="append", required=True, help="NAME=path.onnx (repeat)")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    models = dict(m.split("=", 1) for m in a.model)
    print(json.dumps(fig1c(a.data, models, a.threads), indent=1))


if __name__ == "__main__":
    main()
