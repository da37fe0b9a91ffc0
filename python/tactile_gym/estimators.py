"""Custom force estimators for the envs' ``ffpm`` / ``ffpm_ewrc`` observation modes.

By default those modes run the shipped FFPM model (+ EWRC) in Rust, inside the step call
(``tactile_gym.ffpm_runtime``). A factory registered here replaces that with a Python estimator:
on reset and on every camera tick the env hands it the newest camera frame and the F/T reading
and passes the returned estimate to ``set_external_estimate``; between ticks the estimate holds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from tactile_gym.errors import ModelError, config_error

__all__ = [
    "ESTIMATOR_OBS_MODES",
    "EstimatorContext",
    "ExternalForceEstimator",
    "make_registered_estimator",
    "register_estimator",
]


@runtime_checkable
class ExternalForceEstimator(Protocol):
    """Estimates the contact force [fx, fy, fz] (N) from camera frames and F/T readings, in
    Python, for the env's external force source (the Rust side's ``ExternalEstimator`` seam)."""

    def reset(
        self, frame: npt.NDArray[np.uint8], wrench_measured: npt.NDArray[np.float64]
    ) -> npt.ArrayLike:
        """A new episode: ``frame`` is the reset frame (3, H, W), ``wrench_measured`` (6,)."""
        ...

    def update(
        self, frame: npt.NDArray[np.uint8], wrench_measured: npt.NDArray[np.float64]
    ) -> npt.ArrayLike:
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


EstimatorFactory = Callable[[EstimatorContext], ExternalForceEstimator]


#: None: the built-in Rust FFPM estimator.
_FACTORIES: dict[str, EstimatorFactory | None] = {"ffpm": None, "ffpm_ewrc": None}

#: Observation modes whose force comes from a learned estimator.
ESTIMATOR_OBS_MODES: tuple[str, ...] = tuple(_FACTORIES)


def register_estimator(obs_mode: str, factory: EstimatorFactory | None) -> None:
    """Makes ``obs_mode`` use estimators from ``factory`` (None: back to the built-in FFPM)."""
    if obs_mode not in _FACTORIES:
        raise config_error(
            "obs_mode", f"{obs_mode!r} does not take an estimator; known: {sorted(_FACTORIES)}"
        )
    _FACTORIES[obs_mode] = factory


def has_custom_estimator(obs_mode: str) -> bool:
    """Whether a Python estimator factory is registered for ``obs_mode``."""
    return _FACTORIES.get(obs_mode) is not None


def make_registered_estimator(ctx: EstimatorContext) -> ExternalForceEstimator | None:
    """A registered Python estimator for ``ctx.obs_mode``, or None for the built-in Rust FFPM."""
    factory = _FACTORIES[ctx.obs_mode]
    if factory is None:
        return None
    est = factory(ctx)
    if not isinstance(est, ExternalForceEstimator):
        raise config_error(
            "obs_mode",
            f"the estimator factory for {ctx.obs_mode!r} returned {type(est).__name__}, "
            "not an ExternalForceEstimator (an object with reset(frame, wrench) and "
            "update(frame, wrench))",
        )
    return est


def as_estimate(value: object, source: object = None) -> list[float]:
    """An estimator's output as the three finite floats the Rust side takes; anything else
    (a string, the wrong length, NaN) raises ``ModelError`` naming the estimator ``source``
    and what came back."""
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = np.empty(0)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        who = f" {type(source).__name__}" if source is not None else ""
        raise ModelError(
            f"the force estimator{who} must return three finite numbers [fx, fy, fz], got "
            f"{value!r} ({type(value).__name__})"
        )
    return [float(a[0]), float(a[1]), float(a[2])]
