"""One validation of the env config, in Rust, exposed through ``tactile_gym.config``: the full
normalised config back, or a ``ConfigError`` with ``.field``; numpy numbers accepted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_gym import _core
from tactile_gym.config import config_json, default_config, validate_config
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
