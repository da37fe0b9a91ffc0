"""What the single and the vector env share: argument checking, the Rust config, the spaces,
observation assembly and the frame stack. One place, so that both behave the same."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from tactile_gym import _core
from tactile_gym.config import (
    DomainRandomization,
    default_config,
    merge_config,
    nuts_at,
    randomized_config,
    speed_mm_s_from,
)
from tactile_gym.errors import ActionError, config_error
from tactile_gym.estimators import (
    ESTIMATOR_OBS_MODES,
    EstimatorContext,
    ForceEstimator,
    has_custom_estimator,
    make_estimator,
)

ObsMode = Literal["oracle", "ft", "image", "ffpm", "ffpm_ewrc"]
ActionMode = Literal["velocity", "residual"]
Track = Literal["line", "circle"]
TactileLayout = Literal["frames", "channels"]

OBS_MODES: tuple[str, ...] = ("oracle", "ft", "image", *ESTIMATOR_OBS_MODES)
ACTION_MODES: tuple[str, ...] = ("velocity", "residual")
TRACKS: tuple[str, ...] = ("line", "circle")
TACTILE_LAYOUTS: tuple[str, ...] = ("frames", "channels")
RENDER_MODES: tuple[str, ...] = ("rgb_array",)
MAX_FRAMES = 32

#: The state vector's entries (env_core's OBS_NAMES) and their bounds; observations are clipped
#: to them (the F/T reading of a hard impact can exceed any physical bound a little).
OBS_NAMES: tuple[str, ...] = tuple(_core.OBS_NAMES)
OBS_LOW = np.array([-50.0, -50.0, -50.0, -60.0, -0.1, -1.0, 0.0, -1.0], dtype=np.float32)
OBS_HIGH = np.array([50.0, 50.0, 50.0, 60.0, 0.1, 1.0, 1.0, 1.0], dtype=np.float32)
_LOW64 = OBS_LOW.astype(np.float64)
_HIGH64 = OBS_HIGH.astype(np.float64)

#: Seeds handed to the Rust env are drawn from the env's np_random in [0, 2**63).
SEED_BOUND = 2**63


def _choice(name: str, value: object, allowed: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise config_error(name, f"{value!r} is not one of {', '.join(repr(a) for a in allowed)}")
    return value


#: The fields of the Rust ``EwrcConfig`` that ``ewrc=`` may set.
EWRC_FIELDS = ("alpha", "beta", "delay_frames", "horizon", "prediction_steps", "printed_form")


@dataclass(frozen=True)
class EnvParams:
    """Checked constructor arguments and everything derived from them."""

    track: str
    speed_mm_s: float
    desired_force_n: float
    obs_mode: str
    action_mode: str
    render_mode: str | None
    domain_randomization: DomainRandomization | None
    frames: int
    tactile_layout: str
    #: The full Rust config (every key), before any per-reset randomisation.
    config: dict[str, Any]
    config_json: str
    #: The Rust env's force source for `obs_mode`.
    force_source: str
    image_shape: tuple[int, int, int]
    #: The FFPM model of the ``ffpm`` modes (None: the shipped default).
    ffpm_model: str | None = None
    #: EWRC settings of ``ffpm_ewrc`` over the Rust defaults, as JSON (None: the defaults).
    ewrc_json: str | None = None

    @property
    def image_obs(self) -> bool:
        return self.obs_mode == "image"

    @property
    def uses_estimator(self) -> bool:
        return self.obs_mode in ESTIMATOR_OBS_MODES

    @property
    def needs_camera(self) -> bool:
        return self.image_obs or self.uses_estimator or self.render_mode is not None

    @property
    def control_dt(self) -> float:
        return 1.0 / float(self.config["rates"]["control_hz"])

    @classmethod
    def build(
        cls,
        *,
        track: str,
        speed_pct: float | None,
        speed_mm_s: float | None,
        desired_force_n: float,
        obs_mode: str,
        action_mode: str,
        render_mode: str | None,
        roughness_rms_m: float | None,
        nut_positions_m: Sequence[Sequence[float]] | None,
        domain_randomization: bool,
        randomization: DomainRandomization | None,
        frames: int,
        tactile_layout: str,
        config: Mapping[str, Any] | None,
        ffpm_model: str | os.PathLike[str] | None = None,
        ewrc: Mapping[str, Any] | None = None,
    ) -> EnvParams:
        track = _choice("track", track, TRACKS)
        obs_mode = _choice("obs_mode", obs_mode, OBS_MODES)
        action_mode = _choice("action_mode", action_mode, ACTION_MODES)
        tactile_layout = _choice("tactile_layout", tactile_layout, TACTILE_LAYOUTS)
        if render_mode is not None:
            _choice("render_mode", render_mode, RENDER_MODES)
        if (
            isinstance(frames, bool)
            or not isinstance(frames, (int, np.integer))
            or not 1 <= int(frames) <= MAX_FRAMES
        ):
            raise config_error(
                "frames", f"{frames!r} is outside the allowed range [1, {MAX_FRAMES}]"
            )
        if not isinstance(domain_randomization, (bool, np.bool_)):
            raise config_error(
                "domain_randomization", f"expected True or False, got {domain_randomization!r}"
            )
        if randomization is not None and not isinstance(randomization, DomainRandomization):
            raise config_error(
                "randomization",
                f"expected a DomainRandomization, got {type(randomization).__name__}",
            )
        if ewrc is not None:
            # Checked here for every mode (like ffpm_model, only ffpm_ewrc uses them); the values'
            # ranges are checked by the Rust EwrcConfig when the estimator is built.
            if not isinstance(ewrc, Mapping):
                raise config_error(
                    "ewrc", f"expected a dict of EWRC settings, got {type(ewrc).__name__}"
                )
            unknown = sorted(set(map(str, ewrc)) - set(EWRC_FIELDS))
            if unknown:
                raise config_error(
                    "ewrc",
                    f"unknown EWRC setting(s) {unknown}; expected some of {list(EWRC_FIELDS)}",
                )
            ewrc = {str(k): v.item() if isinstance(v, np.generic) else v for k, v in ewrc.items()}
            try:
                json.dumps(ewrc, allow_nan=False)
            except (TypeError, ValueError) as exc:
                raise config_error(
                    "ewrc", f"settings must be finite numbers or booleans: {exc}"
                ) from None
        dr = (randomization or DomainRandomization()) if domain_randomization else None
        if dr is not None:
            dr.check()
        speed = speed_mm_s_from(speed_pct, speed_mm_s)
        if (
            isinstance(desired_force_n, bool)
            or not isinstance(desired_force_n, (int, float, np.integer, np.floating))
            or not math.isfinite(desired_force_n)
        ):
            raise config_error(
                "desired_force_n", f"expected a finite number of newtons, got {desired_force_n!r}"
            )

        cfg = default_config()
        cfg["trajectory"]["kind"] = track
        cfg["trajectory"]["speed_mm_s"] = speed
        cfg["task"]["desired_force_n"] = float(desired_force_n)
        # The episode starts pressed to the desired force, as the paper's runs do.
        cfg["task"]["initial_force_n"] = float(desired_force_n)
        if roughness_rms_m is not None:
            cfg["plate"]["roughness_rms_m"] = roughness_rms_m
        if nut_positions_m is not None:
            cfg["nuts"]["nuts"] = nuts_at(nut_positions_m)
        if config is not None:
            cfg = merge_config(cfg, config)
        text = json.dumps(cfg)
        # Building one Rust env validates every field (the error names it) and fills in defaults.
        probe = _core.Env(text, "oracle", action_mode)
        full = json.loads(probe.config_json())
        force_source = (
            "oracle"
            if obs_mode == "oracle"
            else ("ft" if obs_mode == "image" or obs_mode == "ft" else "external")
        )
        return cls(
            track=track,
            speed_mm_s=float(full["trajectory"]["speed_mm_s"]),
            desired_force_n=float(full["task"]["desired_force_n"]),
            obs_mode=obs_mode,
            action_mode=action_mode,
            render_mode=render_mode,
            domain_randomization=dr,
            frames=int(frames),
            tactile_layout=tactile_layout,
            config=full,
            config_json=probe.config_json(),
            force_source=force_source,
            image_shape=probe.image_shape,
            ffpm_model=None if ffpm_model is None else os.fspath(ffpm_model),
            ewrc_json=None
            if ewrc is None or obs_mode != "ffpm_ewrc"
            else json.dumps(dict(ewrc), allow_nan=False),
        )

    def state_space(self) -> spaces.Box:
        return spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)

    def tactile_shape(self) -> tuple[int, ...]:
        c, h, w = self.image_shape
        return (
            (self.frames, c, h, w) if self.tactile_layout == "frames" else (self.frames * c, h, w)
        )

    def observation_space(self) -> spaces.Space[Any]:
        if not self.image_obs:
            return self.state_space()
        tactile = spaces.Box(0, 255, self.tactile_shape(), dtype=np.uint8)
        return spaces.Dict({"tactile": tactile, "state": self.state_space()})

    def action_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def episode_config(self, rng: np.random.Generator) -> tuple[dict[str, Any], str | None, int]:
        """Draws one reset: (config, its JSON if it differs from the base, Rust seed).

        The draws are the same for the single and the vector env: randomisation first (when
        on), then the seed.
        """
        if self.domain_randomization is not None:
            cfg = randomized_config(self.config, self.domain_randomization, rng)
            text: str | None = json.dumps(cfg)
        else:
            cfg, text = self.config, None
        return cfg, text, int(rng.integers(0, SEED_BOUND))

    def estimator(self) -> ForceEstimator | None:
        """A registered Python estimator, or None (no estimator, or the built-in Rust one)."""
        if not self.uses_estimator:
            return None
        return make_estimator(EstimatorContext(self.obs_mode, self.config, self.frames))

    def rust_estimator(self, num_envs: int, threads: int = 1) -> _core.FfpmEstimator | None:
        """The built-in Rust FFPM (+ EWRC) estimator, when this mode uses it, on ``threads``
        ONNX Runtime threads."""
        if not self.uses_estimator or has_custom_estimator(self.obs_mode):
            return None
        from tactile_gym.ffpm_runtime import make_ffpm_estimator

        return make_ffpm_estimator(
            self.obs_mode, num_envs, self.ffpm_model, threads=threads, ewrc_json=self.ewrc_json
        )


def state_obs(obs64: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
    """The Rust observation (float64, (..., 8)) clipped to the space's bounds, as float32."""
    # maximum/minimum, not np.clip: the same numbers at a third of the cost on 8 entries.
    return np.minimum(np.maximum(obs64, _LOW64), _HIGH64).astype(np.float32)


