"""One validation of the env config, in Rust, exposed through ``tactile_gym.config``: the full
normalised config back, or a ``ConfigError`` with ``.field``; numpy numbers accepted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_gym import _core
from tactile_gym.config import config_json, default_config, sensor_preset, validate_config
from tactile_gym.errors import ConfigError


def test_validate_config_fills_every_default() -> None:
    full = validate_config({"plate": {"roughness_rms_m": 2e-4}})
    want = default_config()
    want["plate"]["roughness_rms_m"] = 2e-4
    assert full == want
    assert validate_config({}) == default_config() == json.loads(_core.default_config_json())
    assert _core.Env.default_config_json() == _core.default_config_json()
    assert json.loads(_core.validate_config("{}")) == default_config()


def test_numpy_numbers_anywhere_in_the_config_are_accepted() -> None:
    cfg = {
        "plate": {"roughness_rms_m": np.float32(1e-4), "surface_seed": np.int64(3)},
        "nuts": {"nuts": [{"position_m": np.array([0.05, 0.0]), "yaw_rad": np.float64(0.1)}]},
        "camera": {"width_px": np.uint16(64)},
        "task": {"desired_force_n": np.float16(2.5)},
    }
    full = validate_config(cfg)
    assert full["plate"]["roughness_rms_m"] == float(np.float32(1e-4))
    assert full["plate"]["surface_seed"] == 3
    assert full["nuts"]["nuts"][0]["position_m"] == [0.05, 0.0]
    assert full["task"]["desired_force_n"] == 2.5
    # The env builds from the same JSON.
    assert json.loads(_core.Env(config_json(cfg)).config_json()) == full


@pytest.mark.parametrize(
    ("cfg", "field", "match"),
    [
        ({"plate": {"roughness_rms_m": np.float32("nan")}}, "plate.roughness_rms_m", "not finite"),
        (
            {"nuts": {"nuts": [{"position_m": [0.0, float("inf")]}]}},
            "nuts.nuts[0].position_m[1]",
            "finite",
        ),
        ({"plate": {"cell_m": 1.0}}, "plate.cell_m", "outside the allowed range"),
        ({"plate": {"colour": 1}}, "plate.colour", "unknown field"),
        ({"camera": {"width_px": object()}}, "camera.width_px", "expected a number"),
        ({"rates": {"control_hz": 300}}, "rates.control_hz", "must divide"),
        ({1: 2}, "config", "keys must be strings"),
    ],
)
def test_bad_configs_name_the_field(cfg: dict, field: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        validate_config(cfg)
    assert err.value.field == field  # type: ignore[attr-defined]


def test_a_non_dict_config_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="expected a dict") as err:
        validate_config([1])  # type: ignore[arg-type]
    assert err.value.field == "config"  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="JSON object") as err:
        _core.validate_config("[1]")
    assert err.value.field == "config"  # type: ignore[attr-defined]


def _skin(**memory: object) -> dict:
    return {"tactip": {"skin_memory": memory}}


@pytest.mark.parametrize(
    ("cfg", "field", "match"),
    [
        (
            _skin(branches=[{"share": -0.1, "time_s": 0.1}]),
            "tactip.skin_memory.branches[0].share",
            "outside",
        ),
        (
            _skin(branches=[{"share": 0.1, "time_s": 0.0}]),
            "tactip.skin_memory.branches[0].time_s",
            "outside",
        ),
        (
            _skin(branches=[{"share": 0.1, "time_s": 0.1}, {"share": 0.1, "time_s": float("inf")}]),
            "tactip.skin_memory.branches[1].time_s",
            "not finite",
        ),
        (_skin(branches=[{"share": 0.5, "time_s": 0.1}] * 2), "tactip.skin_memory.branches", "sum"),
        (
            _skin(branches=[{"share": 0.1, "time_s": 0.1}] * 4),
            "tactip.skin_memory.branches",
            "at most",
        ),
        (_skin(branches=[{"share": 0.1}]), "tactip.skin_memory.branches[0]", "time_s"),
        (
            _skin(branches=[{"share": 0.1, "time_s": 1, "tau": 2}]),
            "tactip.skin_memory.branches[0].tau",
            "unknown field",
        ),
        (_skin(unload_slowdown=0.5), "tactip.skin_memory.unload_slowdown", "outside"),
        (_skin(shear_creep_share=1.5), "tactip.skin_memory.shear_creep_share", "outside"),
        (_skin(shear_creep_length_m=0.0), "tactip.skin_memory.shear_creep_length_m", "outside"),
        (_skin(shear_creep_relax_s=-1.0), "tactip.skin_memory.shear_creep_relax_s", "outside"),
        (_skin(pin_natural_hz=0.5), "tactip.skin_memory.pin_natural_hz", "outside"),
        (_skin(pin_natural_hz=float("nan")), "tactip.skin_memory.pin_natural_hz", "finite"),
        (_skin(pin_damping_ratio=1.0), "tactip.skin_memory.pin_damping_ratio", "outside"),
        (_skin(lag_s=1.0), "tactip.skin_memory.lag_s", "unknown field"),
        ({"tactip": {"skin_lag_s": 2.0}}, "tactip.skin_lag_s", "outside"),
        (
            {"tactip": {"drift": {"temperature_std_k": -1.0}}},
            "tactip.drift.temperature_std_k",
            "outside",
        ),
        (
            {"tactip": {"drift": {"temperature_time_s": 0.0}}},
            "tactip.drift.temperature_time_s",
            "outside",
        ),
        (
            {"tactip": {"drift": {"temperature_bound_k": 30.0}}},
            "tactip.drift.temperature_bound_k",
            "outside",
        ),
        ({"tactip": {"drift": {"gain_per_k": 0.2}}}, "tactip.drift.gain_per_k", "outside"),
        (
            {"tactip": {"drift": {"gain_per_k": 0.09, "temperature_bound_k": 10.0}}},
            "tactip.drift.gain_per_k",
            "50 %",
        ),
        ({"tactip": {"drift": {"humidity": 0.5}}}, "tactip.drift.humidity", "unknown field"),
    ],
)
def test_bad_skin_memory_and_drift_name_the_field(cfg: dict, field: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        validate_config(cfg)
    assert err.value.field == field  # type: ignore[attr-defined]


def test_tactip_v3_is_v2_with_a_slower_fast_visible_term() -> None:
    from tactile_gym.config import SENSOR_PRESETS, deep_merge

    v2, v3 = sensor_preset("tactip-v2"), sensor_preset("tactip-v3")
    assert (v2["tactip"]["skin_lag_s"], v3["tactip"]["skin_lag_s"]) == (0.03, 0.1)
    assert deep_merge(v2, {"tactip": {"skin_lag_s": 0.1}}) == v3
    assert SENSOR_PRESETS == ("tactip-v1", "tactip-v2", "tactip-v3")
    assert validate_config(v3)["tactip"]["skin_lag_s"] == 0.1


def test_skin_memory_and_drift_defaults_and_overrides_round_trip() -> None:
    tactip = validate_config(sensor_preset("tactip-v2"))["tactip"]
    assert tactip["skin_lag_s"] == 0.03
    assert 0 < sum(b["share"] for b in tactip["skin_memory"]["branches"]) <= 0.95
    off = {"branches": [], "unload_slowdown": 1.0, "pin_natural_hz": 0.0, "shear_creep_share": 0.0}
    full = validate_config({"tactip": {"skin_memory": off, "drift": {"temperature_std_k": 0.0}}})
    assert full["tactip"]["skin_memory"]["branches"] == []
    assert full["tactip"]["skin_memory"]["pin_natural_hz"] == 0.0
    assert full["tactip"]["drift"]["temperature_std_k"] == 0.0
