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


def reexport(
    checkpoint: Path, out_onnx: Path, data_dir: Path | None = None, command: str | None = None
) -> dict[str, Any]:
    """Exports the checkpoint's model to ``out_onnx`` (and its parts); returns the export report."""
    import torch

    from .dataset import load_dataset, sample_windows
    from .export import export_onnx
    from .metrics import json_safe
    from .model import load_checkpoint

    model = load_checkpoint(checkpoint)
    sample = None
    if data_dir is not None:
        ds = load_dataset(data_dir)
        sample = sample_windows(
            (ds.load_split(s) for s in ("test", "val", "train")), model.config.frames
        )
    json_path = out_onnx.with_suffix(".json")
    record = json.loads(json_path.read_text()) if json_path.exists() else None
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
        json_path.write_text(json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n")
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
    p = subparsers.add_parser(
        "export-ffpm",
        help="re-export a trained FFPM checkpoint (.pt) to ONNX with parity checks",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    if not args.checkpoint.is_file():
        print(
            f"tactile-gym export-ffpm: checkpoint {args.checkpoint} does not exist", file=sys.stderr
        )
        return 2
    report = reexport(args.checkpoint, args.out, args.data, command=shlex.join(sys.argv))
    worst = max(report["max_abs_diff"].values())
    print(
        f"wrote {', '.join(report['files'].values())}; largest difference from PyTorch {worst:.2e} N"
    )
    return 0
