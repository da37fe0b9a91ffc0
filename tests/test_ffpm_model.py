"""FFPM's equations, causality, streaming form and losses (small models on 32 × 32 frames)."""

from __future__ import annotations

import pytest
import torch

from tactile_gym.ffpm.losses import flow_loss, force_loss, temporal_loss, total_loss
from tactile_gym.ffpm.model import (
    FFPM,
    TemporalAttention,
    build_model,
    causal_mean_matrix,
    frame_differences,
)
from tactile_gym.ffpm.streaming_export import StreamingHead

H = W = 32
# One thread: on a shared 2-core machine torch's spinning worker threads stall badly.
torch.set_num_threads(1)


def _frames(b: int, t: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (b, t, 3, H, W), generator=g, dtype=torch.uint8)


def _calibrated(m: torch.nn.Module) -> torch.nn.Module:
    """Sets BatchNorm running statistics from a few batches, then eval mode.

    With BatchNorm's initial statistics (mean 0, var 1) an untrained MobileNetV3 in eval mode
    all but ignores its input, which would make "this output changed" checks vacuous.
    """
    bns = [b for b in m.modules() if isinstance(b, torch.nn.modules.batchnorm._BatchNorm)]
    for bn in bns:
        bn.reset_running_stats()
        bn.momentum = None  # cumulative average: the exact statistics of the batches below
    m.train()
    with torch.no_grad():
        for s in range(3):
            m(_frames(8, m.config.frames, seed=100 + s))
    for bn in bns:
        bn.momentum = 0.1
    return m.eval()


@pytest.fixture(scope="module")
def ffpm4() -> FFPM:
    torch.manual_seed(0)
    m = build_model("ffpm", 4, H, W)
    m.set_normalisation([0.4, 0.5, 0.6], [0.2, 0.25, 0.3], [0.1, -0.2, -2.0], [0.5, 0.4, 1.5])
    return _calibrated(m)


def test_eq1_frame_differences():
    x = torch.tensor([1.0, 4.0, 2.0, 7.0]).view(1, 4, 1, 1, 1)
    d = frame_differences(x).flatten().tolist()
    assert d == [3.0, 3.0, 2.0, 5.0]  # t = 0 with T > 1 uses |i_2 − i_1|
    assert frame_differences(x[:, :1]).flatten().tolist() == [0.0]  # T = 1
    assert frame_differences(x[:, :2]).flatten().tolist() == [3.0, 3.0]


def test_eq1_in_the_model(ffpm4):
    x = _frames(2, 4)
    with torch.no_grad():
        c, f = ffpm4.features(x)
        assert c.shape == (2, 4, 576) and f.shape == (2, 4, 128)
        assert torch.equal(f[:, 0], f[:, 1])
        # Differences are taken after the uint8 → float cast: |10 − 200| is 190, not a wrapped 66.
        a = torch.full((1, 3, H, W), 10, dtype=torch.uint8)
        b = torch.full((1, 3, H, W), 200, dtype=torch.uint8)
        feat = ffpm4.encoder(torch.stack([b, a], dim=1))[:, 576:]
        ref = ffpm4.encoder.flow(torch.full((1, 3, H, W), 190 / 255.0))
        assert torch.allclose(feat, ref, atol=1e-6)
        assert torch.allclose(ffpm4.encoder(torch.stack([a, b], dim=1))[:, 576:], feat, atol=1e-6)
        # Slot 0 is the current frame: the CNN branch sees it, not slot 1.
        pair = _frames(2, 2, seed=9)
        cnn = ffpm4.encoder.cnn(
            ffpm4.encoder.pixels.normalise(ffpm4.encoder.pixels.unit(pair[:, 0]))
        )
        assert torch.allclose(ffpm4.encoder(pair)[:, :576], cnn, atol=1e-6)
    torch.manual_seed(1)
    m1 = build_model("ffpm", 1, H, W).eval()
    with torch.no_grad():
        _, f1 = m1.features(_frames(2, 1))
        zero = m1.encoder.flow(torch.zeros(1, 3, H, W))
    assert torch.allclose(f1[:, 0], zero.expand(2, -1), atol=1e-6)  # T = 1: Δ_0 = 0


def test_temporal_attention_is_causal():
    torch.manual_seed(2)
    att = TemporalAttention(8, 5)
    f = torch.randn(3, 5, 8)
    out = att(f)
    for k in range(1, 5):
        g = f.clone()
        g[:, k] += 5.0
        out2 = att(g)
        assert torch.allclose(out2[:, :k], out[:, :k], atol=1e-6)
        assert not torch.allclose(out2[:, k], out[:, k], atol=1e-4)
    assert torch.allclose(
        causal_mean_matrix(3) @ torch.tensor([[3.0], [6.0], [0.0]]),
        torch.tensor([[3.0], [4.5], [3.0]]),
    )


