"""FFPM (paper Fig. 3, Eq. 1–8), its streaming form, and the Table I / Fig. 1c baselines.

Training only: this module imports torch and torchvision.

Input and output of every model
===============================

``forward(frames)`` takes uint8 ``[B, T, 3, H, W]`` exactly as the environment gives them
(RGB, channel-first, oldest frame first, the current frame last) and returns float32
``[B, T, 3]``: one 3-D force per frame, in newtons. Pixel normalisation (÷255, then the
training set's per-channel mean and std) and the force scaling (the network regresses
``(F − offset) / scale`` with offset/scale the training set's per-axis mean/std) are fixed
buffers inside the model, so an exported ONNX graph takes uint8 and returns newtons.
``forward_train`` returns the normalised forces (what the loss sees) and the flow features
(for L_flow, Eq. 11). T is fixed when the model is built.

FFPM, as read here
==================

Per frame t (0-based; the paper's i_1, i_2 are frames 0 and 1):

- CNN branch: MobileNetV3-Small ``features`` (torchvision, ``weights=None``: nothing is
  downloaded) on the normalised frame, global-average-pooled: ``c_t`` ∈ R^576.
- Flow extractor, Eq. 1: Δ_t = |i_t − i_{t−1}| for t > 0; Δ_0 = |i_1 − i_0| when T > 1 (so
  position 0 gets position 1's flow features); Δ_0 = 0 when T = 1. Differences are taken on
  frames scaled to [0, 1] (after the uint8 → float cast: uint8 subtraction would wrap).
  With ``use_extractor=False`` the flow branch sees the normalised frame i_t itself.
- Flow encoder, Eq. 2–4: CBR blocks (3×3 conv stride 2, BatchNorm, ReLU), global average
  pooling to F_flow^t ∈ R^D (D = 128), then the bottleneck D → 2D → D with a sigmoid:
  F_flow_enc^t. These are "the flow features" that L_flow regularises.
- Temporal attention, Eq. 5–6: Softmax(QKᵀ/√D)V over the T flow features, with a *causal*
  mask: frame t attends to frames ≤ t only. At run time the future frames do not exist, so a
  model that looked at them in training would be trained on information it never has when
  deployed. (The one exception is Eq. 1's own t = 0 case: position 0's flow features come from
  frames 0 and 1.) ``use_attention=False`` passes F_flow_enc^t through unchanged.
- Sequence-level features: the paper pools F_attn over time to F_flow^seq and the CNN features
  to F_cnn^seq, yet fuses them into a per-frame F_final^t for a per-frame LSTM. Our reading:
  per-frame features carry the frame, and the pooled vectors are added as context. Pooling is
  a causal running mean, F^seq_t = mean_{s≤t} F_s, so at the last (current) frame it is exactly
  the paper's mean over the whole window, and no frame's estimate depends on later frames.
  Projections (Eq. 7): F_cnn^proj,t = W_c [c_t ‖ F_cnn^seq,t], F_flow^proj,t = W_f
  [F_attn^t ‖ F_flow^seq,t], each to P = 128.
- Gated fusion, Eq. 7: F = F_cnn^proj ‖ F_flow^proj; f(F) = W₂ ReLU(W₁F + b₁) + b₂;
  J = sigmoid(W_g F + b_g); F_final^t = J ⊙ f(F) + (1 − J) ⊙ F.
- Temporal model, Eq. 8: a one-layer LSTM over F_final^t, then the two-layer head
  W₂ ReLU(W₁ s_t + b₁) + b₂ → 3 forces per frame.

Streaming form (FFPM only)
==========================

All per-frame work depends on one frame pair, so ``model.encoder`` maps uint8
``[B, 2, 3, H, W]`` = (current, previous) — slot 0 the current frame i_t, slot 1 the previous
frame i_{t−1}, the order the Rust ``ffpm`` crate feeds (``FRAME_PAIR_ORDER``) — to features
``[B, D]`` (``c_t`` ‖ F_flow_enc^t, D = 576 + 128) and ``model.head`` maps the T latest encoder
outputs ``[B, T, D]`` (oldest
first) to forces ``[B, T, 3]`` in N, with ``head(stack(encoder(pairs))) == model(frames)``.
A stream then runs the expensive encoder once per new frame. The head applies Eq. 1's t = 0
case itself: with T > 1 it replaces position 0's flow features (which came from a pair the
window does not contain) by position 1's; with T = 1 it uses the flow features of a zero
difference image, refreshed whenever the model is put in eval mode.

Baselines
=========

- ``cnn``: MobileNetV3-Small features → MLP per frame, each frame independently (Fig. 1c's
  static single-frame calibration).
- ``cnn-gru``: per-frame CNN features → GRU → MLP.
- ``cnn-vit``: per-frame CNN features → linear projection + learned position embedding →
  a small causal transformer encoder over time (pre-norm, 2 layers, 4 heads) → MLP.
- ``efficientvit``: Table I's EfficientViT, as a single-frame image regressor like ``cnn``
  but with an EfficientViT backbone from timm (random init, ``pretrained=False``: nothing is
  downloaded). Default ``efficientvit_m0`` (MSRA's smallest, 2.2 M parameters), the budget
  choice on a 2-core CPU; the paper's 49.42 MB matches ``efficientvit_m5`` (12.1 M, 48 MB),
  selectable with ``ModelConfig.efficientvit``. The MSRA models fix their attention-bias
  tables to the input size, so they are built for H × W (square frames only).
- ``mamba-sea``: Table I's Mamba-Sea, as read here (its reference code needs the CUDA-only
  ``mamba-ssm`` kernels; this one runs the selective scan of the pure-PyTorch ``mambapy``). Each
  frame is cut into tokens by a small conv stem (two 3×3 stride-2 CBR blocks, then a 4×4
  stride-4 patch embedding: 16 tokens of width 64 per 64 × 64 frame) plus a learned position
  embedding; the T frames' tokens form one frame-major sequence (oldest frame first). Each of
  the 4 layers is a Vision-Mamba-style bidirectional block, x + M_fwd(n) + flip(M_bwd(flip(n)))
  with n = RMSNorm(x), where ``flip`` reverses the tokens *inside* each frame and keeps the
  frames in time order, so both scans are causal in time: frame t's force depends on frames ≤ t
  only. Frame t's tokens are mean-pooled and an MLP gives its force. Mamba-Sea's global-to-local
  sequence augmentation (GLSA) is applied in training only: with probability 1/2 per batch the
  token sequence's per-channel mean and std are mixed with another sample's (λ ~ Beta(0.1,
  0.1)), over the whole sequence (global) and over one random contiguous segment of a quarter
  to a half of it (local). The scan runs in parallel (``pscan``) in PyTorch and sequentially in
  the ONNX export (the tracer cannot follow the parallel scan's in-place updates).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import torch
from torch import Tensor, nn
from torchvision.models import mobilenet_v3_small

ARCHS = ("ffpm", "cnn", "cnn-gru", "cnn-vit", "efficientvit", "mamba-sea")
#: What the streaming encoder's two frame slots hold (the Rust loader's contract).
FRAME_PAIR_ORDER = ("current", "previous")
CNN_DIM = 576  # MobileNetV3-Small's last feature channels


@dataclass
class ModelConfig:
    """Everything needed to rebuild a model (stored in checkpoints and the run's JSON)."""

    arch: str = "ffpm"
    frames: int = 4
    height: int = 64
    width: int = 64
    use_extractor: bool = True
    use_attention: bool = True
    crop_px: int = 0  # pixels trimmed from every border before both branches (the paper's I → I')
    cnn_width: float = (
        1.0  # MobileNetV3-Small's width multiplier (1.0: the paper's; 0.5 halves the channels)
    )
    flow_channels: tuple[int, ...] = (16, 32, 64, 128)
    latent_dim: int = 128  # P: projection size in the fusion
    hidden_dim: int = 128  # LSTM / GRU / transformer width
    vit_layers: int = 2
    vit_heads: int = 4
    efficientvit: str = "efficientvit_m0"  # timm model name for arch="efficientvit"
    mamba_dim: int = 64  # token width of arch="mamba-sea"
    mamba_layers: int = 4
    mamba_state: int = 16  # N, the selective scan's state size per channel
    extra: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        if self.arch not in ARCHS:
            raise ValueError(f"arch={self.arch!r}: must be one of {ARCHS}")
        if not 1 <= self.frames <= 64:
            raise ValueError(f"frames={self.frames}: must be in [1, 64]")
        h, w = self.height - 2 * self.crop_px, self.width - 2 * self.crop_px
        if not 0.25 <= self.cnn_width <= 1.0:
            raise ValueError(f"cnn_width={self.cnn_width}: must be in [0.25, 1.0]")
        if h < 32 or w < 32:
            raise ValueError(
                f"{self.height}x{self.width} with crop_px={self.crop_px} leaves {h}x{w}; at least "
                "32x32 is needed"
            )
        if self.arch != "ffpm" and not (self.use_extractor and self.use_attention):
            raise ValueError(
                f"use_extractor / use_attention are FFPM's ablation flags; arch={self.arch!r} has "
                "neither"
            )
        if self.arch == "efficientvit":
            if not self.efficientvit.startswith("efficientvit_"):
                raise ValueError(
                    f"efficientvit={self.efficientvit!r}: must name a timm EfficientViT "
                    "(efficientvit_m0 ... m5, b0 ...)"
                )
            if self.efficientvit.startswith("efficientvit_m") and h != w:
                raise ValueError(f"{self.efficientvit} needs square frames; got {h}x{w}")
        if self.arch == "cnn-vit" and self.hidden_dim % self.vit_heads:
            raise ValueError(
                f"hidden_dim={self.hidden_dim} must be divisible by vit_heads={self.vit_heads}"
            )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["flow_channels"] = list(self.flow_channels)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        d = dict(d)
        d["flow_channels"] = tuple(d.get("flow_channels", cls.flow_channels))
        return cls(**d)


# ----------------------------------------------------------------------------------------------
# Normalisation buffers


class PixelNorm(nn.Module):
    """uint8 frames → float: border crop, ÷255 (``unit``), then per-channel mean/std
    (``normalise``)."""

    mean: Tensor
    std: Tensor

    def __init__(self, crop_px: int = 0) -> None:
        super().__init__()
        self.crop_px = int(crop_px)
        self.register_buffer("mean", torch.full((3,), 0.5))
        self.register_buffer("std", torch.full((3,), 0.25))

    def unit(self, frames: Tensor) -> Tensor:
        if frames.dtype != torch.uint8:
            raise TypeError(f"frames must be uint8; got {frames.dtype}")
        c = self.crop_px
        if c:
            frames = frames[..., c:-c, c:-c]
        return frames.to(torch.float32) * (1.0 / 255.0)

    def normalise(self, x: Tensor) -> Tensor:
        return (x - self.mean.view(3, 1, 1)) / self.std.view(3, 1, 1)

    @torch.no_grad()
    def set(self, mean: Any, std: Any) -> None:
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32).clamp_min(1e-3))


