"""Bad input raises the project's errors, naming the problem, and changes nothing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import tactile_gym
from conftest import same
from tactile_gym import _core
from tactile_gym.envs import TactileForceEnv
from tactile_gym.errors import (
    ActionError,
    ConfigError,
    ModelError,
    OutOfMemoryError,
    StateError,
    TactileGymError,
)


def test_exception_tree() -> None:
    assert issubclass(TactileGymError, Exception)
    for cls in (ConfigError, ActionError, ModelError, StateError, OutOfMemoryError):
        assert issubclass(cls, TactileGymError)
    assert issubclass(ConfigError, ValueError) and issubclass(ActionError, ValueError)
    assert issubclass(StateError, RuntimeError)
    assert issubclass(OutOfMemoryError, MemoryError)
    assert tactile_gym.ConfigError is _core.ConfigError is ConfigError
    assert ConfigError.__module__ == "tactile_gym"


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.array([np.nan], np.float32), "(?i)nan"),
        (np.array([np.inf], np.float32), "inf"),
        (np.zeros((2,), np.float32), r"shape \(2,\)"),
        (np.zeros((1, 1), np.float32), r"shape \(1, 1\)"),
        ("up", "str"),
        (np.array(["a"]), "dtype"),
    ],
)
def test_bad_action_raises_and_changes_nothing(action: object, match: str) -> None:
    a, b = TactileForceEnv(obs_mode="ft"), TactileForceEnv(obs_mode="ft")
    a.reset(seed=0)
    b.reset(seed=0)
    with pytest.raises(ActionError, match=match):
        a.step(action)
    step = np.array([0.1], np.float32)
    assert same(a.step(step)[0], b.step(step)[0])


def test_step_before_reset() -> None:
    env = TactileForceEnv()
    with pytest.raises(StateError, match="reset"):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(StateError):
        _core.Env().step(0.0)


def test_step_after_the_episode_ended() -> None:
    env = TactileForceEnv(speed_pct=10, config={"trajectory": {"line_length_m": 0.02}})
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(1, np.float32))
        done = term or trunc
    with pytest.raises(StateError):
        env.step(np.zeros(1, np.float32))


@pytest.mark.parametrize(
    ("kwargs", "field", "match"),
    [
        ({"obs_mode": "camera"}, "obs_mode", "'camera' is not one of"),
        ({"action_mode": "torque"}, "action_mode", "torque"),
        ({"speed_pct": 31.0}, "speed_pct", r"outside the allowed range \[0.1, 30.0\]"),
        ({"speed_pct": 0.05}, "speed_pct", "outside"),
        ({"speed_pct": float("nan")}, "speed_pct", "not finite"),
        ({"speed_mm_s": 500.0}, "speed_mm_s", "outside"),
        ({"speed_pct": 2.0, "speed_mm_s": 20.0}, "speed_pct", "not both"),
        ({"frames": 0}, "frames", "outside"),
        ({"track": "zigzag"}, "track", "zigzag"),
        ({"tactile_layout": "hwc"}, "tactile_layout", "hwc"),
        (
            {"desired_force_n": 50.0},
            "task.desired_force_n",
            r"outside the allowed range \[0.1, 10\]",
        ),
        ({"roughness_rms_m": 0.01}, "plate.roughness_rms_m", "outside"),
        ({"nut_positions_m": [(5.0, 0.0)]}, "nuts.nuts[0].position_m[0]", "outside"),
        (
            {"config": {"plate": {"roughnes_rms_m": 1e-4}}},
            "plate.roughnes_rms_m",
            "unknown config key",
        ),
        ({"config": {"bogus": 1}}, "bogus", "unknown config key"),
        ({"config": {"plate": 3}}, "plate", "section"),
        ({"config": {"camera": {"width_px": 1000}}}, "camera.width_px", r"1000 is outside"),
        ({"config": {"task": {"safety_force_n": "high"}}}, "task.safety_force_n", "invalid type"),
        (
            {"config": {"nuts": {"nuts": [{"position_m": [0.0, 0.0], "height": 1}]}}},
            "nuts.nuts[0].height",
            "unknown field",
        ),
        ({"config": {"rates": {"control_hz": 300}}}, "rates.control_hz", "must divide"),
    ],
)
def test_bad_config_names_the_field(kwargs: dict[str, object], field: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        TactileForceEnv(**kwargs)  # type: ignore[arg-type]
    assert field in str(err.value)
    assert err.value.field == field  # type: ignore[attr-defined]


def test_bad_config_through_make_and_vector() -> None:
    with pytest.raises(ConfigError, match="obs_mode"):
        gym.make("tactile_gym/NutTrack-v0", obs_mode="sonar")
    with pytest.raises(ConfigError, match="speed_pct"):
        gym.make_vec(
            "tactile_gym/CircleSlide-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            speed_pct=99,
        )
    with pytest.raises(ConfigError, match="num_envs"):
        gym.make_vec("tactile_gym/NutTrack-v0", num_envs=0, vectorization_mode="vector_entry_point")


def test_core_errors() -> None:
    with pytest.raises(ConfigError, match="not valid JSON"):
        _core.Env("{")
    with pytest.raises(ConfigError, match="force_source"):
        _core.Env(None, "sonar")
    with pytest.raises(ConfigError, match="controller"):
        _core.Controller("bang-bang")
    with pytest.raises(ActionError):
        _core.Env().set_external_estimate([float("nan"), 0.0, 0.0])


def test_a_rust_panic_is_a_tactile_gym_error() -> None:
    # Not pyo3's PanicException (a BaseException that `except Exception` would miss).
    with pytest.raises(TactileGymError, match="internal error.*boom") as err:
        _core._test_panic("boom")
    assert type(err.value) is TactileGymError