@pytest.mark.parametrize("arch", ["ffpm", "cnn", "cnn-gru", "cnn-vit", "efficientvit", "mamba-sea"])
def test_later_frames_do_not_change_earlier_outputs(arch):
    torch.manual_seed(3)
    m = _calibrated(build_model(arch, 4, H, W))
    x = _frames(2, 4, seed=1)
    with torch.no_grad():
        y = m(x)
        assert y.shape == (2, 4, 3) and y.dtype == torch.float32
        for k in (2, 3):
            x2 = x.clone()
            x2[:, k] = 255 - x2[:, k]
            y2 = m(x2)
            assert torch.allclose(y2[:, :k], y[:, :k], atol=1e-6), (
                f"frame {k} changed an earlier output"
            )
            assert (y2[:, k] - y[:, k]).abs().max() > 1e-4
        x2 = x.clone()
        x2[:, 1] = 255 - x2[:, 1]
        y2 = m(x2)
    if arch != "ffpm":
        assert torch.allclose(y2[:, 0], y[:, 0], atol=1e-6)
    if arch == "cnn":
        assert torch.equal(y2[:, 0], y[:, 0]) and torch.equal(y2[:, 2:], y[:, 2:])  # per frame only
    if arch == "ffpm":
        # Eq. 1's t = 0 case: position 0's flow comes from frames 0 and 1, by the paper's design.
        assert (y2[:, 0] - y[:, 0]).abs().max() > 1e-4


def test_mamba_sea_scans_agree_and_its_augmentation_is_training_only():
    """The parallel scan (PyTorch) and the sequential one (what ONNX traces) give the same
    forces; GLSA changes the tokens in training and is the identity in eval."""
    from mambapy.mamba import MambaBlock

    torch.manual_seed(4)
    m = _calibrated(build_model("mamba-sea", 4, H, W))
    blocks = [b for b in m.modules() if isinstance(b, MambaBlock)]
    assert len(blocks) == 2 * m.config.mamba_layers  # a forward and a backward scan per layer
    tokens = torch.randn(2, 4 * m.tokens_per_frame, m.config.mamba_dim)
    with torch.no_grad():
        m.mamba_config.pscan = True
        parallel = m.layers(tokens)
        m.mamba_config.pscan = False
        sequential = m.layers(tokens)
    assert torch.allclose(parallel, sequential, atol=1e-5)

    torch.manual_seed(5)
    tok = torch.randn(4, 16, 8) * torch.arange(1, 5).view(4, 1, 1)
    mix = m.style_mix
    assert torch.equal(mix.eval()(tok), tok)
    mix.train()
    mix.p = 1.0
    mixed = mix(tok)
    assert mixed.shape == tok.shape and not torch.allclose(mixed, tok)


