"""Scores an exported force model (``NAME.onnx``) on a dataset split (onnxruntime + numpy).

Every window of T consecutive frames inside each episode of the split is run through the
model, and only each window's **last** frame is scored: that is the estimate a deployed,
causal estimator gives for the current frame, having seen only the T − 1 frames before it
(earlier positions in the window are the model's view of the past, and a controller never
uses them). So each frame of an episode, except its first T − 1, is scored exactly once, and
models with different T are scored on slightly different frame sets (n_samples says how many).

The metrics are :mod:`tactile_gym.ffpm.metrics` (MAPE over |F_true| ≥ 0.1 N pairs, pooled R²).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from tactile_gym.commands.options import add_command, non_negative_int, positive_int
from tactile_gym.errors import ModelError

from .dataset import DatasetError, SplitArrays, content_sha256, load_dataset, manifest_sha256
from .metrics import force_metrics, grouped_metrics, json_safe, per_speed_metrics
from .model_files import verify_model_files


def open_session(
    model_path: str | os.PathLike[str], threads: int | None = None
) -> ort.InferenceSession:
    """An onnxruntime session of ``model_path``; a missing file or one onnxruntime cannot
    load is a ``ModelError`` naming it."""
    path = Path(model_path)
    if not path.is_file():
        raise ModelError(f"model {path} does not exist")
    so = ort.SessionOptions()
    so.log_severity_level = 3
    if threads:
        so.intra_op_num_threads = int(threads)
    try:
        return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime's own error types (InvalidProtobuf, Fail, ...)
        if not type(e).__module__.startswith("onnxruntime"):
            raise
        raise ModelError(f"model {path} is not an ONNX model onnxruntime can load: {e}") from e


def model_window_shape(session: ort.InferenceSession) -> tuple[int, int, int]:
    """(T, H, W) of a full model's ``frames`` input [batch, T, 3, H, W]."""
    inputs = {i.name: i for i in session.get_inputs()}
    if "frames" not in inputs or [o.name for o in session.get_outputs()] != ["force_n"]:
        raise ModelError(
            "expected a full FFPM model: input 'frames' → output 'force_n' "
            "(not an encoder/head file)"
        )
    shape = inputs["frames"].shape
    if len(shape) != 5 or not all(isinstance(s, int) for s in shape[1:]) or shape[2] != 3:
        raise ModelError(
            f"'frames' input shape {shape}: expected [batch, T, 3, H, W] with T, H, W fixed"
        )
    return int(shape[1]), int(shape[3]), int(shape[4])


