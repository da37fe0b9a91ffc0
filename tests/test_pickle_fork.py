"""Pickling gives a fresh env with the same arguments; envs work in forked children."""

from __future__ import annotations

import multiprocessing as mp
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import tactile_gym
from conftest import same
from tactile_gym import _core
from tactile_gym.vector import TactileForceVectorEnv

# Python 3.12+ warns when forking a process that has threads (the Rust pool's workers); the
# pool is rebuilt in the child, which is what these tests check.
FORK_WARNING = "ignore:This process .* is multi-threaded, use of fork:DeprecationWarning"

ACTIONS = np.linspace(-0.1, 0.1, 30)


def steps(env: Any, n: int = 30) -> list[Any]:
    return [env.step(np.array([a], np.float32))[0] for a in ACTIONS[:n]]


def test_pickle_single_env_gives_a_fresh_env() -> None:
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft", speed_pct=5)
    env.reset(seed=3)
    steps(env, 5)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.params == env.unwrapped.params
    assert clone.spec == env.spec
    # Fresh: it must be reset first, and then it replays like the original from the same seed.
    with pytest.raises((tactile_gym.StateError, gym.error.ResetNeeded)):
        clone.step(np.zeros(1, np.float32))
    env.reset(seed=9)
    clone.reset(seed=9)
    assert all(same(a, b) for a, b in zip(steps(env), steps(clone), strict=True))


def test_pickle_core_and_vector() -> None:
    core = _core.Env('{"trajectory": {"speed_mm_s": 77.0}}', "ft", "residual")
    clone = pickle.loads(pickle.dumps(core))
    assert clone.config_json() == core.config_json()
    assert (clone.force_source, clone.action_mode) == ("ft", "residual")
    vec = TactileForceVectorEnv(2, obs_mode="ft", speed_pct=3)
    vclone = pickle.loads(pickle.dumps(vec))
    assert vclone.num_envs == 2 and vclone.params == vec.params
    raw = pickle.loads(pickle.dumps(_core.VecEnv(None, 3, "oracle", "velocity", 1)))
    assert raw.num_envs == 3 and raw.threads == 1


def _child_steps(conn: Any, vec: _core.VecEnv, env: Any) -> None:
    out = []
    for _ in range(5):
        out.append(vec.step(np.full(vec.num_envs, 0.05))[0])
    out.append(steps(env, 5))
    conn.send(out)
    conn.close()


@pytest.mark.filterwarnings(FORK_WARNING)
def test_envs_work_in_a_forked_child() -> None:
    # The parent has stepped the pooled VecEnv, so its rayon workers exist before the fork.
    vec = _core.VecEnv(None, 4, "ft", "velocity", 2)
    for i in range(4):
        vec.reset_one(i, i)
    vec.step(np.zeros(4))
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft")
    env.reset(seed=1)
    ctx = mp.get_context("fork")
    parent_conn, child_conn = ctx.Pipe()
    proc = ctx.Process(target=_child_steps, args=(child_conn, vec, env))
    proc.start()
    assert parent_conn.poll(60), "the forked child hung (a dead thread pool?)"
    child = parent_conn.recv()
    proc.join(10)
    assert proc.exitcode == 0
    mine = [vec.step(np.full(4, 0.05))[0] for _ in range(5)]
    mine.append(steps(env, 5))
    for a, b in zip(child[:5], mine[:5], strict=True):
        assert same(a, b)
    assert all(same(a, b) for a, b in zip(child[5], mine[5], strict=True))


@pytest.mark.filterwarnings(FORK_WARNING)
def test_sb3_subproc_vec_env_with_fork() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make() -> gym.Env[Any, Any]:
        return gym.make("tactile_gym/NutTrack-v0", obs_mode="ft")

    venv = SubprocVecEnv([make, make], start_method="fork")
    try:
        venv.seed(0)
        obs = venv.reset()
        assert obs.shape == (2, 8)
        obs, rew, done, infos = venv.step(np.zeros((2, 1), np.float32))
        assert obs.shape == (2, 8) and np.isfinite(rew).all() and "force_true" in infos[0]
    finally:
        venv.close()
