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


STEPS = {"2": 2.0, "5": 5.0, "10": 10.0, "15": 15.0}


def test_band_weights_draw_bands_in_proportion() -> None:
    from tactile_gym.benchmarks.suite import load_suite

    suite = load_suite()
    p = suite.band_weights(STEPS)
    rng = np.random.default_rng(0)
    bands = [suite.track(suite.draw_seed("train", rng, p), "train").band for _ in range(3200)]
    share = {b: bands.count(b) / len(bands) for b in suite.bands}
    for band, weight in STEPS.items():
        assert abs(share[band] - weight / 32.0) < 0.03
    only = suite.band_weights({"2": 0, "5": 0, "10": 0, "15": 1})
    assert {suite.track(suite.draw_seed("train", rng, only)).band for _ in range(50)} == {"15"}
    # No weights: the draw every card before the weights was trained with, seed for seed.
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    seeds = suite.seeds("train")
    assert [suite.draw_seed("train", a) for _ in range(20)] == [
        int(seeds[int(b.integers(len(seeds)))]) for _ in range(20)
    ]


def test_weighted_env_plays_the_weighted_suite_tracks_bit_for_bit() -> None:
    reference = SuiteTrackEnv("train", band_weights=STEPS, **KW)
    env = gym.make(
        "tactile_gym/NutTrack-v0",
        suite_split=SPLIT,
        suite_band_weights=STEPS,
        disable_env_checker=True,
        **KW,
    )
    venv = TactileForceVectorEnv(2, suite_split=SPLIT, suite_band_weights=STEPS, threads=1, **KW)
    venv_obs, _ = venv.reset(seed=[2, 9])
    for i, seed in enumerate((2, 9)):
        obs_ref, _ = reference.reset(seed=seed)
        obs, _ = env.reset(seed=seed)
        assert np.array_equal(obs, obs_ref) and np.array_equal(venv_obs[i], obs)
        assert venv.episode_configs[i] == env.unwrapped.episode_config
        for a in _actions(60):
            got, want = env.step(a), reference.step(a)
            assert np.array_equal(got[0], want[0]) and got[1:4] == want[1:4]
    venv.close()


@pytest.mark.parametrize(
    "weights, match",
    [
        ({"2": 1.0, "5": 1.0}, "a weight for each band"),
        ([1, 1, 1, 1], "a weight for each band"),
        ({**STEPS, "15": -1.0}, "finite weight"),
        ({**STEPS, "15": float("nan")}, "finite weight"),
        ({**STEPS, "15": True}, "finite weight"),
        ({"2": 0, "5": 0, "10": 0, "15": 0}, "sum to 0"),
    ],
)
def test_bad_band_weights_are_a_config_error(weights: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        gym.make("tactile_gym/NutTrack-v0", suite_split=SPLIT, suite_band_weights=weights)
    assert err.value.field == "suite_band_weights"
    with pytest.raises(ConfigError, match=match) as err:
        SuiteTrackEnv("train", band_weights=weights, **KW)
    assert err.value.field == "band_weights"


def test_band_weights_need_a_suite_split() -> None:
    with pytest.raises(ConfigError, match="only with suite_split") as err:
        gym.make("tactile_gym/NutTrack-v0", suite_band_weights=STEPS)
    assert err.value.field == "suite_band_weights"