class ForceScale(nn.Module):
    """Normalised force ↔ newtons: F = z · scale + offset (training-set mean/std per axis)."""

    offset: Tensor
    scale: Tensor

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("offset", torch.zeros(3))
        self.register_buffer("scale", torch.ones(3))

    def to_newtons(self, z: Tensor) -> Tensor:
        return z * self.scale + self.offset

    def normalise(self, force_n: Tensor) -> Tensor:
        return (force_n - self.offset) / self.scale

    @torch.no_grad()
    def set(self, offset: Any, scale: Any) -> None:
        self.offset.copy_(torch.as_tensor(offset, dtype=torch.float32))
        self.scale.copy_(torch.as_tensor(scale, dtype=torch.float32).clamp_min(1e-3))


# ----------------------------------------------------------------------------------------------
# Building blocks


def frame_differences(x: Tensor) -> Tensor:
    """Eq. 1 on float frames [B, T, C, H, W]: Δ_t = |x_t − x_{t−1}|, Δ_0 = Δ_1 (T > 1), 0 (T =
    1)."""
    if x.shape[1] == 1:
        return torch.zeros_like(x)
    d = (x[:, 1:] - x[:, :-1]).abs()
    return torch.cat([d[:, :1], d], dim=1)


def causal_mean_matrix(frames: int) -> Tensor:
    """[T, T] with row t = 1/(t+1) on columns ≤ t: ``M @ X`` is the running mean over time."""
    m = torch.tril(torch.ones(frames, frames))
    return m / m.sum(dim=1, keepdim=True)


