"""render(), and the estimator plumbing the learned observation modes will use."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from conftest import same
from tactile_gym import estimators
from tactile_gym.envs import TactileForceEnv
from tactile_gym.errors import ConfigError
from tactile_gym.vector import TactileForceVectorEnv


def test_render_rgb_array() -> None:
    env = gym.make("tactile_gym/NutTrack-v0", render_mode="rgb_array", obs_mode="oracle")
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(1, np.float32))
    frame = env.render()
    assert (
        isinstance(frame, np.ndarray) and frame.shape == (256, 640, 3) and frame.dtype == np.uint8
    )
    tactile, chart = frame[:, :256], frame[:, 256:]
    assert tactile.std() > 5  # pins on a dark background
    assert (chart == [31, 119, 180]).all(axis=-1).sum() > 50  # the true-force line is drawn
    assert (chart == [214, 39, 40]).all(axis=-1).sum() > 50  # the dashed desired force


def test_no_render_mode_keeps_the_camera_off() -> None:
    env = TactileForceEnv(obs_mode="ft")
    assert not env.core.render_camera
    assert TactileForceEnv(obs_mode="ft", render_mode="rgb_array").core.render_camera
    assert TactileForceEnv(obs_mode="image").core.render_camera


class EchoFt:
    """A stand-in estimator: the F/T force plus a known offset, counting its frames."""

    def __init__(self) -> None:
        self.frames = 0

    def reset(self, frame: np.ndarray, wrench: np.ndarray) -> list[float]:
        assert frame.shape == (3, 64, 64) and frame.dtype == np.uint8
        self.frames = 1
        return [0.0, 0.0, float(wrench[2]) + 0.5]

    def update(self, frame: np.ndarray, wrench: np.ndarray) -> list[float]:
        self.frames += 1
        return [0.0, 0.0, float(wrench[2]) + 0.5]


@pytest.fixture
def echo_ffpm(monkeypatch: pytest.MonkeyPatch) -> list[EchoFt]:
    made: list[EchoFt] = []

    def factory(ctx: estimators.EstimatorContext) -> Any:
        assert ctx.obs_mode == "ffpm" and ctx.frames == 4
        made.append(EchoFt())
        return made[-1]

    monkeypatch.setitem(estimators._FACTORIES, "ffpm", factory)
    return made


def test_estimator_feeds_the_observation(echo_ffpm: list[EchoFt]) -> None:
    env = TactileForceEnv(obs_mode="ffpm", speed_pct=5)
    obs, info = env.reset(seed=2)
    assert obs[2] == np.float32(info["wrench_measured"][2] + 0.5)
    held = obs[2]
    for k in range(1, 13):
        obs, _, _, _, info = env.step(np.zeros(1, np.float32))
        # The estimate changes on camera frames only (every 4th step at 200 Hz / 50 Hz).
        if info["camera_ticked"]:
            held = np.float32(info["wrench_measured"][2] + 0.5)
        assert obs[2] == held and np.float32(info["force_estimate"][2]) == held, k
    assert echo_ffpm[0].frames == 1 + 3


def test_estimator_in_the_vector_env(echo_ffpm: list[EchoFt]) -> None:
    venv = TactileForceVectorEnv(2, obs_mode="ffpm", speed_pct=5)
    single = TactileForceEnv(obs_mode="ffpm", speed_pct=5)
    o1, _ = venv.reset(seed=7)
    o2, _ = single.reset(seed=8)
    assert same(o1[1], o2)
    for _ in range(9):
        a = np.full((2, 1), 0.05, np.float32)
        r1 = venv.step(a)
        r2 = single.step(a[1])
        assert same(r1[0][1], r2[0]) and same(r1[4]["force_estimate"][1], r2[4]["force_estimate"])
    assert len(echo_ffpm) == 3


def test_register_estimator_rejects_unknown_modes() -> None:
    with pytest.raises(ConfigError, match="obs_mode"):
        estimators.register_estimator("oracle", lambda ctx: EchoFt())
