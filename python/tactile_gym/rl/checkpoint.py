"""SB3 checkpoints in the project's own formats, so that continuing a run runs no code from files.

SB3's ``.zip`` holds cloudpickled objects and ``VecNormalize.save`` writes a pickle: loading a
crafted one runs code. Beside every SB3 save this module writes

- ``STEM_params.pt``: the policy's and optimisers' state dicts (``model.get_parameters()``) and
  the torch variables (SAC's entropy coefficient), read back with ``torch.load(weights_only=True)``;
- ``STEM_vecnormalize.json``: the normalisation statistics (obs and return mean / var / count,
  clip values, epsilon, gamma, which parts are normalised).

The pickle-based files stay for SB3's own tools; :func:`refuse_untrusted` guards every load of
them (``--trust-pickle``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.errors import ModelError, config_error
from tactile_gym.fileio import atomic_path, atomic_write_text

__all__ = [
    "TRUST_FLAG",
    "NormStats",
    "load_params",
    "params_path",
    "read_norm_stats",
    "refuse_untrusted",
    "save_checkpoint",
    "stats_path",
    "vecnormalize_from_stats",
    "write_norm_stats",
    "write_params",
]

TRUST_FLAG = "--trust-pickle"
_FORMAT = "tactile_gym.vecnormalize/1"


def stats_path(stem: Path) -> Path:
    """``STEM_vecnormalize.json`` (``runs/NAME/best`` → ``runs/NAME/best_vecnormalize.json``)."""
    return stem.with_name(f"{stem.name}_vecnormalize.json")


def params_path(stem: Path) -> Path:
    return stem.with_name(f"{stem.name}_params.pt")


def refuse_untrusted(path: Path, trusted: bool) -> None:
    """A ConfigError unless the user said pickle-based files may be loaded."""
    if not trusted:
        raise config_error(
            "init_from",
            f"{path} is a pickle-based SB3 file, which can run arbitrary code when loaded; "
            f"give {TRUST_FLAG} to load it anyway (only for files you made yourself)",
        )


@dataclass
class _Rms:
    mean: np.ndarray
    var: np.ndarray
    count: float


@dataclass
class NormStats:
    """What ``VecNormalize`` keeps between runs, and its ``normalize_obs``."""

    obs_rms: _Rms
    ret_rms: _Rms
    clip_obs: float
    clip_reward: float
    epsilon: float
    gamma: float
    norm_obs: bool
    norm_reward: bool

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """As ``VecNormalize.normalize_obs`` does for a Box observation."""
        if not self.norm_obs:
            return np.array(obs, copy=True)
        rms = self.obs_rms
        x = np.clip(
            (obs - rms.mean) / np.sqrt(rms.var + self.epsilon), -self.clip_obs, self.clip_obs
        )
        return x.astype(np.float32)


def _rms_json(rms: Any) -> dict[str, Any]:
    return {
        "mean": np.asarray(rms.mean, np.float64).tolist(),
        "var": np.asarray(rms.var, np.float64).tolist(),
        "count": float(rms.count),
    }


def write_norm_stats(vn: Any, path: Path) -> Path:
    """``vn``'s statistics (a ``VecNormalize`` or :class:`NormStats`) as JSON at ``path``."""
    doc = {
        "format": _FORMAT,
        "obs_rms": _rms_json(vn.obs_rms),
        "ret_rms": _rms_json(vn.ret_rms),
        **{k: float(getattr(vn, k)) for k in ("clip_obs", "clip_reward", "epsilon", "gamma")},
        "norm_obs": bool(vn.norm_obs),
        "norm_reward": bool(vn.norm_reward),
    }
    return atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _number(doc: dict[str, Any], key: str, path: Path) -> float:
    v = doc.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise config_error("init_from", f"{path}: {key} must be a finite number, not {v!r}")
    return float(v)


