"""Checkpoint selection of ``tactile-gym train-policy``: ranked on the suite's validation tracks
(never the test split) by ``tactile_gym.rl.selection.selection_key``."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from tactile_gym.rl.train import pid_va_reference, selection_key, validation_tracks  # noqa: E402


def _rows(*rmse: float, terminated: tuple[bool, ...] | None = None) -> list[dict]:
    term = terminated or (False,) * len(rmse)
    return [
        {"track_id": f"validation-{k}", "rmse_track_n": r, "terminated": t}
        for k, (r, t) in enumerate(zip(rmse, term, strict=True))
    ]


def test_mean_selection_is_the_old_criterion() -> None:
    assert selection_key(_rows(1.0, 2.0, 3.0, 2.0)) == (0, 2.0, 2.0)
    assert selection_key(_rows(1.0, 1.0, 1.0, 1.0, terminated=(True, False, True, False)))[0] == 2


def test_worst_ratio_does_not_trade_the_slowest_speed() -> None:
    ref = _rows(0.5, 1.0, 2.0, 4.0)
    slow_bad = _rows(1.0, 0.5, 0.5, 0.5)  # lower mean, twice PID-VA at the slowest speed
    balanced = _rows(0.45, 0.8, 0.9, 1.0)  # higher mean, better than PID-VA everywhere
    assert selection_key(slow_bad)[1] < selection_key(balanced)[1]
    assert selection_key(balanced, "worst-ratio", ref) < selection_key(slow_bad, "worst-ratio", ref)
    assert selection_key(balanced, "worst-ratio", ref)[1] == pytest.approx(0.9)
    # An early-ended episode still ranks first.
    ended = _rows(0.1, 0.1, 0.1, 0.1, terminated=(False, False, False, True))
    assert selection_key(slow_bad, "worst-ratio", ref) < selection_key(ended, "worst-ratio", ref)
    with pytest.raises(ValueError):
        selection_key(balanced, "worst-ratio", None)
    with pytest.raises(ValueError):
        selection_key(balanced, "median", ref)


def test_validation_tracks_are_the_validation_split() -> None:
    """Checkpoints are ranked on validation tracks, every band equally, none of the test split."""
    from tactile_gym.benchmarks import load_suite

    suite = load_suite()
    tracks = validation_tracks(8)
    assert len(tracks) == 8 and all(t.split == "validation" for t in tracks)
    assert sorted(t.band for t in tracks) == sorted(suite.bands * 2)
    test_seeds = set(suite.seeds("test"))
    assert not {t.episode_seed for t in tracks} & test_seeds
    assert len(validation_tracks(1)) == len(suite.bands)


def test_pid_va_reference_is_the_benchmark_baseline() -> None:
    """The reference is PID-VA on the same validation track, as the benchmark runner scores it."""
    from tactile_gym.benchmarks.entrants import resolve_entrant
    from tactile_gym.benchmarks.runner import run_episode

    track = validation_tracks(4)[3]
    (ref,) = pid_va_reference([track], ["oracle"])
    want = run_episode(resolve_entrant("pid-va", "oracle"), track).scores
    assert ref["track_id"] == track.track_id and ref["obs_mode"] == "oracle"
    assert ref["rmse_track_n"] == want["rmse_track_n"] and ref["terminated"] == want["terminated"]


def test_worst_ratio_over_chosen_obs_modes() -> None:
    """``select_obs``: the ratio ignores the other obs modes' rows; their early ends still count."""
    ref = [dict(r, obs_mode=m) for m in ("oracle", "ft") for r in _rows(0.5, 1.0, 2.0, 4.0)]
    rows = [dict(r, obs_mode="oracle") for r in _rows(0.25, 0.5, 1.0, 2.0)]
    rows += [dict(r, obs_mode="ft") for r in _rows(1.5, 1.0, 2.0, 4.0)]
    assert selection_key(rows, "worst-ratio", ref)[1] == pytest.approx(3.0)
    assert selection_key(rows, "worst-ratio", ref, ("oracle",))[1] == pytest.approx(0.5)
    rows[-1]["terminated"] = True
    assert selection_key(rows, "worst-ratio", ref, ("oracle",))[0] == 1


def test_overshoot_penalty_is_the_squared_relative_overshoot() -> None:
    import gymnasium as gym
    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv

    from tactile_gym.rl.vec import OvershootPenalty

    forces = [1.0, 2.0, 3.0, 6.0]

    class Forces(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

        def reset(self, *, seed=None, options=None):
            self.t = 0
            return np.zeros(1, np.float32), {}

        def step(self, action):
            fz = forces[self.t]
            self.t += 1
            return (
                np.zeros(1, np.float32),
                -1.0,
                False,
                False,
                {"force_true": np.array([0.0, 0.0, fz])},
            )

    got = {}
    for w in (0.0, 0.5):
        venv = OvershootPenalty(DummyVecEnv([Forces]), w)
        venv.reset()
        got[w] = [float(venv.step(np.zeros((1, 1), np.float32))[1][0]) for _ in forces]
    assert got[0.0] == [-1.0] * 4
    # below and at 2 N: no penalty; 3 N: 0.5 * (1/2)^2; 6 N: 0.5 * 2^2.
    assert got[0.5] == pytest.approx([-1.0, -1.0, -1.125, -3.0])
    with pytest.raises(ValueError):
        OvershootPenalty(DummyVecEnv([Forces]), -1.0)
