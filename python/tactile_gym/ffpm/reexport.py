"""``tactile-gym export-ffpm``: re-export a trained checkpoint (``NAME.pt``) to its ONNX files.

Training exports automatically; this command is for when the exporter changes (a faster
streaming head, a new opset) and the weights do not: it rebuilds the model from the
checkpoint, exports ``NAME.onnx`` (+ ``NAME.encoder.onnx`` / ``NAME.head.onnx`` for FFPM)
with the parity checks of ``export.export_onnx`` (1e-4 N against PyTorch on real dataset
windows, or random frames without ``--data``), and, if ``NAME.json`` exists beside the
output, replaces its ``export`` record and appends the command to its ``reexports`` list.
The weights and the training record's metrics are not touched: the math is the same.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import shlex
import sys
from pathlib import Path
from typing import Any

from tactile_gym.commands.options import add_command
from tactile_gym.errors import ModelError
from tactile_gym.fileio import atomic_write_text, check_writable


def load_checkpoint_file(checkpoint: Path) -> Any:
    """The model of a ``train-ffpm`` checkpoint, or a ``ModelError`` naming the file (missing,
    not a checkpoint, or one whose contents torch's weights-only loader refuses)."""
    import pickle
    import zipfile

    from .model import load_checkpoint

    if not checkpoint.is_file():
        raise ModelError(f"checkpoint {checkpoint} does not exist")
    try:
        return load_checkpoint(checkpoint)
    except (pickle.UnpicklingError, zipfile.BadZipFile, EOFError, KeyError, TypeError) as e:
        raise ModelError(f"checkpoint {checkpoint} is not a train-ffpm checkpoint: {e}") from e
    except RuntimeError as e:  # torch: "PytorchStreamReader failed ...", size mismatches
        raise ModelError(f"checkpoint {checkpoint} cannot be loaded: {e}") from e


def reexport(
    checkpoint: Path, out_onnx: Path, data_dir: Path | None = None, command: str | None = None
) -> dict[str, Any]:
    """Exports the checkpoint's model to ``out_onnx`` (and its parts); returns the export report.

    Every output is checked before the checkpoint is loaded; the ONNX files are replaced as one
    set and ``NAME.json`` last (with the parts' sha256)."""
    import torch

    from .dataset import load_dataset, sample_windows
    from .export import export_onnx
    from .metrics import json_safe
    from .model_files import part_paths, read_record, record_path

    for path in (*part_paths(out_onnx).values(), record_path(out_onnx)):
        check_writable(path, "--out")
    model = load_checkpoint_file(checkpoint)
    sample = None
    if data_dir is not None:
        ds = load_dataset(data_dir)
        sample = sample_windows(
            (ds.load_split(s) for s in ("test", "val", "train")), model.config.frames
        )
    json_path = record_path(out_onnx)
    record = read_record(json_path)
    meta = None
    if record is not None and record.get("dataset", {}).get("manifest_sha256"):
        meta = {"tactile_gym.dataset_manifest_sha256": record["dataset"]["manifest_sha256"]}
    report = export_onnx(model, out_onnx, sample, metadata=meta)
    if record is not None:
        record["export"] = report
        record.setdefault("reexports", []).append(
            {
                "command": command,
                "checkpoint": str(checkpoint),
                "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                "torch": torch.__version__,
                "sample": f"8 windows of {data_dir}" if data_dir is not None else "random frames",
            }
        )
        atomic_write_text(
            json_path, json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n"
        )
    return report


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--checkpoint", required=True, type=Path, help="the NAME.pt written by train-ffpm"
    )
    p.add_argument(
        "--out", required=True, type=Path, help="models/NAME.onnx (parts and NAME.json beside it)"
    )
    p.add_argument(
        "--data",
        type=Path,
        default=None,
        help="dataset whose windows the parity check uses (default: random frames)",
    )


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``export-ffpm`` to ``subparsers`` (imports no torch)."""
    p = add_command(
        subparsers,
        "export-ffpm",
        "re-export a trained FFPM checkpoint (.pt) to ONNX with parity checks",
        __doc__,
    )
    _add_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    report = reexport(args.checkpoint, args.out, args.data, command=shlex.join(sys.argv))
    worst = max(report["max_abs_diff"].values())
    print(
        f"wrote {', '.join(report['files'].values())}; "
        f"largest difference from PyTorch {worst:.2e} N"
    )
    return 0