def _rms(doc: dict[str, Any], key: str, path: Path) -> _Rms:
    part = doc.get(key)
    if not isinstance(part, dict):
        raise config_error("init_from", f"{path}: {key} must be an object with mean, var, count")
    try:
        mean = np.asarray(part.get("mean"), np.float64)
        var = np.asarray(part.get("var"), np.float64)
    except (TypeError, ValueError) as exc:
        raise config_error("init_from", f"{path}: {key}: mean and var must be numbers") from exc
    if mean.shape != var.shape or not (np.isfinite(mean).all() and np.isfinite(var).all()):
        raise config_error("init_from", f"{path}: {key}: mean and var need one finite shape")
    if (var < 0).any():
        raise config_error("init_from", f"{path}: {key}: var must not be negative")
    return _Rms(mean, var, _number(part, "count", path))


def read_norm_stats(path: Path) -> NormStats:
    """The statistics :func:`write_norm_stats` wrote; a ConfigError naming ``path`` otherwise."""
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise config_error("init_from", f"{path}: no such file") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise config_error("init_from", f"{path}: not a statistics file ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise config_error("init_from", f"{path}: not a {_FORMAT} file")
    for key in ("norm_obs", "norm_reward"):
        if not isinstance(doc.get(key), bool):
            raise config_error("init_from", f"{path}: {key} must be true or false")
    return NormStats(
        obs_rms=_rms(doc, "obs_rms", path),
        ret_rms=_rms(doc, "ret_rms", path),
        **{k: _number(doc, k, path) for k in ("clip_obs", "clip_reward", "epsilon", "gamma")},
        norm_obs=doc["norm_obs"],
        norm_reward=doc["norm_reward"],
    )


def vecnormalize_from_stats(venv: Any, stats: NormStats, *, training: bool) -> Any:
    """A ``VecNormalize`` around ``venv`` that goes on from ``stats``."""
    from stable_baselines3.common.vec_env import VecNormalize

    vn = VecNormalize(
        venv,
        training=training,
        norm_obs=stats.norm_obs,
        norm_reward=stats.norm_reward,
        clip_obs=stats.clip_obs,
        clip_reward=stats.clip_reward,
        gamma=stats.gamma,
        epsilon=stats.epsilon,
    )
    for name in ("obs_rms", "ret_rms"):
        ours, theirs = getattr(stats, name), getattr(vn, name)
        if name == "obs_rms" and stats.norm_obs and ours.mean.shape != theirs.mean.shape:
            raise config_error(
                "init_from",
                f"the statistics are for observations of shape {ours.mean.shape}, "
                f"the env's are {theirs.mean.shape}",
            )
        theirs.mean, theirs.var, theirs.count = ours.mean.copy(), ours.var.copy(), ours.count
    return vn


def write_params(model: Any, path: Path) -> Path:
    """The model's state dicts and torch variables, loadable with ``weights_only=True``."""
    import torch
    from stable_baselines3.common.save_util import recursive_getattr

    _, variables = model._get_torch_save_params()
    doc = {
        "params": model.get_parameters(),
        "variables": {name: recursive_getattr(model, name) for name in variables},
    }
    with atomic_path(path) as tmp:
        torch.save(doc, tmp)
    return path


def load_params(model: Any, path: Path) -> None:
    """Loads what :func:`write_params` wrote into ``model`` (of the same architecture)."""
    import torch
    from stable_baselines3.common.save_util import recursive_setattr

    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(doc, dict) or not isinstance(doc.get("params"), dict):
            raise ValueError("no 'params' state dicts")
        model.set_parameters(doc["params"], exact_match=True, device="cpu")
        for name, value in (doc.get("variables") or {}).items():
            if value is not None:
                recursive_setattr(model, f"{name}.data", value.data)
    except FileNotFoundError as exc:
        raise ModelError(f"{path}: no such checkpoint") from exc
    except Exception as exc:  # torch raises many types for a bad file: all mean "not ours"
        raise ModelError(f"{path}: not a checkpoint this model can load ({exc})") from exc


def save_checkpoint(model: Any, zip_path: Path, stem: Path) -> None:
    """SB3's ``zip_path`` (and ``STEM_vecnormalize.pkl``) for SB3's tools, and the files this
    module reads back: ``STEM_params.pt`` and ``STEM_vecnormalize.json``."""
    model.save(str(zip_path))
    write_params(model, params_path(stem))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(stem.with_name(f"{stem.name}_vecnormalize.pkl")))
        write_norm_stats(vn, stats_path(stem))
