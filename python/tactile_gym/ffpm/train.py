"""Training of FFPM and the baselines (paper Sec. IV-A), ONNX export, and a JSON run record.

torch is imported inside :func:`train_ffpm`, so building the CLI parser costs nothing and works
without torch.

Recipe (Sec. IV-A): AdamW, lr 1e-3, weight decay 0.01, cosine decay to 1e-7 over the run (per
step; with ``max_minutes`` the schedule follows whichever of steps or wall time is further
along, so a time-capped run still ends at the low rate), loss Eq. 12 on forces normalised by
the training set's per-axis mean/std. The training split's windows (T consecutive frames
within one episode, stride 1) are shuffled each epoch. After each epoch the model is scored on
the validation split by the MAE of each window's last frame (the deployable estimate), and the
best epoch's weights are kept (also saved as ``NAME.pt``). The best model is exported as ONNX
(:mod:`tactile_gym.ffpm.export`, parity-checked on real dataset windows), and the test split
is scored by running that ONNX file through onnxruntime (:func:`evaluate.eval_ffpm`), so the
reported numbers are those of the deployed artefact, on episodes never trained on.

``extra_train`` (``--extra-train DIR``, repeatable) adds the train split of other datasets of the
same resolution (typically recorded with ``--val-frac 0 --test-frac 0`` and another ``--seed``)
to the training windows; validation and test stay those of ``data_dir``, so the scores remain
comparable with models trained on ``data_dir`` alone.

``init_from`` (``--init-from NAME.pt``) starts from a checkpoint that ``train-ffpm`` wrote
(fine-tuning, or a second cosine cycle on more data) instead of fresh weights. The model
config comes from the checkpoint (architecture flags given here must agree with it), and so do
the pixel and force normalisations, so the loss keeps its scale. The parent's training record
(``NAME.json`` beside the checkpoint, if there) is copied into this run's record under
``init_from``, and ``windows_seen_total`` adds the parent's windows to this run's: the
provenance of a fine-tuned model stays one file.

``NAME.json`` beside ``NAME.onnx`` records the arguments, model config, dataset manifest
sha256 and split, epochs run, per-epoch history, wall time, machine, export parity and the
val / test metrics.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import random
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.subcommand import entry_points, recorded_command
from tactile_gym.fileio import atomic_write_text, check_writable
from tactile_gym.reporting import machine_info, package_versions

from .dataset import (
    DatasetError,
    SplitArrays,
    concat_splits,
    content_sha256,
    load_dataset,
    manifest_sha256,
    sample_windows,
)
from .metrics import json_safe
from .train_loop import LoopResult, TrainLoop

ARCH_CHOICES = ("ffpm", "cnn", "cnn-gru", "cnn-vit", "efficientvit", "mamba-sea")
LR_MIN = 1e-7
#: The command line's default wall-clock cap: the default run (the default dataset, 200
#: epochs requested) fits a 2-core CPU in about this time, the schedule ending at LR_MIN.
DEFAULT_MAX_MINUTES = 45.0
#: The arguments a training record keeps (``args``), in the record's order.
_ARG_NAMES = (
    "data_dir", "out_onnx", "frames", "epochs", "arch", "use_extractor", "use_attention", "seed",
    "batch_size", "max_minutes", "device", "tensorboard_dir", "lr", "lr_min", "weight_decay",
    "threads", "model_flags", "extra_train", "init_from",
)  # fmt: skip


def _pixel_stats(frames: np.ndarray, max_frames: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    step = max(1, len(frames) // max_frames)
    x = frames[::step].astype(np.float32) / 255.0
    return x.mean(axis=(0, 2, 3)), x.std(axis=(0, 2, 3))


def _machine(device: str) -> dict[str, Any]:
    import torch

    m = machine_info()
    info = {
        "platform": m.platform,
        "processor": m.processor,
        "python": m.python,
        "cpu_count": m.logical_cores,
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        **package_versions(["onnxruntime"]),
        "device": device,
    }
    if device.startswith("cuda") and torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(torch.device(device))
    return info


def _load_parent(checkpoint: Path, model: Any) -> tuple[Any, dict[str, Any] | None]:
    """Loads ``checkpoint``'s weights into a model of its own config, which must agree with
    ``model``'s (the one the command line asked for); returns (model, parent record or None)."""
    from .model import load_checkpoint

    if not checkpoint.is_file():
        raise FileNotFoundError(f"--init-from {checkpoint}: no such checkpoint")
    parent_model = load_checkpoint(checkpoint)
    asked = model.config.to_dict()
    differ = {
        k: (asked[k], v) for k, v in parent_model.config.to_dict().items() if asked.get(k) != v
    }
    if differ:
        detail = ", ".join(f"{k}: asked {a!r}, checkpoint {c!r}" for k, (a, c) in differ.items())
        raise ValueError(
            f"--init-from {checkpoint}: the checkpoint's model differs from the one asked for "
            f"({detail})"
        )
    json_path = checkpoint.with_suffix(".json")
    parent = json.loads(json_path.read_text()) if json_path.is_file() else None
    return parent_model, parent


