"""scripts/information_limit.py: its stale arm sees the true force as a 50 Hz sensor with a
latency would, and only the force entries."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import tactile_gym  # noqa: F401  (registers the envs)

SCRIPT = Path(__file__).parents[1] / "scripts" / "information_limit.py"


def _script():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("information_limit", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["information_limit"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_sample_index_holds_the_latest_old_enough_sample() -> None:
    mod = _script()
    assert list(mod.sample_index(np.arange(11), 4, 2)) == [0, 0, 0, 0, 0, 0, 4, 4, 4, 4, 8]
    assert list(mod.sample_index(np.arange(5), 1, 0)) == [0, 1, 2, 3, 4]


def test_stale_force_delays_only_the_force_entries() -> None:
    mod = _script()
    kw = {"obs_mode": "oracle", "action_mode": "residual", "speed_pct": 15.0}
    fresh = gym.make("tactile_gym/NutTrack-v0", **kw)
    stale = mod.StaleForce(gym.make("tactile_gym/NutTrack-v0", **kw), period=4, delay=2)
    truth = [fresh.reset(seed=3)[0]]
    seen = [stale.reset(seed=3)[0]]
    for t in range(40):
        a = np.array([0.3 * np.sin(t / 5.0)], np.float32)
        truth.append(fresh.step(a)[0])
        seen.append(stale.step(a)[0])
    truth_a, seen_a = np.array(truth), np.array(seen)
    idx = mod.sample_index(np.arange(len(truth)), 4, 2)
    n = mod.FORCE_ENTRIES
    assert np.array_equal(seen_a[:, :n], truth_a[idx, :n])
    assert np.array_equal(seen_a[:, n:], truth_a[:, n:])
    assert not np.array_equal(seen_a[:, :n], truth_a[:, :n])  # it does hold the force back