def action_value(action: Any) -> float:
    """The scalar of a (1,)-shaped action; raises ActionError naming what is wrong."""
    if isinstance(action, np.ndarray):
        if action.shape != (1,) and action.shape != ():
            raise ActionError(f"action has shape {action.shape}; expected (1,)")
        if action.dtype.kind not in "fiu":
            raise ActionError(f"action has dtype {action.dtype}; expected a float array")
        value = float(action.reshape(-1)[0])
    elif isinstance(action, (float, int, np.floating, np.integer)) and not isinstance(
        action, (bool, np.bool_)
    ):
        value = float(action)
    elif (
        isinstance(action, (list, tuple))
        and len(action) == 1
        and isinstance(action[0], (float, int, np.floating, np.integer))
    ):
        value = float(action[0])
    else:
        shape = np.shape(action) if isinstance(action, (list, tuple)) else type(action).__name__
        raise ActionError(f"action {action!r} ({shape}) is not an array of shape (1,)")
    if not math.isfinite(value):
        raise ActionError(f"action is {value}; it must be a finite number in [-1, 1]")
    return value


def batch_actions(actions: Any, n: int) -> npt.NDArray[np.float64]:
    """A batch of (n, 1) (or (n,)) actions as float64 (n,); raises ActionError."""
    a = np.asarray(actions)
    if a.shape != (n, 1) and a.shape != (n,):
        raise ActionError(f"actions have shape {a.shape}; expected ({n}, 1)")
    if a.dtype.kind not in "fiu":
        raise ActionError(f"actions have dtype {a.dtype}; expected floats")
    out = a.reshape(n).astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size:
        raise ActionError(
            f"action of env {int(bad[0])} is {out[bad[0]]}; actions must be finite numbers in [-1, 1]"
        )
    return out


