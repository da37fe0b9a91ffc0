"""ONNX export of a trained force model, checked against PyTorch (training only: imports torch).

Files and their I/O (names are the Rust loader's contract; do not rename):

- ``NAME.onnx``: ``frames`` uint8 [batch, T, 3, H, W] → ``force_n`` float32 [batch, T, 3] (N)
- ``NAME.encoder.onnx`` (ffpm): ``frame_pair`` uint8 [batch, 2, 3, H, W] → ``features``
  float32 [batch, D]
- ``NAME.head.onnx`` (ffpm): ``features`` float32 [batch, T, D] → ``force_n`` float32
  [batch, T, 3] (N)

Frames are oldest first; ``frame_pair`` is (current, previous): ``[:, 0]`` the current frame,
``[:, 1]`` the one before it (``model.FRAME_PAIR_ORDER``; the order the Rust ``ffpm`` crate's
streaming estimator builds, see ``rust/ffpm/src/lib.rs``). Only the batch axis is
dynamic; T, H, W and D are fixed and also stored as metadata properties
(``tactile_gym.frames``, ``.height``, ``.width``, ``.feature_dim``, ``.arch``, ``.role``,
``.frame_pair_order``, ``.model_config``). Export uses the legacy TorchScript exporter
(``dynamo=False``, opset 17). The files are written as one set (:mod:`.model_files`): under
temporary names, renamed into place after the checks, their sha256 in the returned report.

Graphs with MobileNetV3's squeeze-excitation multiplies get
``onnx_layout.broadcast_channel_scales`` (an exact rewrite that lets ONNX Runtime keep them in
its blocked layout when the batch is fixed; the count is the ``tactile_gym.layout_rewrites``
metadata property).

The head file is exported from ``streaming_export.StreamingHead``, an exact
re-parameterisation of ``model.head`` with fewer, fused kernels (the encoder runs once per
frame, the head on the whole window at every frame, so the head's kernel count matters).

After export every file is run through onnxruntime and compared with PyTorch on the sample
input (and at batch 1, to exercise the dynamic axis); for FFPM the ONNX head fed with the ONNX
encoder's outputs is compared with the full ONNX model too. Any difference above ``atol_n``
(default 1e-4 N) raises :class:`ExportParityError`.
"""

from __future__ import annotations

import copy
import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnx.utils
import onnxruntime as ort
import torch

from .model import FFPM, FRAME_PAIR_ORDER, ForceModel
from .model_files import ROLES, commit_parts, part_paths, streaming_paths
from .onnx_layout import rewrite_file
from .streaming_export import StreamingHead

__all__ = ["ATOL_N", "OPSET", "ExportParityError", "export_onnx", "onnx_io", "streaming_paths"]

OPSET = 17
ATOL_N = 1e-4


class ExportParityError(RuntimeError):
    """onnxruntime's output differs from PyTorch's by more than the tolerance."""


def _export(
    module: torch.nn.Module,
    args: tuple[torch.Tensor, ...],
    path: Path,
    input_name: str,
    output_name: str,
) -> None:
    with warnings.catch_warnings():
        # The legacy exporter warns about itself and about LSTM/GRU batch sizes; neither applies.
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            args,
            str(path),
            input_names=[input_name],
            output_names=[output_name],
            dynamic_axes={input_name: {0: "batch"}, output_name: {0: "batch"}},
            opset_version=OPSET,
            do_constant_folding=True,
            dynamo=False,
        )


def _implicit_lstm_state(path: Path, input_name: str, output_name: str) -> None:
    """Drops the LSTM's zero initial state inputs (ONNX defaults them to zeros) and the nodes
    that built them from the batch size, so ONNX Runtime does not run that shape arithmetic."""
    m = onnx.load(str(path))
    for node in m.graph.node:
        if node.op_type == "LSTM":
            del node.input[4:]  # sequence_lens, initial_h, initial_c
    onnx.save(m, str(path))
    # onnx >= 1.24 refuses to extract a model onto its own path: through a file beside it.
    pruned = path.with_name(path.name + ".pruned")
    onnx.utils.extract_model(str(path), str(pruned), [input_name], [output_name])
    pruned.replace(path)


def _add_metadata(path: Path, props: dict[str, Any]) -> None:
    m = onnx.load(str(path))
    del m.metadata_props[:]
    for k, v in props.items():
        entry = m.metadata_props.add()
        entry.key = k
        entry.value = v if isinstance(v, str) else json.dumps(v)
    onnx.checker.check_model(m)
    onnx.save(m, str(path))


