"""ONNX export of an RLlib (new API stack, torch) policy's deterministic actor, in the same
form as the SB3 export (``tactile_gym.rl.export``): input ``"obs"`` float32 [batch, obs_dim],
output ``"action"`` float32 [batch, act_dim] in [-1, 1].

The action is the mean of RLlib's action distribution: PPO's diagonal Gaussian takes its first
``act_dim`` inputs, clipped to the action space Box(-1, 1) (as the env runner clips it); SAC's
squashed Gaussian takes their tanh. Where the runs filtered the observation (RLlib's
``MeanStdFilter`` or the project's batched subclass, ``rllib_filter.BatchedMeanStdFilter``, for
an entry with ``normalize: {norm_obs: True}``) its statistics are folded in, so the actor reads
the raw observation:
``clip((obs - mean) / (std + 1e-6), -clip, clip)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from tactile_gym.fileio import atomic_path
from tactile_gym.rl.export import ATOL, ExportParityError, onnx_actions, write_actor_onnx

__all__ = ["ObsFilter", "RllibActor", "export_rllib_actor", "runner_obs_filter"]


@dataclass(frozen=True)
class ObsFilter:
    """A ``MeanStdFilter``'s statistics: ``clip((x - mean) / (std + 1e-6), -clip, clip)``."""

    mean: list[float]
    std: list[float]
    clip: float


#: RLlib's ``SMALL_NUMBER`` in ``MeanStdFilter``.
_FILTER_EPS = 1e-6


class RllibActor(nn.Module):
    """The deterministic actor of an RLlib torch ``RLModule`` on raw observations."""

    def __init__(
        self, module: Any, act_dim: int, squash: bool, obs_filter: ObsFilter | None = None
    ) -> None:
        super().__init__()
        self.module = module
        self.act_dim = act_dim
        self.squash = squash
        self.obs_filter = obs_filter
        self.mean: torch.Tensor
        self.inv_std: torch.Tensor
        if obs_filter is not None:
            inv = 1.0 / (np.asarray(obs_filter.std, np.float64) + _FILTER_EPS)
            self.register_buffer("mean", torch.as_tensor(obs_filter.mean, dtype=torch.float32))
            self.register_buffer("inv_std", torch.as_tensor(inv, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        from ray.rllib.core.columns import Columns

        f = self.obs_filter
        if f is not None:
            obs = (obs - self.mean) * self.inv_std
            if f.clip:
                obs = torch.clamp(obs, -f.clip, f.clip)
        out = self.module._forward_inference({Columns.OBS: obs})
        mean = out[Columns.ACTION_DIST_INPUTS][..., : self.act_dim]
        return torch.tanh(mean) if self.squash else torch.clamp(mean, -1.0, 1.0)


def export_rllib_actor(
    actor: RllibActor,
    path: Path,
    sample_obs: np.ndarray,
    metadata: dict[str, str],
) -> dict[str, Any]:
    """Writes ``actor`` to ``path`` (through a file beside it) after checking onnxruntime's
    actions against torch's on ``sample_obs`` (at most ``ATOL`` apart)."""

    actor = actor.eval()
    obs = torch.as_tensor(np.asarray(sample_obs, np.float32))
    with torch.no_grad():
        expected = actor(obs).numpy()
    with atomic_path(path) as tmp:
        write_actor_onnx(actor, obs[:2], tmp, metadata)
        diff = float(np.max(np.abs(onnx_actions(tmp, sample_obs) - expected)))
        if not diff <= ATOL:
            raise ExportParityError(
                f"{path}: ONNX actions differ from RLlib's by {diff:.3g} > {ATOL:g}"
            )
    return {"path": str(path), "bytes": path.stat().st_size, "max_abs_diff": diff}


def runner_obs_filter(runner: Any) -> ObsFilter | None:
    """Inside an env runner: its ``MeanStdFilter``'s statistics, or None without one (a
    module-level function, so Ray can send it to the runners)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    pipeline = getattr(runner, "_env_to_module", None)
    for connector in getattr(pipeline, "connectors", []):
        if isinstance(connector, MeanStdFilter) and connector._filters is not None:
            f = next(iter(connector._filters.values()))
            rs = f.running_stats
            clip = float(f.clip) if f.clip else 0.0
            return ObsFilter(np.ravel(rs.mean).tolist(), np.ravel(rs.std).tolist(), clip)
    return None
