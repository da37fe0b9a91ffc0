"""What the single and the vector env share: their checked arguments, the Rust config they
build, the spaces and the observation's clipping. One place, so that both behave the same."""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from tactile_gym import _core
from tactile_gym.config import (
    DomainRandomization,
    config_json,
    default_config,
    default_ewrc,
    merge_config,
    randomized_config,
    validate_config,
)
from tactile_gym.envs import _kwarg_checks as check
from tactile_gym.envs.args import (
    ACTION_MODES,
    MAX_FRAMES,
    OBS_MODES,
    RENDER_MODES,
    TACTILE_LAYOUTS,
    TRACKS,
    EnvKwargs,
    Unpack,
    resolve_kwargs,
)
from tactile_gym.envs.suite_tracks import SuiteTracks
from tactile_gym.errors import ConfigError, config_error
from tactile_gym.estimators import (
    ESTIMATOR_OBS_MODES,
    EstimatorContext,
    ExternalForceEstimator,
    has_custom_estimator,
    make_registered_estimator,
)
from tactile_gym.forwarding import Forwarded

#: The state vector's entries (env_core's OBS_NAMES) and their bounds; observations are clipped
#: to them (the F/T reading of a hard impact can exceed any physical bound a little).
OBS_NAMES: tuple[str, ...] = tuple(_core.OBS_NAMES)
OBS_LOW = np.array([-50.0, -50.0, -50.0, -60.0, -0.1, -1.0, 0.0, -1.0], dtype=np.float32)
OBS_HIGH = np.array([50.0, 50.0, 50.0, 60.0, 0.1, 1.0, 1.0, 1.0], dtype=np.float32)
_LOW64 = OBS_LOW.astype(np.float64)
_HIGH64 = OBS_HIGH.astype(np.float64)

#: Seeds handed to the Rust env are drawn from the env's np_random in [0, 2**63).
SEED_BOUND = 2**63

