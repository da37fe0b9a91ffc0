"""The exported streaming head of a trained FFPM: the same forces in fewer, fused kernels.

Training only (imports torch). ``model.head`` (see ``model.py``) is written for training;
the ``NAME.head.onnx`` file is exported from :class:`StreamingHead`, an exact
re-parameterisation of it with the same input (the encoder's per-frame features
``[B, T, D]``, ``c_t ‖ F_flow_enc^t``) and output (forces ``[B, T, 3]`` in N). At T = 4 the
head runs once per camera frame, so its per-kernel overheads matter as much as its FLOPs:
ONNX Runtime runs 48 kernels for the training graph's export and 32 for this one, which saves
about 0.02 ms per streaming frame on one core (``scripts/ffpm_bench.py`` measures both heads
side by side, docs/results/ffpm_bench.md). What changes:

- The projections are merged with what precedes them: ``proj_cnn(c_t ‖ mean_{s≤t} c_s)`` =
  ``W_a c_t + M (W_b c_t) + b`` with M the causal running-mean matrix, so one matmul gives
  ``[W_a c, W_b c]``. Eq. 5–6's query, key and value are linear in F_flow_enc^t and
  ``proj_flow(A ‖ M A) = P V W_cᵀ + M P V W_dᵀ + b`` with P = softmax(QKᵀ/√D + causal mask),
  so one matmul gives ``[Q/√D, K, V W_cᵀ, V W_dᵀ]`` (weights composed in float64).
- The layers after the projections run on time-major 2-D rows, so that ONNX Runtime fuses
  each linear layer and its activation into one Gemm, and the LSTM's all-zero initial state
  is left implicit (ONNX's default) instead of being built from the batch size at run time.
- The force scaling (z · scale + offset) is folded into the last linear layer.

Eq. 1's t = 0 case is unchanged: slot 0's flow features are replaced by slot 1's (T > 1) or
by the flow features of a zero difference image (T = 1) before anything else.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .model import FFPM, causal_mean_matrix


def _linear(weight: Tensor, bias: Tensor | None = None) -> nn.Linear:
    """An ``nn.Linear`` holding the given float64-composed weights, rounded once to float32."""
    lin = nn.Linear(weight.shape[1], weight.shape[0], bias=bias is not None)
    with torch.no_grad():
        lin.weight.copy_(weight.to(torch.float32))
        if bias is not None:
            assert lin.bias is not None
            lin.bias.copy_(bias.to(torch.float32))
    return lin


def _weights(layer: nn.Module) -> tuple[Tensor, Tensor]:
    """A trained ``nn.Linear``'s weight and bias, detached, in float64."""
    assert isinstance(layer, nn.Linear) and layer.bias is not None
    return layer.weight.detach().double(), layer.bias.detach().double()


def _branch_linears(model: FFPM) -> tuple[nn.Linear, nn.Linear]:
    """The per-frame linear maps of the CNN features and of the flow features (no biases)."""
    head, cd, fd = model.head, model.encoder.cnn_dim, model.encoder.flow_dim
    wc = head.proj_cnn.weight.detach().double()  # [P, 2 cd]: (c_t, running mean of c)
    wf = head.proj_flow.weight.detach().double()  # [P, 2 fd]: (A_t, running mean of A)
    att = head.attention
    if att is not None:
        wv = att.v.weight.detach().double()
        rows = [
            att.q.weight.detach().double() * att.scale,
            att.k.weight.detach().double(),
            wf[:, :fd] @ wv,
            wf[:, fd:] @ wv,
        ]
    else:
        rows = [wf[:, :fd], wf[:, fd:]]
    return _linear(torch.cat([wc[:, :cd], wc[:, cd:]], dim=0)), _linear(torch.cat(rows, dim=0))


