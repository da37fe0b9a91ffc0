"""The files of one exported force model, kept together as a set (numpy only, no torch).

An export is ``NAME.onnx`` (the full model), for FFPM its streaming parts ``NAME.encoder.onnx``
and ``NAME.head.onnx``, and the run record ``NAME.json``. The record's ``export.sha256`` holds
the sha256 of every part (by role: ``full``, ``encoder``, ``head``), and a loader calls
:func:`verify_model_files` before it opens any part, so a set whose files come from two
exports (one killed while it replaced the files, or a part copied over by hand) is refused
with a ``ModelError`` that names the file, instead of running a mix. A record without
``export.sha256`` (exports made before the hashes were recorded) is trusted as before.

The exporter writes every part under a temporary name first and renames the parts into place
only after its parity checks (:func:`commit_parts`); the record is written last.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tactile_gym.errors import ModelError
from tactile_gym.fileio import atomic_write_text
from tactile_gym.reporting import sha256_file

__all__ = [
    "ROLES",
    "commit_parts",
    "part_paths",
    "read_record",
    "record_path",
    "sha256_file",
    "streaming_paths",
    "verify_model_files",
]

ROLES = ("full", "encoder", "head")


def streaming_paths(out_onnx: str | os.PathLike[str]) -> tuple[Path, Path]:
    """``models/NAME.onnx`` → (``models/NAME.encoder.onnx``, ``models/NAME.head.onnx``)."""
    p = Path(out_onnx)
    stem = p.name[: -len(".onnx")] if p.name.endswith(".onnx") else p.name
    return p.with_name(stem + ".encoder.onnx"), p.with_name(stem + ".head.onnx")


def part_paths(model_path: str | os.PathLike[str]) -> dict[str, Path]:
    """Where each part of the model ``NAME.onnx`` lives, by role."""
    encoder, head = streaming_paths(model_path)
    return {"full": Path(model_path), "encoder": encoder, "head": head}


def record_path(model_path: str | os.PathLike[str]) -> Path:
    """The run record ``NAME.json`` of the model ``NAME.onnx``."""
    return Path(model_path).with_suffix(".json")


def read_record(path: Path) -> dict[str, Any] | None:
    """A model's run record (``NAME.json``), or None if there is none."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelError(f"model record {path} cannot be read: {e}") from e
    if not isinstance(record, dict):
        raise ModelError(f"model record {path} is not a JSON object")
    return record


def recorded_hashes(model_path: str | os.PathLike[str]) -> dict[str, str] | None:
    """``export.sha256`` of the model's record, or None (no record, or an older export)."""
    record = read_record(record_path(model_path))
    hashes = ((record or {}).get("export") or {}).get("sha256")
    if hashes is None:
        return None
    if not isinstance(hashes, dict) or not set(hashes) <= set(ROLES):
        raise ModelError(f"model record {record_path(model_path)}: export.sha256 is malformed")
    return {str(k): str(v) for k, v in hashes.items()}


def verify_model_files(model_path: str | os.PathLike[str]) -> None:
    """Refuses (``ModelError`` naming the file) a model whose parts do not match the sha256
    its record holds; does nothing for a model without a record or hashes."""
    hashes = recorded_hashes(model_path)
    if hashes is None:
        return
    paths = part_paths(model_path)
    for role, want in hashes.items():
        path = paths[role]
        if not path.is_file():
            raise ModelError(f"{path} is missing: the {role} part of {Path(model_path).name}")
        got = sha256_file(path)
        if got != want:
            raise ModelError(
                f"{path} does not match its model record {record_path(model_path)} (sha256 "
                f"{got[:12]}…, recorded {want[:12]}…): the files of {Path(model_path).name} "
                "come from different exports; export them again together"
            )


def commit_parts(staged: Mapping[str, Path], model_path: str | os.PathLike[str]) -> dict[str, str]:
    """Renames the staged parts (role → temporary file beside its destination) onto
    :func:`part_paths`; returns their sha256 by role.

    An existing record gets the new hashes *before* the renames, so that a run killed between
    two renames leaves a set the loaders refuse, never one they run; the caller then writes the
    complete record."""
    hashes = {role: sha256_file(tmp) for role, tmp in staged.items()}
    record = read_record(record_path(model_path))
    if record is not None:
        export = record.get("export")
        record["export"] = {**(export if isinstance(export, dict) else {}), "sha256": hashes}
        atomic_write_text(record_path(model_path), json.dumps(record, indent=1) + "\n")
    dest = part_paths(model_path)
    for role, tmp in staged.items():
        os.replace(tmp, dest[role])
    return hashes
