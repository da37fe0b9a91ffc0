"""The multi-task loss of Eq. 9–12 (training only: imports torch).

Shapes: ``pred``, ``target`` [A, T, 3] (A samples, T frames); ``flow`` [A, T, D]. The trainer
passes forces in the model's normalised units (``ForceScale``), so the three axes weigh alike.

- Eq. 9  ``force_loss``    = 1/(A·T) Σ_{i,t} ‖ŷ_t − y_t‖²            (squared L2 over the axes)
- Eq. 10 ``temporal_loss`` = 1/(A·(T−1)) Σ_{i,t≥1} ‖Δŷ_t − Δy_t‖²,  Δy_t = y_t − y_{t−1}
- Eq. 11 ``flow_loss``     = 1/(A·(T−1)) Σ_{i,t≥1} ‖F_t − F_{t−1}‖ + λ/(A·T) Σ_{i,t} ‖F_t‖
                             (plain L2 norms, λ = 0.1)
- Eq. 12 ``total_loss``    = L_force + η·L_temporal + θ·L_flow, η = 0.001, θ = 0.005

With T = 1 the difference terms are empty and count as 0. Models without a flow branch pass
``flow=None`` and L_flow is 0.
"""

from __future__ import annotations

import torch
from torch import Tensor

LAMBDA_SPARSITY = 0.1
ETA_TEMPORAL = 0.001
THETA_FLOW = 0.005


def force_loss(pred: Tensor, target: Tensor) -> Tensor:
    """Eq. 9: mean over samples and frames of the squared L2 error."""
    return (pred - target).pow(2).sum(dim=-1).mean()


def temporal_loss(pred: Tensor, target: Tensor) -> Tensor:
    """Eq. 10: mean squared L2 error of the frame-to-frame changes."""
    if pred.shape[1] < 2:
        return pred.new_zeros(())
    d = (pred[:, 1:] - pred[:, :-1]) - (target[:, 1:] - target[:, :-1])
    return d.pow(2).sum(dim=-1).mean()


def flow_loss(flow: Tensor, lam: float = LAMBDA_SPARSITY) -> Tensor:
    """Eq. 11: smoothness (mean L2 norm of the changes) + λ · sparsity (mean L2 norm)."""
    sparsity = torch.linalg.vector_norm(flow, dim=-1).mean()
    if flow.shape[1] < 2:
        return lam * sparsity
    smooth = torch.linalg.vector_norm(flow[:, 1:] - flow[:, :-1], dim=-1).mean()
    return smooth + lam * sparsity


def total_loss(
    pred: Tensor,
    target: Tensor,
    flow: Tensor | None = None,
    eta: float = ETA_TEMPORAL,
    theta: float = THETA_FLOW,
    lam: float = LAMBDA_SPARSITY,
) -> tuple[Tensor, dict[str, float]]:
    """Eq. 12. Returns the loss and its parts (as floats, for logging)."""
    lf = force_loss(pred, target)
    lt = temporal_loss(pred, target)
    lfl = flow_loss(flow, lam) if flow is not None else pred.new_zeros(())
    total = lf + eta * lt + theta * lfl
    return total, {
        "force": float(lf.detach()),
        "temporal": float(lt.detach()),
        "flow": float(lfl.detach()),
        "total": float(total.detach()),
    }