class FrameStack:
    """The latest T camera frames, oldest first; a reset fills it with the reset frame."""

    def __init__(self, frames: int, image_shape: tuple[int, int, int], layout: str) -> None:
        self._buf = np.zeros((frames, *image_shape), dtype=np.uint8)
        self._layout = layout

    def reset(self, frame: npt.NDArray[np.uint8]) -> None:
        self._buf[:] = frame

    def push(self, frame: npt.NDArray[np.uint8]) -> None:
        self._buf[:-1] = self._buf[1:]
        self._buf[-1] = frame

    def get(self) -> npt.NDArray[np.uint8]:
        out = self._buf.copy()
        if self._layout == "channels":
            return out.reshape(-1, *out.shape[2:])
        return out


class BatchFrameStack:
    """``FrameStack`` for N envs in one (N, T, 3, H, W) array: one copy per batch step."""

    def __init__(self, n: int, frames: int, image_shape: tuple[int, int, int], layout: str) -> None:
        self._buf = np.zeros((n, frames, *image_shape), dtype=np.uint8)
        self._layout = layout

    def reset(self, i: int, frame: npt.NDArray[np.uint8]) -> None:
        self._buf[i] = frame

    def push(self, idx: npt.NDArray[np.intp], images: npt.NDArray[np.uint8]) -> None:
        """Appends ``images[i]`` to the stacks of the envs ``idx``."""
        self._buf[idx, :-1] = self._buf[idx, 1:]
        self._buf[idx, -1] = images[idx]

    def get(self) -> npt.NDArray[np.uint8]:
        out = self._buf.copy()
        if self._layout == "channels":
            return out.reshape(out.shape[0], -1, *out.shape[3:])
        return out
