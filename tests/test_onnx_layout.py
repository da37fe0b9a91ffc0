"""The squeeze-excitation broadcast rewrite: exact, and it does what it is for in ONNX Runtime."""

from __future__ import annotations

import collections

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from tactile_gym.ffpm.export import export_onnx, streaming_paths
from tactile_gym.ffpm.model import build_model
from tactile_gym.ffpm.onnx_layout import broadcast_channel_scales

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    m = build_model("ffpm", 4, 64, 64, cnn_width=0.5)
    m.eval()
    out = tmp_path_factory.mktemp("layout") / "m.onnx"
    report = export_onnx(m, out)
    return out, report


def _optimised_ops(path, tmp_path, batch_of_one: bool) -> collections.Counter:
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.log_severity_level = 3
    so.optimized_model_filepath = str(tmp_path / "opt.onnx")
    if batch_of_one:
        so.add_free_dimension_override_by_name("batch", 1)
    ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    return collections.Counter(n.op_type for n in onnx.load(str(tmp_path / "opt.onnx")).graph.node)


def test_every_se_multiply_is_rewritten_and_recorded(exported):
    out, report = exported
    enc, _ = streaming_paths(out)
    # MobileNetV3-Small has 9 SE blocks. (In the full model the per-frame CNN runs on a reshaped
    # [B·T, ...] tensor whose sizes ONNX shape inference leaves open, so nothing there qualifies.)
    assert report["layout_rewrites"]["encoder"] == 9
    meta = {p.key: p.value for p in onnx.load(str(enc)).metadata_props}
    assert meta["tactile_gym.layout_rewrites"] == "9"
    # Parity against PyTorch is export_onnx's own check (it raised otherwise); a second pass
    # finds nothing left.
    assert broadcast_channel_scales(onnx.load(str(enc))) == 0


def test_rewrite_is_exact_on_a_broadcast_multiply():
    x = helper_model()
    rewritten = onnx.load_from_string(x.SerializeToString())
    assert broadcast_channel_scales(rewritten) == 1
    feed = {
        "x": np.random.default_rng(1).standard_normal((3, 5, 4, 6)).astype(np.float32),
        "s": np.random.default_rng(2).standard_normal((3, 5, 1, 1)).astype(np.float32),
    }
    a = ort.InferenceSession(x.SerializeToString(), providers=["CPUExecutionProvider"]).run(
        None, feed
    )[0]
    b = ort.InferenceSession(rewritten.SerializeToString(), providers=["CPUExecutionProvider"]).run(
        None, feed
    )[0]
    np.testing.assert_array_equal(a, b)


def helper_model() -> onnx.ModelProto:
    from onnx import TensorProto, helper

    g = helper.make_graph(
        [helper.make_node("Mul", ["s", "x"], ["y"], name="se")],
        "g",
        [
            helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", 5, 4, 6]),
            helper.make_tensor_value_info("s", TensorProto.FLOAT, ["batch", 5, 1, 1]),
        ],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["batch", 5, 4, 6])],
    )
    return helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])


def test_with_a_fixed_batch_onnx_runtime_keeps_the_multiplies_blocked(exported, tmp_path):
    """What the rewrite is for: fewer layout conversions once the Rust single-env path fixes
    the batch. (A test of ONNX Runtime's optimiser: if a new version stops doing this, the
    rewrite no longer earns its place.)"""
    out, _ = exported
    enc, _ = streaming_paths(out)
    dynamic = _optimised_ops(enc, tmp_path, batch_of_one=False)
    fixed = _optimised_ops(enc, tmp_path, batch_of_one=True)
    reorders = lambda c: c["ReorderInput"] + c["ReorderOutput"]  # noqa: E731
    assert reorders(fixed) < reorders(dynamic) / 2, (fixed, dynamic)
    assert sum(fixed.values()) < sum(dynamic.values())