def _session(path: Path) -> ort.InferenceSession:
    so = ort.SessionOptions()
    so.log_severity_level = 3
    so.intra_op_num_threads = 1  # the checks are small; one thread avoids stalls on a busy machine
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape != b.shape:
        raise ExportParityError(f"onnxruntime output shape {a.shape} != PyTorch's {b.shape}")
    return float(np.max(np.abs(a.astype(np.float64) - b.astype(np.float64)))) if a.size else 0.0


def _base_metadata(m: ForceModel, metadata: dict[str, Any] | None) -> dict[str, str]:
    """The metadata properties every exported file of ``m`` carries."""
    cfg = m.config
    meta = {
        "tactile_gym.arch": cfg.arch,
        "tactile_gym.frames": str(cfg.frames),
        "tactile_gym.height": str(cfg.height),
        "tactile_gym.width": str(cfg.width),
        "tactile_gym.model_config": json.dumps(cfg.to_dict()),
        "tactile_gym.input_order": "oldest_first",
        "tactile_gym.units": "newtons",
        **{k: (v if isinstance(v, str) else json.dumps(v)) for k, v in (metadata or {}).items()},
    }
    if isinstance(m, FFPM):
        meta["tactile_gym.feature_dim"] = str(m.feature_dim)
        meta["tactile_gym.frame_pair_order"] = ",".join(FRAME_PAIR_ORDER)
    return meta


def _sample_input(
    cfg: Any, sample_frames: np.ndarray | torch.Tensor | None, seed: int
) -> torch.Tensor:
    if sample_frames is None:
        g = np.random.default_rng(seed)
        sample_frames = g.integers(
            0, 256, size=(4, cfg.frames, 3, cfg.height, cfg.width), dtype=np.uint8
        )
    x = torch.as_tensor(np.asarray(sample_frames)).to(torch.uint8).cpu()
    if x.dim() != 5 or tuple(x.shape[1:]) != (cfg.frames, 3, cfg.height, cfg.width):
        raise ValueError(
            f"sample_frames must be uint8 [B, {cfg.frames}, 3, {cfg.height}, {cfg.width}]; "
            f"got {tuple(x.shape)}"
        )
    return x


def _export_full(
    m: ForceModel, x: torch.Tensor, path: Path, meta: dict[str, str], rewrite: Any,
    report: dict[str, Any],
) -> tuple[ort.InferenceSession, np.ndarray]:  # fmt: skip
    """Exports the full model to ``path`` and checks it; returns its session and PyTorch's
    forces on ``x``."""
    with torch.no_grad():
        ref_full = m(x).numpy()
    _export(m, (x,), path, "frames", "force_n")
    rewrites = report["layout_rewrites"]
    rewrites["full"] = rewrite(path)
    _add_metadata(
        path,
        {**meta, "tactile_gym.role": "full", "tactile_gym.layout_rewrites": str(rewrites["full"])},
    )
    full = _session(path)
    d = report["max_abs_diff"]
    d["full"] = _max_diff(full.run(["force_n"], {"frames": x.numpy()})[0], ref_full)
    d["full_batch1"] = _max_diff(full.run(["force_n"], {"frames": x[:1].numpy()})[0], ref_full[:1])
    return full, ref_full


