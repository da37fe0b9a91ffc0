"""The Rust env's config as a Python dict: defaults, checked overrides, and domain randomisation.

The config is one JSON object: the scene's sections (``plate``, ``nuts``, ``trajectory``,
``tactip``, ``robot``, ``ft``, ``camera``, ``rates``) and ``task``; every value is in SI units
unless its name says otherwise (``speed_mm_s``, ``*_hz``, ``*_px``). ``default_config()`` lists
every key with the paper's defaults. Validation happens once, in Rust: :func:`validate_config`
hands a dict to it (numpy numbers accepted) and returns the full, checked config, or raises
``ConfigError`` whose ``.field`` names the bad value.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from functools import cache
from typing import Any

import numpy as np

from tactile_gym import _core
from tactile_gym.errors import config_error

__all__ = [
    "PAPER_SPEEDS_MM_S",
    "PAPER_SPEEDS_PCT",
    "ROBOT_MAX_SPEED_MM_S",
    "SENSOR_PRESETS",
    "DomainRandomization",
    "config_json",
    "deep_merge",
    "default_config",
    "default_ewrc",
    "merge_config",
    "randomized_config",
    "sensor_preset",
    "speed_mm_s_from",
    "validate_config",
]

#: The robot's top tangential speed, to which ``speed_pct`` refers.
ROBOT_MAX_SPEED_MM_S: float = float(_core.ROBOT_MAX_SPEED_MM_S)
#: The sensor builds :func:`sensor_preset` knows; the first is the default.
SENSOR_PRESETS: tuple[str, ...] = tuple(_core.SENSOR_PRESETS)
SPEED_PCT_RANGE = (0.1, 30.0)
#: The paper's four sliding speeds (Tables II and III): 20, 50, 100 and 150 mm/s, as % of
#: :data:`ROBOT_MAX_SPEED_MM_S`; the default of every study that sweeps speed.
PAPER_SPEEDS_PCT: tuple[float, ...] = (2.0, 5.0, 10.0, 15.0)
PAPER_SPEEDS_MM_S: tuple[float, ...] = tuple(
    v * ROBOT_MAX_SPEED_MM_S / 100 for v in PAPER_SPEEDS_PCT
)
SPEED_MM_S_RANGE = (1.0, 300.0)


@cache
def _default_config_json() -> str:
    return _core.default_config_json()


def default_config() -> dict[str, Any]:
    """A fresh copy of the full default config (every key)."""
    return json.loads(_default_config_json())


def sensor_preset(name: str) -> dict[str, Any]:
    """The config sections of sensor build ``name``, to pass as (or merge into) ``config``:
    ``"tactip-v1"``, the default (the skin and camera the shipped FFPM was trained on),
    ``"tactip-v2"`` (skin memory, gel-temperature and LED drift: docs/skin_memory.md) or
    ``"tactip-v3"`` (v2 with its fast visible term at 0.1 s instead of 0.03 s: the build on which
    a single frame loses the force at speed, as in the paper's Fig. 1c). Only the images
    change; the force and the F/T never do. An unknown name raises ``ConfigError``.

    >>> env = gymnasium.make("tactile_gym/NutTrack-v0", obs_mode="image",
    ...                      config=sensor_preset("tactip-v2"))  # doctest: +SKIP
    """
    return json.loads(_core.sensor_preset_json(name))


@cache
def _default_ewrc_json() -> str:
    return _core.default_ewrc_json()


def default_ewrc() -> dict[str, Any]:
    """A fresh copy of the Rust EWRC defaults (``ffpm::EwrcConfig::default()``)."""
    return json.loads(_default_ewrc_json())


def _plain(value: object, path: str) -> Any:
    """``value`` as plain JSON types: numpy scalars become Python numbers, arrays and tuples
    lists; a non-finite number or a type JSON cannot hold raises ``ConfigError`` at ``path``."""
    if isinstance(value, Mapping):
        out = {}
        for key, v in value.items():
            if not isinstance(key, str):
                raise config_error(path or "config", f"keys must be strings, got {key!r}")
            out[key] = _plain(v, f"{path}.{key}" if path else key)
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise config_error(path or "config", f"{value} is not finite")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise config_error(
        path or "config",
        f"expected a number, string, list or dict, got {type(value).__name__} {value!r}",
    )


def config_json(cfg: Mapping[str, Any]) -> str:
    """``cfg`` as compact JSON for the Rust side (numpy numbers and arrays accepted; NaN,
    infinity or a value JSON cannot hold raise ``ConfigError`` naming its dotted path)."""
    return json.dumps(_plain(cfg, ""), separators=(",", ":"), allow_nan=False)


def validate_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """``cfg`` (missing keys: the defaults) checked by the Rust side and returned in full, every
    key filled; a bad, unknown or inconsistent value raises ``ConfigError`` whose ``.field``
    is its dotted path. The one validation of an env config; no env is built."""
    if not isinstance(cfg, Mapping):
        raise config_error("config", f"expected a dict, got {type(cfg).__name__}")
    return json.loads(_core.validate_config(config_json(cfg)))


def merge_config(
    base: dict[str, Any], overrides: Mapping[str, Any], _path: str = ""
) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, section by section (lists are replaced whole).

    A key that ``base`` does not have raises ``ConfigError`` naming its dotted path; the values
    themselves are checked by the Rust side when the env is built.
    """
    if not isinstance(overrides, Mapping):
        raise config_error(
            _path.rstrip(".") or "config", f"expected a dict, got {type(overrides).__name__}"
        )
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        path = f"{_path}{key}"
        if not isinstance(key, str) or key not in out:
            known = ", ".join(sorted(out)) if out else "none"
            raise config_error(path, f"unknown config key (known keys here: {known})")
        if isinstance(out[key], dict) and isinstance(value, Mapping):
            out[key] = merge_config(out[key], value, f"{path}.")
        elif isinstance(out[key], dict):
            raise config_error(path, f"is a section; expected a dict, got {type(value).__name__}")
        else:
            out[key] = copy.deepcopy(value)
    return out


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in, recursively for nested dicts (neither is modified).

    Unlike :func:`merge_config` it accepts new keys: it is the one merge for hyperparameter
    files, dataset manifests and policy cards, whose keys are not the env config's.
    """
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise config_error(name, f"expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise config_error(name, f"{v} is not finite")
    return v


def speed_mm_s_from(speed_pct: float | None, speed_mm_s: float | None) -> float:
    """The tangential speed in mm/s from at most one of the two spellings (default: 2 %)."""
    if speed_pct is not None and speed_mm_s is not None:
        raise config_error("speed_pct", "give speed_pct or speed_mm_s, not both")
    if speed_mm_s is not None:
        v = _finite("speed_mm_s", speed_mm_s)
        lo, hi = SPEED_MM_S_RANGE
        if not lo <= v <= hi:
            raise config_error("speed_mm_s", f"{v} is outside the allowed range [{lo}, {hi}] mm/s")
        return v
    pct = 2.0 if speed_pct is None else _finite("speed_pct", speed_pct)
    lo, hi = SPEED_PCT_RANGE
    if not lo <= pct <= hi:
        raise config_error(
            "speed_pct",
            f"{pct} is outside the allowed range [{lo}, {hi}] % of {ROBOT_MAX_SPEED_MM_S:g} mm/s",
        )
    return pct * ROBOT_MAX_SPEED_MM_S / 100.0


@dataclass(frozen=True)
class DomainRandomization:
    """What changes per reset when domain randomisation is on; each is a uniform range.

    All draws come from the env's ``np_random``, so a reset seed fixes them. A ``None`` range
    leaves that quantity at its configured value.

    Besides the task (speed, nuts, plate, F/T noise), each reset draws a new sensor unit: the
    skin's stiffness and the camera's build (``camera.unit``: pin jitter, focal length,
    principal point, tilt and offset of the camera, radial distortion, the LED ring). These
    ranges are assumptions (``camera.unit``'s Rust docs give their grounds); the stiffness's
    +-15 % is the unit-to-unit spread the project's issue 16 asks for.
    """

    #: Tangential speed, mm/s (the paper's 20-150 mm/s).
    speed_mm_s: tuple[float, float] | None = (20.0, 150.0)
    #: Offset of each nut from its configured centre along the track (x) and across it (y), m.
    nut_jitter_m: tuple[float, float] | None = (0.01, 0.002)
    #: Nut rotation about the plate normal, rad.
    nut_yaw_rad: tuple[float, float] | None = (0.0, math.pi / 3.0)
    #: RMS roughness of the plate, m.
    roughness_rms_m: tuple[float, float] | None = (0.5e-4, 2.0e-4)
    #: Gaussian noise of the F/T sensor, N.
    ft_noise_std_n: tuple[float, float] | None = (0.01, 0.04)
    #: A new plate surface every reset (else the configured ``plate.surface_seed``).
    new_surface: bool = True
    #: Skin stiffness, as a factor on ``tactip.calib_force_n`` (the force of the calibration
    #: press that the elastomer's pressure law is scaled to; the shear stiffness's load
    #: dependence is normalised by it too). Nothing else randomises it.
    skin_stiffness_scale: tuple[float, float] | None = (0.85, 1.15)
    #: ``camera.unit.pin_jitter_per_pitch`` (a new ``pin_jitter_seed`` with it).
    pin_jitter_per_pitch: tuple[float, float] | None = (0.0, 0.08)
    #: ``camera.unit.focal_scale``.
    focal_scale: tuple[float, float] | None = (0.95, 1.05)
    #: Each of ``camera.unit.principal_point_offset`` (fraction of the image).
    principal_point_offset: tuple[float, float] | None = (-0.02, 0.02)
    #: Each of ``camera.unit.tilt_rad``.
    camera_tilt_rad: tuple[float, float] | None = (-0.02, 0.02)
    #: Each of ``camera.unit.offset_m`` (x, y and z), m.
    camera_offset_m: tuple[float, float] | None = (-5.0e-4, 5.0e-4)
    #: ``camera.unit.radial_k1`` and ``radial_k2``.
    radial_k1: tuple[float, float] | None = (-0.05, 0.05)
    radial_k2: tuple[float, float] | None = (-0.02, 0.02)
    #: ``camera.unit.led_nonuniformity`` (its bright side uniform around the ring with it).
    led_nonuniformity: tuple[float, float] | None = (0.0, 0.15)

    def check(self) -> None:
        for f in fields(self):
            r = getattr(self, f.name)
            if f.name in ("nut_jitter_m", "new_surface") or r is None:
                continue
            lo, hi = (_finite(f"randomization.{f.name}", v) for v in r)
            if lo > hi:
                raise config_error(f"randomization.{f.name}", f"range ({lo}, {hi}) has low > high")
        if self.nut_jitter_m is not None:
            for v in self.nut_jitter_m:
                if _finite("randomization.nut_jitter_m", v) < 0:
                    raise config_error("randomization.nut_jitter_m", "jitter must be >= 0")


#: Salt of the sensor unit's draws (a stream of its own; see ``randomized_config``).
_UNIT_STREAM = 16


def randomized_config(
    base: dict[str, Any], dr: DomainRandomization, rng: np.random.Generator
) -> dict[str, Any]:
    """One draw of ``dr`` applied to ``base``; always draws the same numbers in the same order.

    The sensor unit (stiffness, camera build) is drawn from a stream of its own, seeded by the
    plate-seed draw, so ``rng`` draws exactly what it drew before units were randomised: the
    task of a seeded episode, and the Rust seed drawn after it, are unchanged.
    """
    cfg = copy.deepcopy(base)

    def draw(r: tuple[float, float] | None, current: float) -> float:
        u = float(rng.uniform(0.0, 1.0))  # drawn even when unused, so the stream never shifts
        return current if r is None else r[0] + u * (r[1] - r[0])

    cfg["trajectory"]["speed_mm_s"] = draw(dr.speed_mm_s, cfg["trajectory"]["speed_mm_s"])
    cfg["plate"]["roughness_rms_m"] = draw(dr.roughness_rms_m, cfg["plate"]["roughness_rms_m"])
    cfg["ft"]["noise_std_n"] = draw(dr.ft_noise_std_n, cfg["ft"]["noise_std_n"])
    surface_seed = int(rng.integers(0, 2**62))
    if dr.new_surface:
        cfg["plate"]["surface_seed"] = surface_seed
    jx, jy = dr.nut_jitter_m if dr.nut_jitter_m is not None else (0.0, 0.0)
    half_len = cfg["plate"]["length_m"] / 2.0 - 0.02
    half_wid = cfg["plate"]["width_m"] / 2.0 - 0.02
    for nut in cfg["nuts"]["nuts"]:
        dx, dy = rng.uniform(-1.0, 1.0, size=2)
        x, y = nut["position_m"]
        nut["position_m"] = [
            float(np.clip(x + dx * jx, -half_len, half_len)),
            float(np.clip(y + dy * jy, -half_wid, half_wid)),
        ]
        nut["yaw_rad"] = draw(dr.nut_yaw_rad, nut["yaw_rad"])
    _draw_unit(cfg, dr, np.random.default_rng([surface_seed, _UNIT_STREAM]))
    return cfg


def _draw_unit(cfg: dict[str, Any], dr: DomainRandomization, rng: np.random.Generator) -> None:
    """A new sensor unit into ``cfg``: skin stiffness and ``camera.unit`` (always 15 draws)."""
    u = rng.uniform(0.0, 1.0, size=13)
    jitter_seed = int(rng.integers(0, 2**62))
    bright_side = float(rng.uniform(0.0, 2.0 * math.pi))

    def pick(r: tuple[float, float] | None, k: int, current: float) -> float:
        return current if r is None else float(r[0] + u[k] * (r[1] - r[0]))

    tactip, unit = cfg["tactip"], cfg["camera"]["unit"]
    scale = pick(dr.skin_stiffness_scale, 0, 1.0)
    tactip["calib_force_n"] = tactip["calib_force_n"] * scale
    unit["pin_jitter_per_pitch"] = pick(dr.pin_jitter_per_pitch, 1, unit["pin_jitter_per_pitch"])
    if dr.pin_jitter_per_pitch is not None:
        unit["pin_jitter_seed"] = jitter_seed
    unit["focal_scale"] = pick(dr.focal_scale, 2, unit["focal_scale"])
    for i in range(2):
        offset = unit["principal_point_offset"]
        offset[i] = pick(dr.principal_point_offset, 3 + i, offset[i])
        unit["tilt_rad"][i] = pick(dr.camera_tilt_rad, 5 + i, unit["tilt_rad"][i])
    for i in range(3):
        unit["offset_m"][i] = pick(dr.camera_offset_m, 7 + i, unit["offset_m"][i])
    unit["radial_k1"] = pick(dr.radial_k1, 10, unit["radial_k1"])
    unit["radial_k2"] = pick(dr.radial_k2, 11, unit["radial_k2"])
    unit["led_nonuniformity"] = pick(dr.led_nonuniformity, 12, unit["led_nonuniformity"])
    if dr.led_nonuniformity is not None:
        unit["led_bright_side_rad"] = bright_side


def nuts_at(positions_m: Sequence[Sequence[float]]) -> list[dict[str, Any]]:
    """The ``nuts.nuts`` list for nuts centred at ``positions_m`` [(x, y), ...]."""
    out = []
    for i, p in enumerate(positions_m):
        if len(p) != 2:
            raise config_error(f"nut_positions_m[{i}]", f"expected (x, y), got {p!r}")
        out.append(
            {
                "position_m": [
                    _finite(f"nut_positions_m[{i}][0]", p[0]),
                    _finite(f"nut_positions_m[{i}][1]", p[1]),
                ],
                "yaw_rad": 0.0,
            }
        )
    return out