def causal_mask(frames: int) -> Tensor:
    """[T, T] bool, True where attention is forbidden (column s > row t)."""
    return torch.triu(torch.ones(frames, frames, dtype=torch.bool), diagonal=1)


class CnnBranch(nn.Module):
    """MobileNetV3-Small features (random init), global average pooled: [N, 3, H, W] → [N, dim]
    (dim = 576 at width 1; the width multiplier scales every layer's channels)."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        self.features = mobilenet_v3_small(weights=None, width_mult=width).features
        self.dim = CNN_DIM if width == 1.0 else int(self.features[-1].out_channels)

    def forward(self, x: Tensor) -> Tensor:
        return self.features(x).mean(dim=(-2, -1))


class EfficientVitBranch(nn.Module):
    """A timm EfficientViT (random init), pooled features: [N, 3, H, W] → [N, dim]."""

    def __init__(self, variant: str, size: int) -> None:
        super().__init__()
        import timm  # training-only dependency, like torchvision

        kw: dict[str, Any] = {"img_size": size} if variant.startswith("efficientvit_m") else {}
        self.net = timm.create_model(variant, pretrained=False, num_classes=0, **kw)
        self.dim = int(self.net.num_features)  # type: ignore[arg-type]

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class FlowEncoder(nn.Module):
    """CBR blocks + GAP (Eq. 2–3) + bottleneck D → 2D → D with sigmoid (Eq. 4): [N, 3, H, W] → [N,
    D]."""

    def __init__(self, channels: tuple[int, ...] = (16, 32, 64, 128)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for c in channels:
            layers += [
                nn.Conv2d(c_in, c, 3, stride=2, padding=1, bias=False),
                nn.BatchNorm2d(c),
                nn.ReLU(inplace=True),
            ]
            c_in = c
        self.cbr = nn.Sequential(*layers)
        self.dim = c_in
        self.bottleneck = nn.Sequential(
            nn.Linear(c_in, 2 * c_in),
            nn.ReLU(inplace=True),
            nn.Linear(2 * c_in, c_in),
            nn.Sigmoid(),
        )

    def forward(self, x: Tensor) -> Tensor:
        z = self.cbr(x).mean(dim=(-2, -1))  # Eq. 2–3: F_flow^t
        return self.bottleneck(z)  # Eq. 4: F_flow_enc^t


class TemporalAttention(nn.Module):
    """Eq. 5–6 with a causal mask: [B, T, D] → [B, T, D]; frame t sees frames ≤ t only."""

    mask: Tensor

    def __init__(self, dim: int, frames: int) -> None:
        super().__init__()
        self.q = nn.Linear(dim, dim, bias=False)
        self.k = nn.Linear(dim, dim, bias=False)
        self.v = nn.Linear(dim, dim, bias=False)
        self.scale = 1.0 / math.sqrt(dim)
        self.register_buffer("mask", causal_mask(frames), persistent=False)

    def forward(self, f: Tensor) -> Tensor:
        scores = torch.matmul(self.q(f), self.k(f).transpose(-2, -1)) * self.scale
        scores = scores.masked_fill(self.mask, float("-inf"))
        return torch.matmul(torch.softmax(scores, dim=-1), self.v(f))


class GatedFusion(nn.Module):
    """Eq. 7: F_final = J ⊙ f(F) + (1 − J) ⊙ F with f a 2-layer MLP and J = sigmoid(W_g F + b_g)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
        self.gate = nn.Linear(dim, dim)

    def forward(self, f: Tensor) -> Tensor:
        j = torch.sigmoid(self.gate(f))
        return j * self.mlp(f) + (1.0 - j) * f