#: The Rust env's force source per observation mode (the learned modes feed it from outside).
_FORCE_SOURCE = {"oracle": "oracle", "ft": "ft", "image": "ft"}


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
    #: The benchmark split every reset draws its track from (``suite_split``), or None.
    suite_tracks: SuiteTracks | None = None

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
    def build(cls, **kwargs: Unpack[EnvKwargs]) -> EnvParams:
        """Checks the arguments (their Python types here, every config field in Rust) and
        derives the full config; a bad value raises ``ConfigError`` naming it."""
        a = resolve_kwargs(EnvKwargs, kwargs)
        obs_mode = check.choice("obs_mode", a["obs_mode"], OBS_MODES)
        if a["render_mode"] is not None:
            check.choice("render_mode", a["render_mode"], RENDER_MODES)
        track = check.choice("track", a["track"], TRACKS)
        action_mode = check.choice("action_mode", a["action_mode"], ACTION_MODES)
        layout = check.choice("tactile_layout", a["tactile_layout"], TACTILE_LAYOUTS)
        frames = check.whole("frames", a["frames"], 1, MAX_FRAMES)
        dr = check.randomization(a["domain_randomization"], a["randomization"])
        suite = None
        if a["suite_split"] is not None:
            if dr is not None:
                raise config_error(
                    "suite_split", "not with domain_randomization: the suite's tracks vary"
                )
            suite = SuiteTracks.parse(a["suite_split"], a)
        elif a["suite_band_weights"] is not None:
            raise config_error("suite_band_weights", "only with suite_split (the bands are its)")
        ewrc = _ewrc_settings(a["ewrc"])
        full = _full_config(a)
        camera = full["camera"]
        return cls(
            track=track,
            action_mode=action_mode,
            tactile_layout=layout,
            frames=frames,
            domain_randomization=dr,
            speed_mm_s=float(full["trajectory"]["speed_mm_s"]),
            desired_force_n=float(full["task"]["desired_force_n"]),
            obs_mode=obs_mode,
            render_mode=a["render_mode"],
            config=full,
            config_json=config_json(full),
            force_source=_FORCE_SOURCE.get(obs_mode, "external"),
            image_shape=(3, int(camera["height_px"]), int(camera["width_px"])),
            ffpm_model=None if a["ffpm_model"] is None else os.fspath(a["ffpm_model"]),
            ewrc_json=None
            if ewrc is None or obs_mode != "ffpm_ewrc"
            else json.dumps(ewrc, allow_nan=False),
            suite_tracks=suite,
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
        if self.suite_tracks is not None:
            kwargs, episode_rng = self.suite_tracks.draw(rng)
            cfg = _full_config(kwargs)
            return cfg, config_json(cfg), int(episode_rng.integers(0, SEED_BOUND))
        if self.domain_randomization is not None:
            cfg = randomized_config(self.config, self.domain_randomization, rng)
            text: str | None = config_json(cfg)
        else:
            cfg, text = self.config, None
        return cfg, text, int(rng.integers(0, SEED_BOUND))

    def estimator(self) -> ExternalForceEstimator | None:
        """A registered Python estimator, or None (no estimator, or the built-in Rust one)."""
        if not self.uses_estimator:
            return None
        return make_registered_estimator(EstimatorContext(self.obs_mode, self.config, self.frames))

    def rust_estimator(self, num_envs: int, threads: int = 1) -> _core.FfpmEstimator | None:
        """The built-in Rust FFPM (+ EWRC) estimator, when this mode uses it, its batches split
        over ``threads`` lanes of one ONNX Runtime thread each."""
        if not self.uses_estimator or has_custom_estimator(self.obs_mode):
            return None
        from tactile_gym.ffpm_runtime import make_ffpm_estimator

        return make_ffpm_estimator(
            self.obs_mode, num_envs, self.ffpm_model, threads=threads, ewrc_json=self.ewrc_json
        )


def _ewrc_settings(value: object) -> dict[str, Any] | None:
    """``ewrc=`` checked for every mode (like ``ffpm_model``, only ``ffpm_ewrc`` uses it): its
    keys against the Rust EwrcConfig's here, its values' ranges by that config when the
    estimator is built."""
    ewrc = check.json_settings("ewrc", value)
    known = list(default_ewrc())
    unknown = sorted(set(ewrc or ()) - set(known))
    if unknown:
        raise config_error("ewrc", f"unknown EWRC setting(s) {unknown}; expected some of {known}")
    return ewrc


def _requested_config(a: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The default config with the arguments and then ``config=`` applied (unchecked ranges),
    and the argument the speed came from."""
    speed_from, speed = check.speed_mm_s(a["speed_pct"], a["speed_mm_s"])
    force = check.finite("desired_force_n", a["desired_force_n"], "a finite number of newtons")
    cfg = default_config()
    cfg["trajectory"]["kind"] = a["track"]
    cfg["trajectory"]["speed_mm_s"] = speed
    cfg["task"]["desired_force_n"] = force
    # The episode starts pressed to the desired force, as the paper's runs do.
    cfg["task"]["initial_force_n"] = force
    if a["roughness_rms_m"] is not None:
        cfg["plate"]["roughness_rms_m"] = check.finite("roughness_rms_m", a["roughness_rms_m"])
    if a["nut_positions_m"] is not None:
        cfg["nuts"]["nuts"] = check.nut_entries(a["nut_positions_m"])
    if a["config"] is not None:
        cfg = merge_config(cfg, a["config"])
    return cfg, speed_from


def _full_config(a: dict[str, Any]) -> dict[str, Any]:
    """The requested config, validated by Rust, every default filled in. A speed out of range
    is reported under the argument that set it."""
    cfg, speed_from = _requested_config(a)
    try:
        return validate_config(cfg)
    except ConfigError as err:
        if getattr(err, "field", None) != "trajectory.speed_mm_s" or (
            a["config"] is not None and "speed_mm_s" in a["config"].get("trajectory", {})
        ):
            raise
        raise _speed_error(speed_from, a[speed_from], str(err)) from None


def _speed_error(name: str, value: object, rust_message: str) -> ConfigError:
    """Rust's range error for ``trajectory.speed_mm_s``, restated for ``speed_pct`` in %."""
    reason = rust_message.split(": ", 1)[-1]
    if name == "speed_pct":
        bounds = re.search(r"\[([-+\d.e]+), ([-+\d.e]+)\]", reason)
        if bounds:
            lo, hi = (float(b) * 100.0 / _core.ROBOT_MAX_SPEED_MM_S for b in bounds.groups())
            reason = (
                f"{value} is outside the allowed range [{lo!r}, {hi!r}] % of "
                f"{_core.ROBOT_MAX_SPEED_MM_S:g} mm/s"
            )
    return config_error(name, reason)


class ParamsView:
    """What the single and the vector env tell about their arguments, from ``params``."""

    params: EnvParams
    obs_mode = Forwarded[str]("params")
    action_mode = Forwarded[str]("params")
    desired_force_n = Forwarded[float]("params")
    control_dt = Forwarded[float]("params")

    @property
    def obs_names(self) -> tuple[str, ...]:
        return OBS_NAMES


def state_obs(obs64: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
    """The Rust observation (float64, (..., 8)) clipped to the space's bounds, as float32."""
    # maximum/minimum, not np.clip: the same numbers at a third of the cost on 8 entries.
    return np.minimum(np.maximum(obs64, _LOW64), _HIGH64).astype(np.float32)