def test_mamba_sea_without_mambapy_names_the_package(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mambapy.mamba", None)  # as if it were not installed
    with pytest.raises(ImportError, match="mambapy"):
        build_model("mamba-sea", 4, H, W)


#: Window lengths and ablations that change the streaming split's shapes (T = 1: no flow).
STREAMING_VARIANTS = [
    (4, {}),
    (3, {"use_extractor": False}),
    (4, {"use_attention": False}),
    (1, {}),
    (2, {"cnn_width": 0.5}),
]


@pytest.mark.parametrize("frames, flags", STREAMING_VARIANTS)
def test_streaming_encoder_head_equals_full_model(frames, flags):
    torch.manual_seed(4)
    m = build_model("ffpm", frames, H, W, **flags)
    # One training step first, so the check also covers refreshed eval-time buffers.
    m.train()
    z, f = m.forward_train(_frames(3, frames, seed=5))
    (z.square().mean() + f.mean()).backward()
    with torch.no_grad():
        for p in m.parameters():
            if p.grad is not None:
                p -= 0.01 * p.grad
    m.eval()
    stream = _frames(2, 8, seed=6)
    with torch.no_grad():
        # Pairs are (current, previous); features of frames 1..7.
        feats = torch.stack([m.encoder(stream[:, [t, t - 1]]) for t in range(1, 8)], dim=1)
        assert feats.shape == (2, 7, m.feature_dim)
        for start in range(1, 8 - frames + 1):
            full = m(stream[:, start : start + frames])
            head = m.head(feats[:, start - 1 : start - 1 + frames])
            assert torch.allclose(head, full, atol=1e-5), (start, (head - full).abs().max())


@pytest.mark.parametrize("frames, flags", STREAMING_VARIANTS)
def test_exported_streaming_head_equals_training_head(frames, flags):
    """The head file's re-parameterisation (weights composed, force scale folded) is the same
    function."""
    torch.manual_seed(7)
    m = build_model("ffpm", frames, H, W, **flags)
    m.set_normalisation([0.2, 0.2, 0.2], [0.25, 0.26, 0.27], [-0.9, -0.1, 3.2], [1.7, 1.5, 2.8])
    m.eval()
    lean = StreamingHead(m)
    feats = torch.randn(3, frames, m.feature_dim)
    with torch.no_grad():
        want, got = m.head(feats), lean(feats)
    assert got.shape == want.shape == (3, frames, 3)
    assert want.abs().max() > 1.0  # the force scaling is exercised
    assert torch.allclose(got, want, atol=1e-5), (got - want).abs().max()


def test_cnn_width_scales_the_cnn_branch():
    half = build_model("ffpm", 4, H, W, cnn_width=0.5)
    full = build_model("ffpm", 4, H, W)
    assert full.encoder.cnn_dim == 576 and half.encoder.cnn_dim == 288
    assert half.feature_dim == 288 + half.encoder.flow_dim
    assert sum(p.numel() for p in half.encoder.cnn.parameters()) < 0.5 * sum(
        p.numel() for p in full.encoder.cnn.parameters()
    )
    assert build_model("cnn-gru", 4, H, W, cnn_width=0.5)(_frames(1, 4)).shape == (1, 4, 3)
    with pytest.raises(ValueError, match="cnn_width"):
        build_model("ffpm", 4, H, W, cnn_width=0.1)


def test_ablation_flags_and_inputs():
    torch.manual_seed(5)
    assert build_model("ffpm", 4, H, W, use_attention=False).head.attention is None
    m = _calibrated(build_model("ffpm", 4, H, W, use_extractor=False))
    x = _frames(1, 4)
    x2 = x.clone()
    x2[:, 0] = 0
    with torch.no_grad():
        _, f = m.features(x)
        _, f2 = m.features(x2)
    assert torch.allclose(
        f[:, 1:], f2[:, 1:], atol=1e-6
    )  # raw frames: no dependence on the previous one
    with pytest.raises(ValueError):
        build_model("cnn", 4, H, W, use_attention=False)
    with pytest.raises(ValueError):
        build_model("ffpm", 4, 16, 16)
    with pytest.raises(TypeError, match="uint8"):
        m(x.float())
    with pytest.raises(ValueError, match="frames must be"):
        m(_frames(1, 3))


def test_output_is_in_newtons(ffpm4):
    x = _frames(2, 4)
    with torch.no_grad():
        z, _ = ffpm4.forward_train(x)
        y = ffpm4(x)
    assert torch.allclose(
        y, z * torch.tensor([0.5, 0.4, 1.5]) + torch.tensor([0.1, -0.2, -2.0]), atol=1e-6
    )


def test_losses_match_hand_computation():
    pred = torch.tensor([[[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    target = torch.zeros(1, 2, 3)
    assert force_loss(pred, target).item() == pytest.approx((1.0 + 4.0) / 2)  # Eq. 9
    assert temporal_loss(pred, target).item() == pytest.approx(1.0)  # Eq. 10: Δŷ = (1, 0, 0)
    flow = torch.tensor([[[3.0, 4.0], [0.0, 0.0]]])
    assert flow_loss(flow).item() == pytest.approx(
        5.0 + 0.1 * 2.5
    )  # Eq. 11: ‖Δ‖ = 5, mean ‖F‖ = 2.5
    total, parts = total_loss(pred, target, flow)
    assert total.item() == pytest.approx(2.5 + 0.001 * 1.0 + 0.005 * 5.25)  # Eq. 12
    assert parts["force"] == pytest.approx(2.5) and parts["flow"] == pytest.approx(5.25)
    # Two samples, three frames: means over A·T and A·(T − 1).
    p2 = torch.tensor(
        [[[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]], [[0.0, 0, 0], [0.0, 2, 0], [0.0, 0, 0]]]
    )
    t2 = torch.zeros(2, 3, 3)
    assert force_loss(p2, t2).item() == pytest.approx((1 + 1 + 1 + 0 + 4 + 0) / 6)
    assert temporal_loss(p2, t2).item() == pytest.approx((0 + 0 + 4 + 4) / 4)
    assert temporal_loss(pred[:, :1], target[:, :1]).item() == 0.0
    assert total_loss(pred, target, None)[1]["flow"] == 0.0


def test_efficientvit_baseline_config_is_checked():
    m = build_model("efficientvit", 1, H, W)
    assert (
        m.cnn.dim == 192 and m.config.efficientvit == "efficientvit_m0"
    )  # timm's EfficientViT-M0 features
    with pytest.raises(ValueError, match="timm EfficientViT"):
        build_model("efficientvit", 1, H, W, efficientvit="resnet18")
    with pytest.raises(ValueError, match="square"):
        build_model("efficientvit", 1, 64, 48)
    with pytest.raises(ValueError, match="ablation flags"):
        build_model("efficientvit", 1, H, W, use_attention=False)
