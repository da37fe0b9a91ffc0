"""The SB3 adapter behaves like DummyVecEnv over single envs, and SB3 can train on it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from conftest import same, short_kwargs

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from tactile_gym.sb3 import TactileForceSB3VecEnv  # noqa: E402

N = 3


@pytest.mark.parametrize("mode", ["ft", "image"])
def test_matches_dummy_vec_env(env_id: str, mode: str) -> None:
    kw = short_kwargs(env_id, obs_mode=mode)
    ours = TactileForceSB3VecEnv(env_id, N, **kw)
    ref = DummyVecEnv([lambda: gym.make(env_id, tactile_layout="channels", **kw) for _ in range(N)])
    assert ours.observation_space == ref.observation_space and ours.action_space == ref.action_space
    assert ours.seed(3) == ref.seed(3)
    assert same(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(100):
        a = rng.uniform(-0.3, 0.3, size=(N, 1)).astype(np.float32)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = ours.step(a), ref.step(a)
        assert same(o1, o2) and same(r1, r2) and same(d1, d2)
        for x, y in zip(i1, i2, strict=True):
            assert x.keys() == y.keys()
            assert all(same(x[k], y[k]) for k in y), [k for k in y if not same(x[k], y[k])]
        dones += int(d1.sum())
    assert dones >= N
    for x, y in zip(ours.reset_infos, ref.reset_infos, strict=True):
        assert all(same(x[k], y[k]) for k in y)


def test_terminal_observation_and_time_limit() -> None:
    venv = TactileForceSB3VecEnv(
        "tactile_gym/NutTrack-v0", 2, **short_kwargs("tactile_gym/NutTrack-v0")
    )
    venv.seed(0)
    venv.reset()
    for _ in range(200):
        obs, rew, done, infos = venv.step(np.zeros((2, 1), np.float32))
        if done.any():
            break
    i = int(np.flatnonzero(done)[0])
    assert infos[i]["terminal_observation"].shape == (8,)
    assert infos[i]["TimeLimit.truncated"] is True  # the track ran out: truncated, not terminated
    assert (
        infos[i]["progress"] == pytest.approx(1.0) and obs[i][6] == 0.0
    )  # the returned obs is the reset one
    assert all("terminal_observation" not in infos[j] for j in range(2) if not done[j])


def test_attr_and_method_plumbing() -> None:
    venv = TactileForceSB3VecEnv("tactile_gym/CircleSlide-v0", 2, obs_mode="ft")
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.get_attr("obs_mode", indices=1) == ["ft"]
    venv.set_attr("tag", "a", indices=[0])
    assert venv.get_attr("tag", indices=0) == ["a"]
    with pytest.raises(AttributeError):
        venv.get_attr("tag", indices=1)
    regions = venv.env_method("nut_regions", indices=[0])[0]
    assert len(regions) == 2
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    assert venv.has_attr("desired_force_n") and not venv.has_attr("no_such_attr")
    venv.seed(5)
    venv.reset()
    assert [
        r.bit_generator.state == gym.utils.seeding.np_random(s)[0].bit_generator.state
        for r, s in zip(venv.get_attr("np_random"), (5, 6), strict=True)
    ] == [False, False]  # advanced by the reset


@pytest.mark.expensive
def test_ppo_smoke_run() -> None:
    from stable_baselines3 import PPO

    venv = TactileForceSB3VecEnv("tactile_gym/NutTrack-v0", 2, obs_mode="ft", speed_pct=5)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=100)
    assert model.num_timesteps >= 100
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 1)


@pytest.mark.expensive
def test_ppo_smoke_run_on_images() -> None:
    from stable_baselines3 import PPO

    venv = TactileForceSB3VecEnv("tactile_gym/NutTrack-v0", 2, obs_mode="image", frames=2)
    model = PPO("MultiInputPolicy", venv, n_steps=8, batch_size=8, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=16)
    assert model.num_timesteps >= 16