class StreamingHead(nn.Module):
    """The encoder's T latest features [B, T, D] (oldest first) → forces [B, T, 3] in N."""

    seq_mean: Tensor
    attn_mask: Tensor
    slot_index: Tensor
    zero_flow: Tensor

    def __init__(self, model: FFPM) -> None:
        super().__init__()
        cfg, head = model.config, model.head
        p = cfg.latent_dim
        self.frames, self.latent, self.hidden = cfg.frames, p, cfg.hidden_dim
        self.use_extractor, self.use_attention = cfg.use_extractor, head.attention is not None
        self.cnn_dim = model.encoder.cnn_dim
        self.flow_dim = model.encoder.flow_dim
        self.cnn_linear, self.flow_linear = _branch_linears(model)
        self.register_buffer("seq_mean", causal_mean_matrix(cfg.frames), persistent=False)
        mask = torch.zeros(cfg.frames, cfg.frames)
        self.register_buffer(
            "attn_mask",
            mask.masked_fill(torch.triu(torch.ones_like(mask, dtype=torch.bool), 1), float("-inf")),
            persistent=False,
        )
        idx = [1] + list(range(1, cfg.frames)) if cfg.frames > 1 else [0]
        self.register_buffer("slot_index", torch.tensor(idx, dtype=torch.long), persistent=False)
        # Eq. 1 with T = 1: the flow features of a zero difference image.
        self.register_buffer("zero_flow", head.zero_flow.detach().clone(), persistent=False)
        bias = torch.cat([head.proj_cnn.bias.detach(), head.proj_flow.bias.detach()]).double()
        self.proj_bias = nn.Parameter(bias.float(), requires_grad=False)
        fus = head.fusion
        self.gate = _linear(*_weights(fus.gate))
        self.mlp_in = _linear(*_weights(fus.mlp[0]))
        self.mlp_out = _linear(*_weights(fus.mlp[2]))
        self.lstm = nn.LSTM(2 * p, cfg.hidden_dim)  # time-major: ONNX's LSTM layout
        self.lstm.load_state_dict(head.lstm.state_dict())
        scale = head.force.scale.detach().double()
        offset = head.force.offset.detach().double()
        self.out_in = _linear(*_weights(head.out[0]))
        weight, bias = _weights(head.out[2])
        self.out_force = _linear(weight * scale[:, None], bias * scale + offset)
        self.eval()

    def forward(self, features: Tensor) -> Tensor:
        t, p = self.frames, self.latent
        c, f = features.split([self.cnn_dim, self.flow_dim], dim=-1)
        if self.use_extractor:
            f = f.index_select(1, self.slot_index) if t > 1 else self.zero_flow.expand_as(f)
        uw, flow = self.cnn_linear(c), self.flow_linear(f)
        if self.use_attention:
            q, k, vcd = flow.split([p, p, 2 * p], dim=-1)
            weights = torch.softmax(torch.matmul(q, k.transpose(-2, -1)) + self.attn_mask, dim=-1)
            flow_cd = torch.matmul(weights, vcd)
        else:
            flow_cd = flow
        u, w = uw.split([p, p], dim=-1)
        fc, fd = flow_cd.split([p, p], dim=-1)
        # (projected c_t ‖ projected A_t) + running means of the second halves + biases:
        # Eq. 7's input.
        x = (
            torch.cat([u, fc], dim=-1)
            + torch.matmul(self.seq_mean, torch.cat([w, fd], dim=-1))
            + self.proj_bias
        )
        x = x.transpose(0, 1).reshape(
            -1, 2 * p
        )  # time-major rows for the LSTM; -1: no shape arithmetic in the graph
        j = torch.sigmoid(self.gate(x))
        x = j * (self.mlp_out(torch.relu(self.mlp_in(x))) - x) + x
        s, _ = self.lstm(x.view(t, -1, 2 * p))
        force = self.out_force(torch.relu(self.out_in(s.reshape(-1, self.hidden))))
        return force.view(t, -1, 3).transpose(0, 1)