@dataclass
class _TrainData:
    """The dataset, the concatenated train split(s) and their windows."""

    ds: Any
    train: SplitArrays
    val: SplitArrays
    train_index: Any
    val_windows: int
    extra_records: list[dict[str, Any]]


def _load_train_data(
    data_dir: str | os.PathLike[str], extra_train: Sequence[str | os.PathLike[str]], frames: int
) -> _TrainData:
    ds = load_dataset(data_dir)
    parts = [ds.load_split("train")]
    extra_records = []
    for extra_dir in extra_train:
        extra = load_dataset(extra_dir)
        if tuple(extra.resolution) != tuple(ds.resolution):
            raise DatasetError(
                f"--extra-train {extra_dir}: resolution {extra.resolution} != {data_dir}'s "
                f"{ds.resolution}"
            )
        part = extra.load_split("train")
        extra_records.append(
            {
                "path": str(extra_dir),
                "manifest_sha256": manifest_sha256(extra_dir),
                "content_sha256": content_sha256(extra_dir),
                "train_episodes": part.episode_ids.tolist(),
                "train_samples": len(part),
            }
        )
        parts.append(part)
    train = concat_splits(parts)
    val = ds.load_split("val")
    train_index = train.index(frames)
    if len(train_index) == 0:
        raise DatasetError(f"the train split of {data_dir} has no window of {frames} frames")
    return _TrainData(ds, train, val, train_index, len(val.index(frames)), extra_records)


def _check_run_args(arch: str, epochs: int, batch_size: int, out_onnx: Path) -> None:
    """Refuses bad arguments and an unwritable ``--out`` before any data is read or any epoch
    is run."""
    if arch not in ARCH_CHOICES:
        raise ValueError(f"arch={arch!r}: must be one of {ARCH_CHOICES}")
    if epochs < 1 or batch_size < 1:
        raise ValueError(f"epochs={epochs}, batch_size={batch_size}: both must be >= 1")
    if out_onnx.suffix != ".onnx":
        raise ValueError(f"--out {out_onnx}: must end in .onnx")
    check_writable(out_onnx, "--out")


def _seeded_device(seed: int, threads: int | None, device: str) -> Any:
    import torch

    if threads:
        torch.set_num_threads(int(threads))
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002  (code that draws from the legacy global state)
    torch.manual_seed(seed)
    dev = torch.device(device)
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise RuntimeError("device='cuda' but torch sees no GPU")
        torch.backends.cudnn.deterministic = True
        torch.backends.cudnn.benchmark = False
    return dev


def _initial_model(
    arch: str,
    frames: int,
    data: _TrainData,
    model_flags: dict[str, Any],
    init_from: str | os.PathLike[str] | None,
) -> tuple[Any, dict[str, Any] | None, dict[str, np.ndarray]]:
    """A new model normalised on the train split, or ``init_from``'s (its normalisation kept);
    its parent record; the normalisation."""
    from .model import build_model

    h, w = data.ds.resolution
    model = build_model(arch, frames, h, w, **model_flags)
    parent = None
    if init_from is not None:
        model, parent = _load_parent(Path(init_from), model)
        pix_mean, pix_std = (
            model.pixel_norm.mean.numpy().copy(),
            model.pixel_norm.std.numpy().copy(),
        )
        f_off, f_scale = (
            model.force_norm.offset.numpy().copy(),
            model.force_norm.scale.numpy().copy(),
        )
    else:
        pix_mean, pix_std = _pixel_stats(data.train.frames)
        f_off = data.train.force_true.mean(axis=0)
        f_scale = np.maximum(data.train.force_true.std(axis=0), 0.01)
        model.set_normalisation(pix_mean, pix_std, f_off, f_scale)
    norm = {
        "pixel_mean": pix_mean,
        "pixel_std": pix_std,
        "force_offset_n": f_off,
        "force_scale_n": f_scale,
    }
    return model, parent, norm


