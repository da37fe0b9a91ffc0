"""An exact graph rewrite that lets ONNX Runtime keep MobileNetV3 in its blocked layout.

ONNX Runtime's CPU provider runs convolutions in a blocked channel layout (NCHWc) and inserts
a conversion kernel (``ReorderOutput`` / ``ReorderInput``) wherever a tensor meets a node its
NCHWc transformer does not handle. An elementwise ``Mul`` is handled only when both inputs are
blocked tensors of the same shape, so MobileNetV3's squeeze-excitation multiply x ⊙ s
(x [N, C, H, W], s [N, C, 1, 1]: a broadcast) leaves the blocked layout and comes back: 33 of
the streaming encoder's 121 kernels at 64 × 64 input are such conversions.

:func:`broadcast_channel_scales` writes that broadcast out as a nearest-neighbour ``Resize`` of
s to H × W (every value copied, so the result is bit-identical), which ONNX Runtime runs
blocked. With a dynamic batch dimension it still cannot prove the two shapes equal and keeps
the ``Mul`` in NCHW; with the batch fixed at load time (a free-dimension override, which the
Rust estimators set for a single env) the ``Mul`` runs blocked too and the encoder drops to
109 kernels, 12 of them conversions. Dynamic-batch sessions (the vector env) run more kernels
with the rewrite but cost the same or less per frame pair; ``scripts/ffpm_bench.py`` measures
both.
"""

from __future__ import annotations

import os

import numpy as np
import onnx
from onnx import helper, numpy_helper, shape_inference


def _static_shapes(model: onnx.ModelProto) -> dict[str, list[int | None]]:
    inferred = shape_inference.infer_shapes(model)
    shapes: dict[str, list[int | None]] = {}
    for vi in [*inferred.graph.value_info, *inferred.graph.input, *inferred.graph.output]:
        dims = vi.type.tensor_type.shape.dim
        shapes[vi.name] = [d.dim_value if d.HasField("dim_value") else None for d in dims]
    return shapes


def _is_map(shape: list[int | None] | None) -> bool:
    """[N, C, H, W] with static C, H, W and a map larger than 1 × 1."""
    if shape is None or len(shape) != 4:
        return False
    return all(shape[1:]) and (shape[2], shape[3]) != (1, 1)


def _is_scale_for(scale: list[int | None] | None, x: list[int | None]) -> bool:
    return scale is not None and len(scale) == 4 and scale[1] == x[1] and scale[2:] == [1, 1]


def broadcast_channel_scales(model: onnx.ModelProto) -> int:
    """Rewrites, in place, every ``Mul(x [N,C,H,W], s [N,C,1,1])`` (either order) into
    ``Mul(x, Resize(s, to H × W, nearest))``; returns how many it rewrote."""
    shapes = _static_shapes(model)
    graph = model.graph
    nodes: list[onnx.NodeProto] = []
    rewritten = 0
    for node in graph.node:
        if node.op_type == "Mul" and len(node.input) == 2:
            a, b = (shapes.get(i) for i in node.input)
            if _is_map(b) and _is_scale_for(a, b):  # type: ignore[arg-type]
                node.input[0], node.input[1] = node.input[1], node.input[0]
                a, b = b, a
            if _is_map(a) and _is_scale_for(b, a):  # type: ignore[arg-type]
                h, w = a[2], a[3]  # type: ignore[index]
                scales = f"{node.name or node.output[0]}/broadcast_scales"
                graph.initializer.append(
                    numpy_helper.from_array(np.array([1.0, 1.0, h, w], np.float32), scales)
                )
                wide = f"{node.input[1]}/broadcast"
                nodes.append(
                    helper.make_node(
                        "Resize",
                        [node.input[1], "", scales],
                        [wide],
                        name=f"{node.name or node.output[0]}/broadcast",
                        mode="nearest",
                        coordinate_transformation_mode="asymmetric",
                        nearest_mode="floor",
                    )
                )
                node.input[1] = wide
                rewritten += 1
        nodes.append(node)
    del graph.node[:]
    graph.node.extend(nodes)
    return rewritten


def rewrite_file(path: str | os.PathLike[str]) -> int:
    """Applies :func:`broadcast_channel_scales` to an ONNX file (saved only if something
    changed); returns the count."""
    model = onnx.load(str(path))
    n = broadcast_channel_scales(model)
    if n:
        onnx.checker.check_model(model)
        onnx.save(model, str(path))
    return n