def _mlp_head(dim: int) -> nn.Sequential:
    """Eq. 8's two-layer output: dim → dim/2 → 3."""
    return nn.Sequential(nn.Linear(dim, dim // 2), nn.ReLU(inplace=True), nn.Linear(dim // 2, 3))


# ----------------------------------------------------------------------------------------------
# Models


class ForceModel(nn.Module):
    """The torch models' common interface: ``forward`` (uint8 frames → N) and ``forward_train``
    (normalised). Not the env's estimator protocol (``tactile_gym.estimators``)."""

    config: ModelConfig

    @property
    def pixel_norm(self) -> PixelNorm:
        raise NotImplementedError

    @property
    def force_norm(self) -> ForceScale:
        raise NotImplementedError

    def set_normalisation(
        self, pixel_mean: Any, pixel_std: Any, force_offset: Any, force_scale: Any
    ) -> None:
        self.pixel_norm.set(pixel_mean, pixel_std)
        self.force_norm.set(force_offset, force_scale)

    def _check(self, frames: Tensor) -> None:
        c = self.config
        if (
            frames.dim() != 5
            or frames.shape[1] != c.frames
            or frames.shape[2] != 3
            or frames.shape[3] != c.height
            or frames.shape[4] != c.width
        ):
            raise ValueError(
                f"frames must be uint8 [B, {c.frames}, 3, {c.height}, {c.width}]; got "
                f"{tuple(frames.shape)}"
            )

    def forward_train(self, frames: Tensor) -> tuple[Tensor, Tensor | None]:
        raise NotImplementedError

    def forward(self, frames: Tensor) -> Tensor:
        return self.force_norm.to_newtons(self.forward_train(frames)[0])


class FfpmEncoder(nn.Module):
    """Streaming encoder: uint8 (current, previous) [B, 2, 3, H, W] → [B, 576 + D_flow]."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.use_extractor = cfg.use_extractor
        self.pixels = PixelNorm(cfg.crop_px)
        self.cnn = CnnBranch(cfg.cnn_width)
        self.flow = FlowEncoder(cfg.flow_channels)
        self.cnn_dim = self.cnn.dim
        self.flow_dim = self.flow.dim
        self.dim = self.cnn_dim + self.flow_dim

    def forward(self, frame_pair: Tensor) -> Tensor:
        if frame_pair.dim() != 5 or frame_pair.shape[1] != 2:
            raise ValueError(
                f"frame_pair must be uint8 [B, 2, 3, H, W]; got {tuple(frame_pair.shape)}"
            )
        x = self.pixels.unit(frame_pair)
        cur, prev = x[:, 0], x[:, 1]  # FRAME_PAIR_ORDER
        cur_n = self.pixels.normalise(cur)
        c = self.cnn(cur_n)
        f = self.flow((cur - prev).abs() if self.use_extractor else cur_n)
        return torch.cat([c, f], dim=-1)


class FfpmHead(nn.Module):
    """Streaming head: the T latest encoder outputs [B, T, D] (oldest first) → forces [B, T, 3] in
    N."""

    seq_mean: Tensor
    zero_flow: Tensor

    def __init__(self, cfg: ModelConfig, cnn_dim: int, flow_dim: int) -> None:
        super().__init__()
        self.frames = cfg.frames
        self.use_extractor = cfg.use_extractor
        self.cnn_dim, self.flow_dim = cnn_dim, flow_dim
        self.attention = TemporalAttention(flow_dim, cfg.frames) if cfg.use_attention else None
        self.register_buffer("seq_mean", causal_mean_matrix(cfg.frames), persistent=False)
        p = cfg.latent_dim
        self.proj_cnn = nn.Linear(2 * cnn_dim, p)
        self.proj_flow = nn.Linear(2 * flow_dim, p)
        self.fusion = GatedFusion(2 * p)
        self.lstm = nn.LSTM(2 * p, cfg.hidden_dim, batch_first=True)
        self.out = _mlp_head(cfg.hidden_dim)
        self.force = ForceScale()
        # Flow features of a zero difference image (Eq. 1, T = 1), set by FFPM.train(False).
        self.register_buffer("zero_flow", torch.zeros(flow_dim), persistent=False)

    def core(self, c: Tensor, f: Tensor) -> Tensor:
        """Per-frame CNN features c [B, T, 576] and flow features f [B, T, D] → normalised
        forces."""
        a = self.attention(f) if self.attention is not None else f
        c_seq = torch.matmul(self.seq_mean, c)  # causal running means (F_cnn^seq, F_flow^seq)
        a_seq = torch.matmul(self.seq_mean, a)
        cp = self.proj_cnn(torch.cat([c, c_seq], dim=-1))
        fp = self.proj_flow(torch.cat([a, a_seq], dim=-1))
        s, _ = self.lstm(self.fusion(torch.cat([cp, fp], dim=-1)))
        return self.out(s)

    def forward(self, features: Tensor) -> Tensor:
        if (
            features.dim() != 3
            or features.shape[1] != self.frames
            or features.shape[2] != self.cnn_dim + self.flow_dim
        ):
            raise ValueError(
                f"features must be [B, {self.frames}, {self.cnn_dim + self.flow_dim}]; got "
                f"{tuple(features.shape)}"
            )
        c, f = features[..., : self.cnn_dim], features[..., self.cnn_dim :]
        if self.use_extractor:
            if self.frames > 1:
                f = torch.cat([f[:, 1:2], f[:, 1:]], dim=1)  # Eq. 1, t = 0 and T > 1
            else:
                f = self.zero_flow.expand_as(f)  # Eq. 1, t = 0 and T = 1
        return self.force.to_newtons(self.core(c, f))


class FFPM(ForceModel):
    """The Frame-stack Force Prediction Method: ``head(encoder pairs)`` with Eq. 1 at t = 0."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.config = cfg
        self.encoder = FfpmEncoder(cfg)
        self.head = FfpmHead(cfg, self.encoder.cnn_dim, self.encoder.flow_dim)

    @property
    def pixel_norm(self) -> PixelNorm:
        return self.encoder.pixels

    @property
    def force_norm(self) -> ForceScale:
        return self.head.force

    @property
    def feature_dim(self) -> int:
        return self.encoder.dim

    def features(self, frames: Tensor) -> tuple[Tensor, Tensor]:
        """Per-frame CNN features [B, T, 576] and flow features F_flow_enc [B, T, D] (Eq. 1–4)."""
        self._check(frames)
        enc = self.encoder
        b, t = frames.shape[0], frames.shape[1]
        x = enc.pixels.unit(frames)
        xn = enc.pixels.normalise(x)
        c = enc.cnn(xn.flatten(0, 1)).view(b, t, -1)
        if not enc.use_extractor:
            f = enc.flow(xn.flatten(0, 1)).view(b, t, -1)
        elif t > 1:
            d = (x[:, 1:] - x[:, :-1]).abs()
            f = enc.flow(d.flatten(0, 1)).view(b, t - 1, -1)
            f = torch.cat([f[:, :1], f], dim=1)  # Eq. 1: Δ_0 = Δ_1
        else:
            f = enc.flow(torch.zeros_like(x).flatten(0, 1)).view(b, 1, -1)
        return c, f

    def forward_train(self, frames: Tensor) -> tuple[Tensor, Tensor | None]:
        c, f = self.features(frames)
        return self.head.core(c, f), f

    def train(self, mode: bool = True) -> FFPM:
        super().train(mode)
        if not mode:
            self.refresh_zero_flow()
        return self

    @torch.no_grad()
    def refresh_zero_flow(self) -> None:
        """Recomputes the head's T = 1 flow features (flow encoder of a zero image)."""
        cfg, enc = self.config, self.encoder
        was = enc.flow.training
        enc.flow.eval()
        h, w = cfg.height - 2 * cfg.crop_px, cfg.width - 2 * cfg.crop_px
        z = torch.zeros(1, 3, h, w, device=self.head.zero_flow.device)
        self.head.zero_flow.copy_(enc.flow(z)[0])
        enc.flow.train(was)


class _OneBodyModel(ForceModel):
    """A model with one body (no streaming split): its normalisation buffers are its own."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.config = cfg
        self.pixels = PixelNorm(cfg.crop_px)
        self.force = ForceScale()

    @property
    def pixel_norm(self) -> PixelNorm:
        return self.pixels

    @property
    def force_norm(self) -> ForceScale:
        return self.force


class CnnBaseline(_OneBodyModel):
    """``cnn`` (and ``efficientvit``): one frame → one force, each frame independently (static
    calibration)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        self.cnn: CnnBranch | EfficientVitBranch = (
            EfficientVitBranch(cfg.efficientvit, cfg.height - 2 * cfg.crop_px)
            if cfg.arch == "efficientvit"
            else CnnBranch(cfg.cnn_width)
        )
        self.out = nn.Sequential(
            nn.Linear(self.cnn.dim, cfg.hidden_dim),
            nn.ReLU(inplace=True),
            _mlp_head(cfg.hidden_dim),
        )

    def cnn_features(self, frames: Tensor) -> Tensor:
        self._check(frames)
        b, t = frames.shape[0], frames.shape[1]
        x = self.pixels.normalise(self.pixels.unit(frames))
        return self.cnn(x.flatten(0, 1)).view(b, t, -1)

    def forward_train(self, frames: Tensor) -> tuple[Tensor, Tensor | None]:
        return self.out(self.cnn_features(frames)), None


class CnnGru(CnnBaseline):
    """``cnn-gru``: per-frame CNN features → GRU → MLP per frame."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        self.gru = nn.GRU(self.cnn.dim, cfg.hidden_dim, batch_first=True)
        self.out = _mlp_head(cfg.hidden_dim)

    def forward_train(self, frames: Tensor) -> tuple[Tensor, Tensor | None]:
        s, _ = self.gru(self.cnn_features(frames))
        return self.out(s), None


class _CausalBlock(nn.Module):
    """Pre-norm transformer block with causal multi-head self-attention over time."""

    mask: Tensor

    def __init__(self, dim: int, heads: int, frames: int) -> None:
        super().__init__()
        self.heads = heads
        self.norm1 = nn.LayerNorm(dim)
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, 2 * dim), nn.GELU(), nn.Linear(2 * dim, dim))
        self.register_buffer("mask", causal_mask(frames), persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        b, t, d = x.shape
        h = self.heads
        q, k, v = self.qkv(self.norm1(x)).view(b, t, 3, h, d // h).permute(2, 0, 3, 1, 4)
        scores = torch.matmul(q, k.transpose(-2, -1)) * (1.0 / math.sqrt(d // h))
        att = torch.softmax(scores.masked_fill(self.mask, float("-inf")), dim=-1)
        y = torch.matmul(att, v).transpose(1, 2).reshape(b, t, d)
        x = x + self.proj(y)
        return x + self.mlp(self.norm2(x))


class CnnVit(CnnBaseline):
    """``cnn-vit``: per-frame CNN features → causal transformer over time → MLP per frame."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        d = cfg.hidden_dim
        self.embed = nn.Linear(self.cnn.dim, d)
        self.position = nn.Parameter(torch.zeros(cfg.frames, d))
        nn.init.normal_(self.position, std=0.02)
        self.blocks = nn.Sequential(
            *[_CausalBlock(d, cfg.vit_heads, cfg.frames) for _ in range(cfg.vit_layers)]
        )
        self.norm = nn.LayerNorm(d)
        self.out = _mlp_head(d)

    def forward_train(self, frames: Tensor) -> tuple[Tensor, Tensor | None]:
        x = self.embed(self.cnn_features(frames)) + self.position
        return self.out(self.norm(self.blocks(x))), None


class _StyleMix(nn.Module):
    """Mamba-Sea's global-to-local sequence augmentation, as read here: in training, with
    probability ``p`` per batch, the per-channel mean and std of the token sequence [B, L, D]
    are mixed with another sample's, over the whole sequence and over one random segment.
    The identity in eval."""

    def __init__(self, p: float = 0.5, alpha: float = 0.1) -> None:
        super().__init__()
        self.p = p
        self.beta = torch.distributions.Beta(alpha, alpha)

    def _mix(self, x: Tensor) -> Tensor:
        b = x.shape[0]
        mu = x.mean(dim=1, keepdim=True)
        sigma = (x.var(dim=1, keepdim=True) + 1e-6).sqrt()
        lam = self.beta.sample((b, 1, 1)).to(x)
        perm = torch.randperm(b, device=x.device)
        mu_mix = lam * mu + (1 - lam) * mu[perm]
        sigma_mix = lam * sigma + (1 - lam) * sigma[perm]
        return (x - mu) / sigma * sigma_mix.detach() + mu_mix.detach()

    def forward(self, x: Tensor) -> Tensor:
        if not self.training or x.shape[0] < 2 or torch.rand(()) >= self.p:
            return x
        x = self._mix(x)  # global
        n = x.shape[1]
        length = int(torch.randint(max(2, n // 4), max(3, n // 2 + 1), ()))
        start = int(torch.randint(0, n - length + 1, ()))
        local = self._mix(x[:, start : start + length])
        return torch.cat([x[:, :start], local, x[:, start + length :]], dim=1)


class _BidirectionalMambaLayer(nn.Module):
    """x + M_fwd(n) + flip(M_bwd(flip(n))), n = RMSNorm(x); ``flip`` reverses the tokens inside
    each frame only, so both scans stay causal in time."""

    def __init__(self, mamba_config: Any, frames: int) -> None:
        super().__init__()
        from mambapy.mamba import MambaBlock, RMSNorm  # training-only dependency

        self.frames = frames
        self.norm = RMSNorm(mamba_config.d_model, mamba_config.rms_norm_eps)
        self.forward_scan = MambaBlock(mamba_config)
        self.backward_scan = MambaBlock(mamba_config)

    def _flip_in_frames(self, x: Tensor) -> Tensor:
        b, n, d = x.shape
        return x.view(b, self.frames, n // self.frames, d).flip(2).reshape(b, n, d)

    def forward(self, x: Tensor) -> Tensor:
        n = self.norm(x)
        back = self._flip_in_frames(self.backward_scan(self._flip_in_frames(n)))
        return x + self.forward_scan(n) + back


class MambaSea(_OneBodyModel):
    """``mamba-sea``: conv-stem tokens of every frame → bidirectional (in space) causal (in time)
    Mamba layers → per-frame mean pool → MLP (the module docstring says how it reads the paper)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        try:
            from mambapy.mamba import MambaConfig  # training-only dependency
        except ImportError as exc:
            raise ImportError(
                "arch='mamba-sea' needs the mambapy package (its CPU selective scan): "
                "pip install 'tactile_gym[train]'"
            ) from exc

        d = cfg.mamba_dim
        self.stem = nn.Sequential(
            nn.Conv2d(3, 24, 3, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(24),
            nn.ReLU(inplace=True),
            nn.Conv2d(24, 48, 3, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(48),
            nn.ReLU(inplace=True),
            nn.Conv2d(48, d, 4, stride=4),
        )
        h, w = cfg.height - 2 * cfg.crop_px, cfg.width - 2 * cfg.crop_px
        self.tokens_per_frame = math.ceil(h / 16) * math.ceil(w / 16)
        self.position = nn.Parameter(torch.zeros(self.tokens_per_frame, d))
        nn.init.normal_(self.position, std=0.02)
        self.style_mix = _StyleMix()
        # One MambaConfig shared by every block: ``forward_train`` sets its scan mode for all.
        self.mamba_config = MambaConfig(
            d_model=d, n_layers=cfg.mamba_layers, d_state=cfg.mamba_state, pscan=True
        )
        self.layers = nn.Sequential(
            *[
                _BidirectionalMambaLayer(self.mamba_config, cfg.frames)
                for _ in range(cfg.mamba_layers)
            ]
        )
        self.norm = nn.LayerNorm(d)
        self.out = _mlp_head(d)

    def forward_train(self, frames: Tensor) -> tuple[Tensor, Tensor | None]:
        self._check(frames)
        # The parallel scan everywhere but under the ONNX exporter's tracer, which gets the
        # sequential one (plain ops; the same numbers to float rounding).
        self.mamba_config.pscan = not torch.jit.is_tracing()
        b, t = frames.shape[0], frames.shape[1]
        x = self.pixels.normalise(self.pixels.unit(frames))
        tok = self.stem(x.flatten(0, 1)).flatten(2).transpose(1, 2) + self.position  # [BT, L, d]
        seq = self.style_mix(tok.reshape(b, t * self.tokens_per_frame, -1))
        y = self.norm(self.layers(seq)).view(b, t, self.tokens_per_frame, -1).mean(dim=2)
        return self.out(y), None


def build_model(
    arch: str = "ffpm", frames: int = 4, height: int = 64, width: int = 64, **flags: Any
) -> ForceModel:
    """Builds ``arch`` ∈ :data:`ARCHS` for T = ``frames`` and H × W frames.

    ``flags`` are further :class:`ModelConfig` fields (``use_extractor``, ``use_attention``,
    ``crop_px``, ``hidden_dim``, ...). The ablation flags apply to ``ffpm`` only.
    """
    cfg = ModelConfig(arch=arch, frames=frames, height=height, width=width, **flags)
    return build_from_config(cfg)


def build_from_config(cfg: ModelConfig) -> ForceModel:
    cfg.validate()
    cls = {
        "ffpm": FFPM,
        "cnn": CnnBaseline,
        "cnn-gru": CnnGru,
        "cnn-vit": CnnVit,
        "efficientvit": CnnBaseline,
        "mamba-sea": MambaSea,
    }[cfg.arch]
    return cls(cfg)


def load_checkpoint(path: Any) -> ForceModel:
    """The model a ``train-ffpm`` checkpoint (``NAME.pt``: config + weights) holds, in eval mode.

    Read with ``weights_only=True``: a checkpoint runs no code. A file that is not one (missing,
    random bytes, another model's weights) is a ModelError naming it."""
    from tactile_gym.errors import ModelError

    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError as exc:
        raise ModelError(f"checkpoint {path}: no such file") from exc
    except Exception as exc:  # UnpicklingError, RuntimeError, EOFError ...: all "not a checkpoint"
        raise ModelError(f"checkpoint {path}: not a train-ffpm checkpoint ({exc})") from exc
    if not isinstance(ckpt, dict) or not {"model_config", "state_dict"} <= set(ckpt):
        raise ModelError(f"checkpoint {path}: has no model_config and state_dict")
    try:
        model = build_from_config(ModelConfig.from_dict(ckpt["model_config"]))
        model.load_state_dict(ckpt["state_dict"])
    except (TypeError, ValueError, KeyError, RuntimeError) as exc:
        raise ModelError(f"checkpoint {path}: its weights do not fit its model ({exc})") from exc
    return model.eval()


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