def predict_last_frames(
    session: ort.InferenceSession, arrays: SplitArrays, frames: int, batch_size: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """Runs every T-window of ``arrays``; returns (pred [W, 3], global index of each window's
    last frame [W])."""
    index = arrays.index(frames)
    preds = np.zeros((len(index), 3), np.float32)
    for w in index.batches(batch_size):
        x = arrays.frames[index.frame_indices(w)]
        preds[w] = session.run(["force_n"], {"frames": x})[0][:, -1]
    return preds, index.last_indices()


def predict_every_frame(
    model_path: str | os.PathLike[str], arrays: SplitArrays, threads: int | None = 1
) -> np.ndarray:
    """``model_path``'s causal estimate of every frame of ``arrays`` ([N, 3] float32), NaN on
    each episode's first T − 1 frames, which no window ends on; its files' hashes are checked."""
    verify_model_files(model_path)
    session = open_session(model_path, threads)
    t_frames, _, _ = model_window_shape(session)
    pred, last = predict_last_frames(session, arrays, t_frames)
    out = np.full((len(arrays), 3), np.nan, np.float32)
    out[last] = pred
    return out


def eval_ffpm(
    data_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    split: str = "test",
    *,
    batch_size: int = 64,
    threads: int | None = None,
) -> dict[str, Any]:
    """Scores ``model_path`` on ``split`` of the dataset at ``data_dir`` (last frame of each
    window); a model whose parts do not match its record's sha256 is refused."""
    ds = load_dataset(data_dir)
    verify_model_files(model_path)
    session = open_session(model_path, threads)
    try:
        t_frames, h, w = model_window_shape(session)
    except ModelError as e:
        raise ModelError(f"model {model_path}: {e}") from None
    if (h, w) != ds.resolution:
        raise DatasetError(
            f"model takes {h}x{w} frames; dataset {data_dir} is "
            f"{ds.resolution[0]}x{ds.resolution[1]}"
        )
    arrays = ds.load_split(split)
    if len(arrays.episode_ids) == 0:
        raise DatasetError(f"split {split!r} of {data_dir} has no episodes")
    t0 = time.perf_counter()
    pred, last = predict_last_frames(session, arrays, t_frames, batch_size)
    elapsed = time.perf_counter() - t0
    if len(last) == 0:
        raise DatasetError(f"split {split!r} has no episode with at least T = {t_frames} frames")
    true = arrays.force_true[last]
    ep_of_sample = np.searchsorted(arrays.offsets, last, side="right") - 1
    speeds = arrays.speed_mm_s[ep_of_sample]
    trajectories = arrays.trajectory[ep_of_sample]
    result = force_metrics(pred, true)
    result.update(
        {
            "per_speed": per_speed_metrics(pred, true, speeds),
            "per_trajectory": grouped_metrics(pred, true, trajectories),
            "split": split,
            "scored": "last frame of each T-window (causal estimate)",
            "frames": t_frames,
            "n_episodes": int(len(arrays.episode_ids)),
            "episode_ids": arrays.episode_ids.tolist(),
            "model": str(model_path),
            "data": str(data_dir),
            "manifest_sha256": manifest_sha256(data_dir),
            "content_sha256": content_sha256(data_dir),
            "inference_s": elapsed,
            "windows_per_s": len(last) / elapsed if elapsed > 0 else float("nan"),
        }
    )
    return result


def format_summary(r: dict[str, Any]) -> str:
    lines = [
        f"{r['model']} on {r['split']} ({r['n_episodes']} episodes, {r['n_samples']} scored "
        f"frames, T={r['frames']})",
        f"  MAE {r['mae_n']:.4f} N   MSE {r['mse_n2']:.4f} N^2   R2 {r['r2']:.4f}   "
        f"MAPE {r['mape_pct']:.2f}% ({r['mape_pairs_used']} pairs, {r['mape_pairs_excluded']} "
        f"below {r['mape_threshold_n']} N)   "
        f"|F| MAPE {r['mape_magnitude_pct']:.2f}%",
    ]
    for axis, m in r["per_axis"].items():
        lines.append(
            f"  {axis}: MAE {m['mae_n']:.4f} N  R2 {m['r2']:.4f}  MAPE {m['mape_pct']:.2f}%"
        )
    for speed, m in r["per_speed"].items():
        lines.append(
            f"  {speed} mm/s: n={m['n_samples']}  MAE {m['mae_n']:.4f} N  MAPE {m['mape_pct']:.2f}%"
        )
    return "\n".join(lines)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, type=Path, help="dataset folder (with manifest.json)")
    p.add_argument("--model", required=True, type=Path, help="full model NAME.onnx")
    p.add_argument("--split", choices=("train", "val", "test"), default="test")
    p.add_argument("--batch-size", type=positive_int, default=64)
    p.add_argument(
        "--threads", type=non_negative_int, default=None, help="onnxruntime intra-op threads"
    )
    p.add_argument(
        "--json", action="store_true", help="print the result as one JSON object on the last line"
    )
    p.set_defaults(func=run)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``eval-ffpm`` to ``subparsers``."""
    p = add_command(
        subparsers, "eval-ffpm", "score an exported FFPM ONNX model on a dataset split", __doc__
    )
    _add_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    r = eval_ffpm(
        args.data, args.model, args.split, batch_size=args.batch_size, threads=args.threads
    )
    print(format_summary(r))
    if args.json:
        print(json.dumps(json_safe(r), allow_nan=False))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.evaluate --data DIR --model PATH [--json]``."""
    from tactile_gym.cli import module_main

    return module_main("tactile_gym.ffpm.evaluate", _add_arguments, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