def _export_and_score(
    model: Any,
    data: _TrainData,
    data_dir: str | os.PathLike[str],
    out_onnx: Path,
    frames: int,
    threads: int | None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Exports the best weights and scores the ONNX file on val and test; (export, metrics)."""
    from .evaluate import eval_ffpm
    from .export import export_onnx

    model.eval()
    # Parity is checked on real windows: from the test split if it has any, else val, else train.
    sample = sample_windows((data.ds.load_split("test"), data.val, data.train), frames)
    export_report = export_onnx(
        copy.deepcopy(model).cpu(),
        out_onnx,
        sample,
        metadata={"tactile_gym.dataset_manifest_sha256": manifest_sha256(data_dir)},
    )
    split_metrics: dict[str, Any] = {}
    for split in ("val", "test"):
        try:
            split_metrics[split] = eval_ffpm(data_dir, out_onnx, split, threads=threads)
        except DatasetError as e:
            split_metrics[split] = {"error": str(e)}
    return export_report, split_metrics


def _dataset_record(
    data_dir: str | os.PathLike[str], data: _TrainData, val_windows: int
) -> dict[str, Any]:
    h, w = data.ds.resolution
    return {
        "path": str(data_dir),
        "manifest_sha256": manifest_sha256(data_dir),
        "content_sha256": content_sha256(data_dir),
        "resolution": [h, w],
        "split": {s: data.ds.episode_ids(s) for s in ("train", "val", "test")},
        "train_samples": len(data.train),
        "train_windows": len(data.train_index),
        "extra_train": data.extra_records,
        "val_windows": val_windows,
    }


def _loop_record(
    loop: LoopResult, epochs: int, val_windows: int, parent: dict[str, Any] | None
) -> dict[str, Any]:
    seen = loop.windows_seen
    parent_seen = (
        int(parent.get("windows_seen_total", parent.get("windows_seen", 0))) if parent else 0
    )
    return {
        "epochs_requested": epochs,
        "epochs_run": len(loop.history),
        "stopped_by_time_limit": loop.stopped_early,
        "steps": loop.step,
        "best_epoch": loop.best["epoch"],
        "best_by": "val last-frame MAE (N)" if val_windows else "latest epoch (no val windows)",
        "history": loop.history,
        "train_time_s": loop.train_time_s,
        "windows_seen": seen,
        "windows_seen_total": seen + parent_seen,
    }


def _training_record(
    args: dict[str, Any],
    command: str | None,
    model: Any,
    norm: dict[str, np.ndarray],
    data: _TrainData,
    data_dir: str | os.PathLike[str],
    loop: LoopResult,
    epochs: int,
    parent: dict[str, Any] | None,
    init_from: str | os.PathLike[str] | None,
    t_start: float,
    dev: Any,
    ckpt_path: Path,
    export_report: dict[str, Any],
    split_metrics: dict[str, Any],
) -> dict[str, Any]:
    """``NAME.json``: how the model was made, on what, and how it scored."""
    from .model import count_parameters

    called = f"train_ffpm({', '.join(f'{k}={v!r}' for k, v in args.items())})"
    return {
        "format_version": 1,
        "kind": "tactile_gym.ffpm.train",
        "command": command if command is not None else called,
        "args": args,
        "model_config": model.config.to_dict(),
        "parameters": count_parameters(model),
        "normalisation": norm,
        "dataset": _dataset_record(data_dir, data, data.val_windows),
        **_loop_record(loop, epochs, data.val_windows, parent),
        "init_from": None
        if init_from is None
        else {"checkpoint": str(init_from), "parent_record": parent},
        "step_time_s": loop.step_time_s,
        "seconds_per_1000_train_windows": loop.step_time_s / loop.windows_seen * 1000.0
        if loop.windows_seen
        else None,
        "wall_time_s": time.perf_counter() - t_start,
        "machine": _machine(str(dev)),
        "files": {**export_report["files"], "checkpoint": str(ckpt_path)},
        "export": export_report,
        "val_metrics": split_metrics["val"],
        "test_metrics": split_metrics["test"],
    }


def _train(
    model: Any,
    data: _TrainData,
    dev: Any,
    ckpt_path: Path,
    *,
    seed: int,
    frames: int,
    epochs: int,
    batch_size: int,
    lr: float,
    lr_min: float,
    weight_decay: float,
    max_minutes: float | None,
    tensorboard_dir: str | os.PathLike[str] | None,
    progress: bool,
) -> LoopResult:
    """AdamW on ``model`` (moved to ``dev``) for :class:`TrainLoop`; TensorBoard if asked."""
    import torch

    model.to(dev)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    writer = None
    if tensorboard_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(tensorboard_dir))
    rng = np.random.default_rng(seed)
    return TrainLoop(
        model,
        opt,
        data.train,
        data.train_index,
        data.val,
        data.val_windows,
        frames,
        epochs,
        batch_size,
        lr,
        lr_min,
        None if max_minutes is None else max_minutes * 60.0,
        dev,
        ckpt_path,
        writer,
        progress,
    ).run(rng)


def _recorded_args(given: Mapping[str, Any]) -> dict[str, Any]:
    """The record's ``args``: :func:`train_ffpm`'s arguments as JSON values (paths as text)."""
    args = {k: (str(v) if isinstance(v, os.PathLike) else v) for k, v in given.items()}
    args = {k: v for k, v in args.items() if k in _ARG_NAMES}
    args["model_flags"] = given["model_flags"] or {}
    args["extra_train"] = [str(d) for d in given["extra_train"]]
    return args


def train_ffpm(
    data_dir: str | os.PathLike[str],
    out_onnx: str | os.PathLike[str],
    frames: int = 4,
    epochs: int = 200,
    arch: str = "ffpm",
    use_extractor: bool = True,
    use_attention: bool = True,
    seed: int = 0,
    batch_size: int = 32,
    max_minutes: float | None = None,
    device: str = "cpu",
    tensorboard_dir: str | os.PathLike[str] | None = None,
    *,
    lr: float = 1e-3,
    lr_min: float = LR_MIN,
    weight_decay: float = 0.01,
    threads: int | None = None,
    progress: bool = True,
    command: str | None = None,
    model_flags: dict[str, Any] | None = None,
    extra_train: Sequence[str | os.PathLike[str]] = (),
    init_from: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Trains ``arch`` on the dataset's train split, exports ``out_onnx`` (+ streaming parts
    for ffpm) and ``NAME.json``; returns the JSON record as a dict."""
    t_start = time.perf_counter()
    args = _recorded_args(locals())
    out_onnx = Path(out_onnx)
    _check_run_args(arch, epochs, batch_size, out_onnx)
    dev = _seeded_device(seed, threads, device)
    data = _load_train_data(data_dir, extra_train, frames)
    flags = {"use_extractor": use_extractor, "use_attention": use_attention, **(model_flags or {})}
    model, parent, norm = _initial_model(arch, frames, data, flags, init_from)
    ckpt_path = out_onnx.with_suffix(".pt")
    loop = _train(
        model,
        data,
        dev,
        ckpt_path,
        seed=seed,
        frames=frames,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        lr_min=lr_min,
        weight_decay=weight_decay,
        max_minutes=max_minutes,
        tensorboard_dir=tensorboard_dir,
        progress=progress,
    )
    assert loop.best_state is not None
    model.load_state_dict(loop.best_state)
    export_report, split_metrics = _export_and_score(
        model, data, data_dir, out_onnx, frames, threads
    )
    record = _training_record(
        args,
        command,
        model,
        norm,
        data,
        data_dir,
        loop,
        epochs,
        parent,
        init_from,
        t_start,
        dev,
        ckpt_path,
        export_report,
        split_metrics,
    )
    record["wall_time_s"] = time.perf_counter() - t_start
    json_path = out_onnx.with_suffix(".json")
    # Last and atomically: the record holds the parts' hashes, so it lands after them.
    atomic_write_text(json_path, json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n")
    return record


# ----------------------------------------------------------------------------------------------
# CLI: `tactile-gym train-ffpm ...`


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, type=Path, help="dataset folder (with manifest.json)")
    p.add_argument(
        "--out", required=True, type=Path, help="output models/NAME.onnx (NAME.json etc. beside it)"
    )
    p.add_argument(
        "--extra-train",
        action="append",
        type=Path,
        default=[],
        metavar="DIR",
        help="also train on DIR's train split (repeatable); val and test stay --data's",
    )
    p.add_argument(
        "--frames", type=int, default=4, help="T, frames per window (default 4, Table II)"
    )
    p.add_argument("--epochs", type=int, default=200, help="epochs (default 200, Sec. IV-A)")
    p.add_argument("--arch", choices=ARCH_CHOICES, default="ffpm")
    p.add_argument(
        "--no-extractor",
        action="store_true",
        help="ablation: flow branch sees raw frames, not Eq. 1 differences",
    )
    p.add_argument(
        "--no-attention", action="store_true", help="ablation: no temporal attention (Eq. 5–6)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument(
        "--max-minutes",
        type=float,
        default=DEFAULT_MAX_MINUTES,
        help="stop training after this wall time, minutes; the cosine schedule follows it "
        "(default "
        f"{DEFAULT_MAX_MINUTES:g}, so the default run fits a 2-core CPU; 0: no cap, all --epochs)",
    )
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    p.add_argument("--tensorboard", type=Path, default=None, help="TensorBoard log folder")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument(
        "--crop-px",
        type=int,
        default=0,
        help="pixels trimmed from each border inside the model (Sec. III-A's I -> I')",
    )
    p.add_argument(
        "--cnn-width",
        type=float,
        default=1.0,
        help="MobileNetV3-Small width multiplier (default 1.0, the paper's; 0.5 runs the encoder "
        "in about 60 %% of the time)",
    )
    p.add_argument(
        "--efficientvit",
        default=None,
        metavar="NAME",
        help="timm model for --arch efficientvit (default efficientvit_m0; the paper's size "
        "matches efficientvit_m5)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch CPU threads (on a shared machine 1 can be many times faster than the default)",
    )
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        metavar="NAME.pt",
        help="start from this train-ffpm checkpoint (its config and normalisation) instead of "
        "fresh weights",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def _model_flags(args: argparse.Namespace) -> dict[str, Any] | None:
    """The ModelConfig fields the command line sets away from their defaults."""
    flags: dict[str, Any] = {}
    if args.crop_px:
        flags["crop_px"] = args.crop_px
    if args.cnn_width != 1.0:
        flags["cnn_width"] = args.cnn_width
    if args.efficientvit:
        if args.arch != "efficientvit":
            raise SystemExit("train-ffpm: --efficientvit needs --arch efficientvit")
        flags["efficientvit"] = args.efficientvit
    return flags or None


def run(args: argparse.Namespace) -> int:
    if args.init_from is not None and not args.init_from.is_file():
        print(
            f"tactile-gym train-ffpm: --init-from {args.init_from}: no such checkpoint",
            file=sys.stderr,
        )
        return 2
    record = train_ffpm(
        args.data,
        args.out,
        frames=args.frames,
        epochs=args.epochs,
        arch=args.arch,
        use_extractor=not args.no_extractor,
        use_attention=not args.no_attention,
        seed=args.seed,
        batch_size=args.batch_size,
        max_minutes=args.max_minutes or None,
        device=args.device,
        tensorboard_dir=args.tensorboard,
        lr=args.lr,
        threads=args.threads,
        progress=not args.quiet,
        command=recorded_command(args),
        model_flags=_model_flags(args),
        extra_train=args.extra_train,
        init_from=args.init_from,
    )
    t = record["test_metrics"]
    print(
        f"wrote {record['files']['full']} and "
        f"{Path(record['files']['full']).with_suffix('.json')}; "
        f"{record['epochs_run']} epochs in {record['train_time_s']:.0f} s, best epoch "
        f"{record['best_epoch']}"
    )
    if "mae_n" in t:
        print(
            f"test (ONNX, last frame): MAE {t['mae_n']:.4f} N  MSE {t['mse_n2']:.4f}  MAPE "
            f"{t['mape_pct']}%  R2 {t['r2']}"
        )
    else:
        print(f"test: {t.get('error')}")
    return 0


add_parser, main = entry_points(
    "train-ffpm",
    "train FFPM (or a baseline) on a dataset and export ONNX + a JSON record",
    __doc__,
    _add_arguments,
    "tactile_gym.ffpm.train",
)


if __name__ == "__main__":
    raise SystemExit(main())
