"""Hostile input to the envs (issue 15, env side): each case is a project error naming the
argument, never a TypeError/ValueError from deep inside, and nothing is stepped."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import pytest

import tactile_gym  # noqa: F401
from conftest import race
from tactile_gym import estimators
from tactile_gym.envs import CircleSlideEnv, TactileForceEnv
from tactile_gym.errors import ActionError, ConfigError, ModelError, StateError
from tactile_gym.vector import TactileForceVectorEnv


def _field(err: pytest.ExceptionInfo[ConfigError]) -> str:
    return str(getattr(err.value, "field", ""))


@pytest.mark.parametrize(
    ("value", "field"),
    [
        (5, "nut_positions_m"),
        (2.5, "nut_positions_m"),
        ("0.1,0.0", "nut_positions_m"),
        (np.array(5.0), "nut_positions_m"),
        ({"x": 0.1, "y": 0.0}, "nut_positions_m"),
        ([5, 6], "nut_positions_m[0]"),
        ([(0.0, 0.0, 0.0)], "nut_positions_m[0]"),
        ([["ab"]], "nut_positions_m[0]"),
        ([(0.0, "x")], "nut_positions_m[0][1]"),
        ([(0.0, [0.0])], "nut_positions_m[0][1]"),
        ([(float("nan"), 0.0)], "nut_positions_m[0][0]"),
        ([(0.0, np.inf)], "nut_positions_m[0][1]"),
        ([(True, 0.0)], "nut_positions_m[0][0]"),
    ],
)
def test_bad_nut_positions_are_config_errors_naming_them(value: Any, field: str) -> None:
    with pytest.raises(ConfigError, match=r"nut_positions_m") as err:
        TactileForceEnv(nut_positions_m=value)
    assert _field(err) == field


def test_good_nut_positions_in_any_sequence_type() -> None:
    def nuts(value: Any) -> list[dict[str, Any]]:
        return list(TactileForceEnv(nut_positions_m=value).params.config["nuts"]["nuts"])

    ref = nuts([(0.01, 0.0)])
    assert ref[0]["position_m"] == [0.01, 0.0]
    assert nuts([[0.01, 0.0]]) == nuts(np.array([[0.01, 0.0]])) == nuts(((0.01, np.int64(0)),))
    assert nuts([[0.01, 0.0]]) == ref
    assert nuts([]) == []


def test_numpy_scalar_kwargs_are_accepted() -> None:
    a = TactileForceEnv(roughness_rms_m=np.float32(1e-4), desired_force_n=np.float64(2.0))
    b = TactileForceEnv(roughness_rms_m=float(np.float32(1e-4)), desired_force_n=2.0)
    assert a.params.config == b.params.config


def test_unknown_argument_is_refused_naming_it() -> None:
    with pytest.raises(ConfigError, match="speed_pc") as err:
        TactileForceEnv(speed_pc=5)  # type: ignore[call-arg]
    assert _field(err) == "speed_pc"
    with pytest.raises(ConfigError, match="thread"):
        TactileForceVectorEnv(2, thread=1)  # type: ignore[call-arg]


@pytest.mark.parametrize(
    ("kwargs", "field", "match"),
    [
        ({"speed_pct": 31.0}, "speed_pct", r"31.0 is outside the allowed range \[0.1, 30.0\] %"),
        ({"speed_pct": "fast"}, "speed_pct", "expected a finite number"),
        ({"speed_mm_s": 500.0}, "speed_mm_s", r"outside the allowed range \[1, 300\]"),
        # Set through config=, the Rust field is named.
        ({"config": {"trajectory": {"speed_mm_s": 500.0}}}, "trajectory.speed_mm_s", "500"),
        ({"desired_force_n": "2"}, "desired_force_n", "newtons"),
        ({"frames": 2.0}, "frames", "whole number"),
        ({"domain_randomization": 1}, "domain_randomization", "True or False"),
        ({"randomization": {"speed_mm_s": (1, 2)}}, "randomization", "DomainRandomization"),
        ({"roughness_rms_m": "rough"}, "roughness_rms_m", "finite number"),
        ({"render_mode": "humane"}, "render_mode", "'rgb_array', 'human'"),
        ({"render_mode": 1}, "render_mode", "'rgb_array', 'human'"),
    ],
)
def test_bad_kwargs_name_the_argument(kwargs: dict[str, Any], field: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        TactileForceEnv(**kwargs)
    assert _field(err) == field


@pytest.mark.parametrize(
    ("num_envs", "kwargs", "field"),
    [
        (0, {}, "num_envs"),
        (-1, {}, "num_envs"),
        (5000, {}, "num_envs"),
        ("2", {}, "num_envs"),
        (2.0, {}, "num_envs"),
        (2, {"threads": -1}, "threads"),
        (2, {"threads": "all"}, "threads"),
        (2, {"autoreset_mode": "sometimes"}, "autoreset_mode"),
        (2, {"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_vector_kwargs_name_the_argument(
    num_envs: Any, kwargs: dict[str, Any], field: str
) -> None:
    with pytest.raises(ConfigError, match=field) as err:
        TactileForceVectorEnv(num_envs, **kwargs)
    assert _field(err) == field


def test_vector_refuses_human_listing_its_modes() -> None:
    with pytest.raises(ConfigError, match="'rgb_array'"):
        gym.make_vec(
            "tactile_gym/NutTrack-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            render_mode="human",
        )


@pytest.mark.parametrize("seed", [-1, "abc", 1.5, [0, -3]])
def test_bad_seeds_are_config_errors(seed: Any) -> None:
    with pytest.raises(ConfigError, match="seed"):
        TactileForceVectorEnv(2).reset(seed=seed)
    if not isinstance(seed, list):
        with pytest.raises(ConfigError, match="seed"):
            TactileForceEnv().reset(seed=seed)


def test_vector_step_with_the_wrong_batch_is_an_action_error() -> None:
    venv = TactileForceVectorEnv(2)
    venv.reset(seed=0)
    with pytest.raises(ActionError, match=r"shape \(3, 1\); expected \(2, 1\)"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ActionError, match="not an array of shape"):
        venv.step([[0.0], [0.0, 1.0]])


def test_sb3_step_with_the_wrong_batch_is_an_action_error() -> None:
    pytest.importorskip("stable_baselines3")
    from tactile_gym.sb3 import TactileForceSB3VecEnv

    venv = TactileForceSB3VecEnv(num_envs=2)
    venv.reset()
    before = venv.venv.core.observations().copy()
    with pytest.raises(ActionError, match=r"shape \(3, 1\); expected \(2, 1\)"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ActionError, match=r"shape \(2, 2\); expected \(2, 1\)"):
        venv.step_async(np.zeros((2, 2)))
    with pytest.raises(ActionError, match="dtype"):
        venv.step_async(np.array([["a"], ["b"]]))
    np.testing.assert_array_equal(venv.venv.core.observations(), before)
    venv.step(np.zeros((2, 1), np.float32))  # the env still steps after the refusals
    with pytest.raises(ConfigError, match="env_id"):
        TactileForceSB3VecEnv("NoSuchEnv-v0")
    with pytest.raises(ConfigError, match="env_id"):
        TactileForceSB3VecEnv("CartPole-v1")


@pytest.mark.parametrize("env_id", tactile_gym.ENV_IDS)
def test_human_render_draws_a_matplotlib_window(env_id: str) -> None:
    env = gym.make(env_id, render_mode="human", speed_pct=10)
    assert env.unwrapped.render_mode == "human"  # native: Gymnasium's pygame wrapper is not used
    figures = set(plt.get_fignums())
    env.reset(seed=0)
    (fig_num,) = set(plt.get_fignums()) - figures
    image = plt.figure(fig_num).axes[0].images[0]
    first = np.array(image.get_array())
    for _ in range(8):
        env.step(np.zeros(1, np.float32))
    assert env.render() is None  # human mode draws, it does not return the picture
    now = np.array(image.get_array())
    assert now.shape == (256, 640, 3) and not np.array_equal(now, first)
    env.close()
    assert fig_num not in plt.get_fignums()


def test_human_and_rgb_array_give_the_same_trajectory() -> None:
    a, b = CircleSlideEnv(render_mode="human"), CircleSlideEnv(render_mode="rgb_array")
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    np.testing.assert_array_equal(oa, ob)
    for _ in range(5):
        np.testing.assert_array_equal(
            a.step(np.full(1, 0.1, np.float32))[0], b.step(np.full(1, 0.1, np.float32))[0]
        )
    a.close()


class _Says:
    def __init__(self, value: Any) -> None:
        self.value = value

    def reset(self, frame: np.ndarray, wrench: np.ndarray) -> Any:
        return [0.0, 0.0, 1.0]

    def update(self, frame: np.ndarray, wrench: np.ndarray) -> Any:
        return self.value


@pytest.mark.parametrize("value", ["2 N", [1.0, 2.0], [0.0, 0.0, float("nan")], None, {"fz": 1}])
def test_an_estimator_returning_garbage_is_a_model_error(
    monkeypatch: pytest.MonkeyPatch, value: Any
) -> None:
    monkeypatch.setitem(estimators._FACTORIES, "ffpm", lambda ctx: _Says(value))
    env = TactileForceEnv(obs_mode="ffpm")
    env.reset(seed=0)
    with pytest.raises(ModelError, match="three finite numbers"):
        for _ in range(8):
            env.step(np.zeros(1, np.float32))


def test_a_factory_returning_no_estimator_is_a_config_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(estimators._FACTORIES, "ffpm", lambda ctx: object())
    with pytest.raises(ConfigError, match="ExternalForceEstimator") as err:
        TactileForceEnv(obs_mode="ffpm")
    assert _field(err) == "obs_mode"


def test_one_vector_env_from_two_threads_is_a_state_error() -> None:
    venv = TactileForceVectorEnv(64, obs_mode="ft", threads=2)
    venv.reset(seed=0)
    errors = race(lambda: venv.step(np.zeros((64, 1), np.float32)))
    assert errors, "two threads stepped one env at once without a word"
    assert all(isinstance(e, StateError) and "not thread-safe" in str(e) for e in errors), errors


def test_one_env_from_two_threads_is_a_state_error() -> None:
    env = TactileForceEnv(obs_mode="image")
    env.reset(seed=0)

    def step() -> None:
        if env.step(np.zeros(1, np.float32))[2:4] != (False, False):
            env.reset()

    errors = race(step)
    assert errors, "two threads stepped one env at once without a word"
    # (A step that meets the other thread's episode end is a StateError too.)
    assert all(isinstance(e, StateError) for e in errors), errors
    assert any("not thread-safe" in str(e) for e in errors), errors
