"""ONNX export of a trained SB3 policy's deterministic actor, with VecNormalize folded in.

The graph computes exactly what ``model.predict(vecnormalize.normalize_obs(obs),
deterministic=True)`` returns for the action space ``Box(-1, 1)``:

    x = clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)
    PPO / A2C: clip(action_net(mlp_extractor.forward_actor(extract_features(x))), -1, 1)
    SAC: tanh(mu(latent_pi(x)));  TD3 / DDPG: actor(x) (its last layer is tanh)

Input ``"obs"`` float32 [batch, obs_dim] (a frame-stacked observation flattened, oldest frame
first; statistics of one frame are repeated per frame); for a ``Dict`` observation (the
``image`` mode) one input per key, named by the key, each flattened to float32 [batch, size],
with SB3's preprocessing (image keys divided by 255) and the normalisation of the keys
``VecNormalize`` normalises inside the graph. Output ``"action"`` float32 [batch, act_dim].
Needs the ``[train]`` extra (torch, onnx).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

__all__ = ["ExportParityError", "OnnxActor", "check_parity", "export_actor"]

OPSET = 17
#: Largest allowed |onnx - sb3| action difference.
ATOL = 1e-5


class ExportParityError(RuntimeError):
    """onnxruntime's actions differ from SB3's by more than the tolerance."""


class OnnxActor(nn.Module):
    """The deterministic actor of an SB3 model, on raw (unnormalised) observations: one
    flattened input per observation key (``"obs"`` for a Box observation)."""

    def __init__(self, model: Any, obs_rms: Any | None, clip_obs: float, epsilon: float) -> None:
        super().__init__()
        from gymnasium import spaces
        from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

        self.policy = model.policy
        self.on_policy = isinstance(model, OnPolicyAlgorithm)
        self.algo = type(model).__name__
        space = model.observation_space
        self.is_dict = isinstance(space, spaces.Dict)
        subspaces = dict(space.spaces) if self.is_dict else {"obs": space}
        rms: dict[str, Any] = obs_rms if isinstance(obs_rms, dict) else {"obs": obs_rms}
        self.keys = list(subspaces)
        self.shapes = {k: tuple(int(n) for n in subspaces[k].shape) for k in self.keys}
        stats_of: dict[str, Any] = {k: rms[k] for k in self.keys if rms.get(k) is not None}
        self.normalized = list(stats_of)
        for k, stats in stats_of.items():
            dim = int(np.prod(self.shapes[k]))
            mean, var = _stacked(stats.mean, dim), _stacked(stats.var, dim)
            self.register_buffer(f"mean_{k}", torch.as_tensor(mean, dtype=torch.float32))
            # 1/sqrt(var + eps) in float64, then rounded: as close as float32 gets to SB3.
            inv_std = torch.as_tensor(1.0 / np.sqrt(var + epsilon), dtype=torch.float32)
            self.register_buffer(f"inv_std_{k}", inv_std)
        self.clip_obs = float(clip_obs)
        low, high = model.action_space.low, model.action_space.high
        if not (np.allclose(low, -1.0) and np.allclose(high, 1.0)):
            raise ValueError(f"the export assumes the action space Box(-1, 1), got [{low}, {high}]")

    def _observation(self, inputs: tuple[torch.Tensor, ...]) -> Any:
        obs = {}
        for k, x in zip(self.keys, inputs, strict=True):
            if k in self.normalized:
                mean, inv_std = getattr(self, f"mean_{k}"), getattr(self, f"inv_std_{k}")
                x = torch.clamp((x - mean) * inv_std, -self.clip_obs, self.clip_obs)
            obs[k] = x.reshape(-1, *self.shapes[k]) if self.is_dict else x
        return obs if self.is_dict else obs["obs"]

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = self._observation(inputs)
        p = self.policy
        if self.on_policy:
            features = p.extract_features(x)
            if not p.share_features_extractor:
                features = features[0]
            latent = p.mlp_extractor.forward_actor(features)
            return torch.clamp(p.action_net(latent), -1.0, 1.0)
        if self.algo == "SAC":
            mean_actions, _, _ = p.actor.get_action_dist_params(x)
            return torch.tanh(mean_actions)
        return p.actor(x)


def _stacked(stat: Any, dim: int) -> np.ndarray:
    """A normalisation statistic for the actor's ``dim`` inputs: as it is when it has that
    shape (``VecNormalize`` over the stacked observation), else one frame's statistic repeated
    for each of the ``dim / size`` stacked frames (oldest first, as the frames are)."""
    a = np.asarray(stat, dtype=np.float64).reshape(-1)
    if a.size == dim:
        return a
    if a.size == 0 or dim % a.size:
        raise ValueError(f"normalisation statistics of {a.size} entries for {dim} actor inputs")
    return np.tile(a, dim // a.size)


Observations = np.ndarray | dict[str, np.ndarray]


def _sb3_actions(model: Any, vecnorm: Any | None, obs: Observations) -> np.ndarray:
    x = vecnorm.normalize_obs(obs) if vecnorm is not None else obs
    actions, _ = model.predict(x, deterministic=True)
    return np.asarray(actions, dtype=np.float32)


def _feeds(obs: Observations) -> dict[str, np.ndarray]:
    """The actor's inputs: each key's batch flattened to float32 (``"obs"`` for an array)."""
    named = obs if isinstance(obs, dict) else {"obs": obs}
    return {
        k: np.ascontiguousarray(np.asarray(v).reshape(len(v), -1), dtype=np.float32)
        for k, v in named.items()
    }


def onnx_actions(path: Path, obs: Observations) -> np.ndarray:
    """The exported actor's actions on ``obs`` (an array, or a dict of arrays by key), run by
    onnxruntime on one thread (the parity checks of every trainer's export)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    (a,) = sess.run(["action"], _feeds(obs))
    return np.asarray(a)


def check_parity(
    model: Any, vecnorm: Any | None, path: str | Path, obs: Observations, atol: float = ATOL
) -> float:
    """Max |onnx - sb3| action difference on ``obs`` (N, obs_dim), or a dict of such batches
    by key; raises above ``atol``."""
    if not isinstance(obs, dict):
        obs = np.asarray(obs, dtype=np.float32)
    diff = float(np.max(np.abs(onnx_actions(Path(path), obs) - _sb3_actions(model, vecnorm, obs))))
    if not diff <= atol:
        raise ExportParityError(f"{path}: ONNX actions differ from SB3's by {diff:.3g} > {atol:g}")
    return diff


def write_actor_onnx(
    actor: nn.Module, dummy: torch.Tensor | dict[str, torch.Tensor], path: Path, metadata: dict
) -> None:
    """Traces ``actor`` on ``dummy`` into an ONNX file at ``path``: input ``obs`` (or one input
    per key of a dict ``dummy``, in its order), output ``action``, a dynamic batch axis,
    ``metadata`` as model properties (JSON unless a string), checked by onnx. One writer for
    every trainer's actor (SB3 and RLlib)."""
    import onnx

    named = dummy if isinstance(dummy, dict) else {"obs": dummy}
    axes = {k: {0: "batch"} for k in named}
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the legacy exporter warns about itself
        torch.onnx.export(
            actor,
            tuple(named.values()),
            str(path),
            input_names=list(named),
            output_names=["action"],
            dynamic_axes={**axes, "action": {0: "batch"}},
            opset_version=OPSET,
            do_constant_folding=True,
            dynamo=False,
        )
    m = onnx.load(str(path))
    for k, v in metadata.items():
        entry = m.metadata_props.add()
        entry.key, entry.value = k, v if isinstance(v, str) else json.dumps(v)
    onnx.checker.check_model(m)
    onnx.save(m, str(path))


def _sample_observations(space: Any, n: int = 64) -> Observations:
    """``n`` observations for the parity check: standard normal entries, and for image keys
    (uint8) random pixel values."""
    from gymnasium import spaces

    rng = np.random.default_rng(0)

    def draw(box: Any) -> np.ndarray:
        if np.dtype(box.dtype) == np.uint8:
            return rng.integers(0, 256, size=(n, *box.shape)).astype(np.float32)
        return rng.normal(size=(n, *box.shape)).astype(np.float32)

    if isinstance(space, spaces.Dict):
        return {k: draw(sub) for k, sub in space.spaces.items()}
    return draw(space).reshape(n, -1)


def export_actor(
    model: Any,
    vecnorm: Any | None,
    path: str | Path,
    *,
    sample_obs: Observations | None = None,
    metadata: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Writes the actor to ``path`` (ONNX) and checks it against SB3 on ``sample_obs``;
    returns {"path", "bytes", "max_abs_diff"}."""

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    obs_rms = vecnorm.obs_rms if (vecnorm is not None and vecnorm.norm_obs) else None
    clip_obs = float(vecnorm.clip_obs) if vecnorm is not None else 10.0
    eps = float(vecnorm.epsilon) if vecnorm is not None else 1e-8
    actor = OnnxActor(model, obs_rms, clip_obs, eps).to("cpu").eval()
    model.policy.to("cpu")
    model.policy.set_training_mode(False)
    dummy = {k: torch.zeros(2, int(np.prod(shape))) for k, shape in actor.shapes.items()}
    write_actor_onnx(actor, dummy if actor.is_dict else dummy["obs"], path, metadata or {})
    if sample_obs is None:
        sample_obs = _sample_observations(model.observation_space)
    diff = check_parity(model, vecnorm, path, sample_obs)
    return {"path": str(path), "bytes": path.stat().st_size, "max_abs_diff": diff}
