"""The native vector env: rows equal single envs with the same seeds, through autoresets."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import tactile_gym
from conftest import same, short_kwargs
from tactile_gym import _core
from tactile_gym.vector import TactileForceVectorEnv

N = 3


def pair(
    env_id: str, mode: str, autoreset: AutoresetMode = AutoresetMode.NEXT_STEP, **extra: Any
) -> tuple[Any, Any]:
    kw = short_kwargs(env_id, obs_mode=mode, **extra)
    venv = gym.make_vec(
        env_id, num_envs=N, vectorization_mode="vector_entry_point", autoreset_mode=autoreset, **kw
    )
    sync = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, **kw) for _ in range(N)], autoreset_mode=autoreset
    )
    return venv, sync


def assert_step_equal(r1: tuple[Any, ...], r2: tuple[Any, ...]) -> None:
    for x, y in zip(r1[:4], r2[:4], strict=True):
        assert same(x, y)
    info1, info2 = r1[4], r2[4]
    for key in info2:
        if key in ("final_obs",):
            for a, b in zip(info1[key], info2[key], strict=True):
                assert (a is None and b is None) or same(a, b), key
        elif key == "final_info":
            for k in info2[key]:
                assert same(info1[key][k], info2[key][k]), (key, k)
        else:
            assert key in info1, key
            assert np.array_equal(np.asarray(info1[key]), np.asarray(info2[key])), key


@pytest.mark.parametrize("autoreset", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_rows_equal_single_envs(env_id: str, obs_mode: str, autoreset: AutoresetMode) -> None:
    venv, sync = pair(env_id, obs_mode, autoreset)
    assert venv.metadata["autoreset_mode"] == autoreset
    assert venv.single_observation_space == sync.single_observation_space
    o1, i1 = venv.reset(seed=5)
    o2, i2 = sync.reset(seed=5)
    assert same(o1, o2)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(110):
        a = rng.uniform(-0.3, 0.3, size=(N, 1)).astype(np.float32)
        r1, r2 = venv.step(a), sync.step(a)
        assert_step_equal(r1, r2)
        ends += int(np.sum(r1[2] | r1[3]))
    assert ends >= N, "every env should have ended and been reset at least once"


def test_step_after_the_end_returns_the_reset_row() -> None:
    venv = TactileForceVectorEnv(2, **short_kwargs("tactile_gym/NutTrack-v0"))
    venv.reset(seed=0)
    zero = np.zeros((2, 1), np.float32)
    for _ in range(200):
        obs, rew, term, trunc, info = venv.step(zero)
        if (term | trunc).any():
            break
    done = term | trunc
    assert done.any()
    obs, rew, term, trunc, info = venv.step(zero)
    assert np.all(rew[done] == 0.0) and not term[done].any() and not trunc[done].any()
    assert np.all(info["progress"][done] == 0.0) and np.all(info["time_s"][done] == 0.0)


def test_disabled_autoreset_needs_a_masked_reset() -> None:
    venv = TactileForceVectorEnv(
        2, autoreset_mode="disabled", **short_kwargs("tactile_gym/NutTrack-v0")
    )
    venv.reset(seed=0)
    zero = np.zeros((2, 1), np.float32)
    done = np.zeros(2, bool)
    while not done.any():
        _, _, term, trunc, _ = venv.step(zero)
        done = term | trunc
    with pytest.raises(tactile_gym.StateError):
        venv.step(zero)
    obs, info = venv.reset(options={"reset_mask": done})
    assert np.all(info["progress"][done] == 0.0) and info["_progress"].tolist() == done.tolist()
    venv.step(zero)


def test_vector_bad_actions_change_nothing() -> None:
    kw = short_kwargs("tactile_gym/NutTrack-v0", obs_mode="ft")
    a, b = TactileForceVectorEnv(N, **kw), TactileForceVectorEnv(N, **kw)
    a.reset(seed=1)
    b.reset(seed=1)
    bad = np.zeros((N, 1), np.float32)
    bad[1] = np.nan
    with pytest.raises(tactile_gym.ActionError, match="env 1"):
        a.step(bad)
    with pytest.raises(tactile_gym.ActionError, match="shape"):
        a.step(np.zeros((N + 1, 1), np.float32))
    good = np.full((N, 1), 0.1, np.float32)
    assert same(a.step(good)[0], b.step(good)[0])


def test_vector_step_before_reset() -> None:
    venv = TactileForceVectorEnv(2)
    with pytest.raises(tactile_gym.StateError):
        venv.step(np.zeros((2, 1), np.float32))


def test_raw_core_vecenv_mask_and_threads() -> None:
    """The Rust VecEnv: masked steps leave envs out; the pool and inline paths agree."""
    cfg = '{"trajectory": {"speed_mm_s": 100.0}}'
    pooled, inline = (
        _core.VecEnv(cfg, 4, "ft", "velocity", 2),
        _core.VecEnv(cfg, 4, "ft", "velocity", 1),
    )
    for v in (pooled, inline):
        for i in range(4):
            v.reset_one(i, 10 + i)
    acts = np.linspace(-0.2, 0.2, 4)
    for _ in range(5):
        assert same(pooled.step(acts)[0], inline.step(acts)[0])
    before = pooled.observations()
    mask = np.array([True, False, True, False])
    obs, _, _, _, info = pooled.step(acts, mask)
    assert same(obs[~mask], before[~mask]) and not same(obs[mask], before[mask])
    with pytest.raises(tactile_gym.StateError, match="reset_one"):
        _core.VecEnv(cfg, 2).step(np.zeros(2))
    with pytest.raises(tactile_gym.ActionError):
        pooled.step(np.zeros(3))
    with pytest.raises(IndexError):
        pooled.reset_one(9, 0)
    assert set(info) == set(_core.INFO_KEYS)
    assert pooled.images().shape == (4, 3, 64, 64)


def test_vector_render_and_domain_randomization() -> None:
    venv = TactileForceVectorEnv(2, render_mode="rgb_array", domain_randomization=True)
    venv.reset(seed=3)
    venv.step(np.zeros((2, 1), np.float32))
    frames = venv.render()
    assert frames is not None and len(frames) == 2 and frames[0].shape == (256, 640, 3)
    single = gym.make("tactile_gym/NutTrack-v0", domain_randomization=True)
    single.reset(seed=4)
    assert venv.episode_configs[1] == single.unwrapped.episode_config
    assert venv.episode_configs[0] != venv.episode_configs[1]
