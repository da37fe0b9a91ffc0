"""Same seed, same actions: bit-identical rollouts; and the observation mode never changes the
physics."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from conftest import same, short_kwargs

PHYSICS_KEYS = (
    "force_true",
    "position_m",
    "normal_velocity_m_s",
    "time_s",
    "progress",
    "in_nut_region",
    "reward_tracking",
    "reward_contact_loss",
    "reward_safety",
    "reward_unfinished",
    "command_m_s",
)


def rollout(env_id: str, seed: int, steps: int, actions_seed: int = 0, **kwargs: Any) -> list[Any]:
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(actions_seed)
    obs, info = env.reset(seed=seed)
    out: list[Any] = [(obs, info)]
    for _ in range(steps):
        a = rng.uniform(-0.2, 0.2, size=(1,)).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            obs, info = env.reset()
            out.append((obs, info))
    env.close()
    return out


def test_same_seed_is_bit_identical(env_id: str, obs_mode: str) -> None:
    kw = short_kwargs(env_id, obs_mode=obs_mode)
    a = rollout(env_id, 7, 90, **kw)
    b = rollout(env_id, 7, 90, **kw)
    assert len(a) == len(b) and len(a) > 91, "the short track should have ended at least once"
    for x, y in zip(a, b, strict=True):
        assert all(same(u, v) for u, v in zip(x, y, strict=True))


def test_seed_changes_the_noise() -> None:
    kw = short_kwargs("tactile_gym/NutTrack-v0", obs_mode="ft")
    a = rollout("tactile_gym/NutTrack-v0", 1, 20, **kw)
    b = rollout("tactile_gym/NutTrack-v0", 2, 20, **kw)
    # The F/T noise differs with the seed; the true force does not (same plate, same actions).
    assert not same(a[5][0], b[5][0])
    assert same(a[5][4]["force_true"], b[5][4]["force_true"])


def test_obs_mode_never_changes_the_physics(env_id: str) -> None:
    runs = {
        m: rollout(env_id, 3, 70, obs_mode=m, **short_kwargs(env_id))
        for m in ("oracle", "ft", "image")
    }
    ref = runs["oracle"]
    for mode, run in runs.items():
        assert len(run) == len(ref), mode
        for x, y in zip(run, ref, strict=True):
            info_x, info_y = x[-1], y[-1]
            for key in PHYSICS_KEYS:
                assert same(info_x[key], info_y[key]), (mode, key)
            if len(x) == 5:
                assert same(x[1], y[1]) and x[2] == y[2] and x[3] == y[3], mode
    # ...while what the agent sees does differ.
    assert not same(runs["ft"][10][0], runs["oracle"][10][0])


def test_domain_randomization_is_seeded() -> None:
    def configs(seed: int) -> list[dict[str, Any]]:
        env = gym.make("tactile_gym/NutTrack-v0", domain_randomization=True)
        env.reset(seed=seed)
        out = [env.unwrapped.episode_config]
        env.reset()
        out.append(env.unwrapped.episode_config)
        return out

    a, b, c = configs(11), configs(11), configs(12)
    assert a == b
    assert a[0] != c[0] and a[0] != a[1]
    speeds = [cfg["trajectory"]["speed_mm_s"] for cfg in a + c]
    assert all(20.0 <= s <= 150.0 for s in speeds)
    assert a[0]["plate"]["surface_seed"] != a[1]["plate"]["surface_seed"]