def _export_streaming(
    m: FFPM, x: torch.Tensor, enc_path: Path, head_path: Path, meta: dict[str, str],
    rewrite: Any, report: dict[str, Any], full: ort.InferenceSession, ref_full: np.ndarray,
) -> None:  # fmt: skip
    """Exports FFPM's streaming encoder and head and checks them against PyTorch and the full
    ONNX model."""
    # Pairs for every window position; position 0 has no previous frame in the window, so
    # it is paired with itself (the head discards its flow part: Eq. 1's t = 0 case).
    prev = torch.cat([x[:, :1], x[:, :-1]], dim=1)
    pairs = torch.stack([x, prev], dim=2)  # [B, T, 2, 3, H, W]: (current, previous)
    b, t = x.shape[0], x.shape[1]
    flat_pairs = pairs.flatten(0, 1).contiguous()
    with torch.no_grad():
        ref_feat = m.encoder(flat_pairs)
        ref_head = m.head(ref_feat.view(b, t, -1)).numpy()
    _export(m.encoder, (flat_pairs,), enc_path, "frame_pair", "features")
    rewrites = report["layout_rewrites"]
    rewrites["encoder"] = rewrite(enc_path)
    _add_metadata(
        enc_path,
        {
            **meta,
            "tactile_gym.role": "encoder",
            "tactile_gym.layout_rewrites": str(rewrites["encoder"]),
        },
    )
    lean = StreamingHead(m)
    with torch.no_grad():
        lean_head = lean(ref_feat.view(b, t, -1)).numpy()
    _export(lean, (ref_feat.view(b, t, -1),), head_path, "features", "force_n")
    _implicit_lstm_state(head_path, "features", "force_n")
    _add_metadata(
        head_path,
        {
            **meta,
            "tactile_gym.role": "head",
            "tactile_gym.head_form": "streaming_export.StreamingHead",
        },
    )
    enc, head = _session(enc_path), _session(head_path)
    feat_ort = enc.run(["features"], {"frame_pair": flat_pairs.numpy()})[0]
    d = report["max_abs_diff"]
    d["encoder"] = _max_diff(feat_ort, ref_feat.numpy())
    d["streaming_head_torch"] = _max_diff(lean_head, ref_head)
    d["head"] = _max_diff(
        head.run(["force_n"], {"features": ref_feat.view(b, t, -1).numpy()})[0], ref_head
    )
    stream = head.run(["force_n"], {"features": feat_ort.reshape(b, t, -1)})[0]
    d["streaming_vs_full_torch"] = _max_diff(ref_head, ref_full)
    d["streaming_vs_full_onnx"] = _max_diff(stream, full.run(["force_n"], {"frames": x.numpy()})[0])
    d["head_batch1"] = _max_diff(
        head.run(["force_n"], {"features": feat_ort.reshape(b, t, -1)[:1]})[0], stream[:1]
    )


def _staged_name(dest: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    return Path(name)


def export_onnx(
    model: ForceModel,
    out_onnx: str | os.PathLike[str],
    sample_frames: np.ndarray | torch.Tensor | None = None,
    *,
    atol_n: float = ATOL_N,
    metadata: dict[str, Any] | None = None,
    seed: int = 0,
    layout_rewrite: bool = True,
) -> dict[str, Any]:
    """Exports ``model`` (and, for FFPM, its streaming encoder and head) and verifies parity.

    ``sample_frames`` (uint8 [B, T, 3, H, W]; real dataset windows are best) is the tracing
    and checking input; random frames if None. ``layout_rewrite=False`` skips the
    ``onnx_layout`` rewrite (for benchmarks of its effect). Every file is written under a
    temporary name and renamed into place only when all of them pass
    (:func:`model_files.commit_parts`), so a failed or killed export leaves the old set.
    Returns a report of files, max differences and ``sha256`` (by role; the caller stores it
    in ``NAME.json``'s ``export`` record, which the loaders check).
    """
    rewrite = rewrite_file if layout_rewrite else (lambda path: 0)
    m = copy.deepcopy(model).cpu().eval()
    x = _sample_input(m.config, sample_frames, seed)
    out = Path(out_onnx)
    out.parent.mkdir(parents=True, exist_ok=True)
    dest = part_paths(out)
    roles = ROLES if isinstance(m, FFPM) else ("full",)
    staged = {role: _staged_name(dest[role]) for role in roles}
    report: dict[str, Any] = {
        "opset": OPSET,
        "atol_n": atol_n,
        "files": {role: str(dest[role]) for role in roles},
        "max_abs_diff": {},
        "layout_rewrites": {},
    }
    try:
        meta = _base_metadata(m, metadata)
        full, ref_full = _export_full(m, x, staged["full"], meta, rewrite, report)
        if isinstance(m, FFPM):
            enc, head = staged["encoder"], staged["head"]
            _export_streaming(m, x, enc, head, meta, rewrite, report, full, ref_full)
        bad = {k: v for k, v in report["max_abs_diff"].items() if not v <= atol_n}
        if bad:
            raise ExportParityError(
                f"ONNX export of {out} differs from PyTorch by more than {atol_n}: {bad}"
            )
        report["sha256"] = commit_parts(staged, out)
    finally:
        for tmp in staged.values():
            tmp.unlink(missing_ok=True)
    return report


def onnx_io(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Names, element types and shapes of a model's inputs and outputs (for reports and tests)."""
    s = _session(Path(path))
    return {
        "inputs": [
            {"name": i.name, "type": i.type, "shape": list(i.shape)} for i in s.get_inputs()
        ],
        "outputs": [
            {"name": o.name, "type": o.type, "shape": list(o.shape)} for o in s.get_outputs()
        ],
        "metadata": dict(s.get_modelmeta().custom_metadata_map),
    }
