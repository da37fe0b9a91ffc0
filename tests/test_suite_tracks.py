"""``suite_split=``: every reset plays a track of a benchmark split, in the single and the
vector env, exactly as the suite's per-track env (``SuiteTrackEnv``) plays it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import tactile_gym  # noqa: F401  (registers the envs)
from tactile_gym.benchmarks.training import SuiteTrackEnv
from tactile_gym.errors import ConfigError
from tactile_gym.vector import TactileForceVectorEnv

SPLIT = "nut_track_v1:train"
KW = {"obs_mode": "ft", "action_mode": "residual", "config": {"task": {"safety_penalty": 50.0}}}


def _actions(n: int) -> list[np.ndarray]:
    return [np.array([0.4 * np.sin(t / 9.0)], np.float32) for t in range(n)]


def test_single_env_plays_the_suite_tracks_bit_for_bit() -> None:
    reference = SuiteTrackEnv("train", **KW)
    env = gym.make("tactile_gym/NutTrack-v0", suite_split=SPLIT, disable_env_checker=True, **KW)
    kinds = set()
    for seed in (1, 8, 15):
        obs_ref, _ = reference.reset(seed=seed)
        obs, _ = env.reset(seed=seed)
        assert np.array_equal(obs, obs_ref)
        kinds.add(env.unwrapped.episode_config["trajectory"]["kind"])
        # The learner's config overrides are merged over the track's own.
        assert env.unwrapped.episode_config["task"]["safety_penalty"] == 50.0
        for a in _actions(200):
            got, want = env.step(a), reference.step(a)
            assert np.array_equal(got[0], want[0]) and got[1:4] == want[1:4]
            if got[2] or got[3]:
                break
    assert kinds == {"line", "circle"}  # these seeds draw both paths


def test_vector_env_draws_per_env_tracks_like_the_single_env() -> None:
    venv = TactileForceVectorEnv(2, suite_split=SPLIT, threads=1, **KW)
    obs, _ = venv.reset(seed=[3, 4])
    for i, seed in enumerate((3, 4)):
        single = gym.make("tactile_gym/NutTrack-v0", suite_split=SPLIT, **KW).unwrapped
        single_obs, _ = single.reset(seed=seed)
        assert venv.episode_configs[i] == single.episode_config
        assert np.array_equal(obs[i], single_obs)
    speeds = {c["trajectory"]["speed_mm_s"] for c in venv.episode_configs}
    assert len(speeds) == 2
    again = TactileForceVectorEnv(2, suite_split=SPLIT, threads=1, **KW)
    assert np.array_equal(again.reset(seed=[3, 4])[0], obs)
    venv.close()
    again.close()


@pytest.mark.parametrize(
    "value, kwargs, match",
    [
        ("nut_track_v1", {}, "VERSION:SPLIT"),
        ("nut_track_v1:test", {}, "reporting only"),
        ("nut_track_v1:validation", {}, "selection only"),
        ("nut_track_v1:holdout", {}, "is not one of"),
        ("no_such_suite:train", {}, "suite"),
        (SPLIT, {"domain_randomization": True}, "domain_randomization"),
    ],
)
def test_bad_suite_split_is_a_config_error(value: str, kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        gym.make("tactile_gym/NutTrack-v0", suite_split=value, **kwargs)
    assert err.value.field == "suite_split"


def test_train_policy_plans_both_engines_on_the_split() -> None:
    import argparse

    from tactile_gym.commands import train_policy, train_rllib

    parser = argparse.ArgumentParser()
    train_policy.add_parser(parser.add_subparsers(dest="cmd"))
    line = ["train-policy", "--algo", "ppo", "--engine", "rllib", "--obs", "ft"]
    args = parser.parse_args([*line, "--suite-split", SPLIT])
    plan = train_rllib._plan(args, "tactile_gym/NutTrack-v0")
    env_config = plan.env_config
    assert env_config["suite_split"] == SPLIT
    # hyperparams/ppo.yml's lin_3e-4 decays to 0 over the run, as it does for SB3.
    assert plan.training["lr"] == [[0, 3e-4], [plan.timesteps, 0.0]]
    assert "domain_randomization" not in env_config and "randomization" not in env_config
    randomised = train_rllib._plan(parser.parse_args(line), "tactile_gym/NutTrack-v0").env_config
    assert randomised["domain_randomization"] and "suite_split" not in randomised
