"""Learned force estimators that plug into the envs' ``ffpm`` / ``ffpm_ewrc`` observation modes.

In those modes the Rust env takes its force estimate from Python (force source "external"). On
reset and on every camera tick the env hands the estimator the newest camera frame and the F/T
reading, and passes the returned estimate to ``set_external_estimate``; between ticks the
estimate holds, as it would on the real bench. A mode's estimator comes from a factory
registered here; the FFPM package registers the real ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from tactile_gym.errors import ConfigError, ModelError

__all__ = [
    "ESTIMATOR_OBS_MODES",
    "EstimatorContext",
    "ForceEstimator",
    "make_estimator",
    "register_estimator",
]


@runtime_checkable
class ForceEstimator(Protocol):
    """Estimates the contact force [fx, fy, fz] (N) from camera frames and F/T readings."""

    def reset(self, frame: npt.NDArray[np.uint8], wrench_measured: npt.NDArray[np.float64]) -> npt.ArrayLike:
        """A new episode: ``frame`` is the reset frame (3, H, W), ``wrench_measured`` (6,)."""
        ...

    def update(self, frame: npt.NDArray[np.uint8], wrench_measured: npt.NDArray[np.float64]) -> npt.ArrayLike:
        """A new camera frame; returns the estimate that holds until the next frame."""
        ...


@dataclass(frozen=True)
class EstimatorContext:
    """What a factory knows about the env it serves."""

    obs_mode: str
    #: The env's full config (see ``tactile_gym.config``).
    config: dict[str, Any] = field(repr=False)
    #: The env's ``frames`` argument (the frame stack length T).
    frames: int = 4


EstimatorFactory = Callable[[EstimatorContext], ForceEstimator]


def _needs_ffpm(ctx: EstimatorContext) -> ForceEstimator:
    raise ConfigError(
        f"obs_mode {ctx.obs_mode!r} is not available yet: needs the FFPM model (models/ffpm_t4.onnx); "
        "use obs_mode 'oracle', 'ft' or 'image'"
    )


_FACTORIES: dict[str, EstimatorFactory] = {"ffpm": _needs_ffpm, "ffpm_ewrc": _needs_ffpm}

#: Observation modes whose force comes from a learned estimator.
ESTIMATOR_OBS_MODES: tuple[str, ...] = tuple(_FACTORIES)


def register_estimator(obs_mode: str, factory: EstimatorFactory) -> None:
    """Makes ``obs_mode`` use estimators from ``factory`` (replacing any earlier one)."""
    if obs_mode not in _FACTORIES:
        raise ConfigError(f"obs_mode {obs_mode!r} does not take an estimator; known: {sorted(_FACTORIES)}")
    _FACTORIES[obs_mode] = factory


def make_estimator(ctx: EstimatorContext) -> ForceEstimator:
    est = _FACTORIES[ctx.obs_mode](ctx)
    if not isinstance(est, ForceEstimator):
        raise ConfigError(f"the estimator factory for {ctx.obs_mode!r} returned {type(est).__name__}, not a ForceEstimator")
    return est


def as_estimate(value: npt.ArrayLike) -> list[float]:
    """An estimator's output as the three finite floats the Rust side takes."""
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ModelError(f"a force estimator must return three finite numbers [fx, fy, fz], got {value!r}")
    return [float(a[0]), float(a[1]), float(a[2])]
