"""The batched observation filter of RLlib runs (``distributed.rllib_filter``): its statistics
are a plain mean / variance of every observation it saw, as RLlib's per-observation filter's
are; it normalises what RLlib's formula gives; RLlib's runner sync merges it like RLlib's own
filter; and its statistics survive a checkpoint round trip (the connector's and a whole
algorithm's, which is what ``--resume`` restores)."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.rllib") is None:
    pytest.skip("needs the [ray] extra (ray[rllib])", allow_module_level=True)

import gymnasium as gym  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # RLlib's own deprecation notices at import
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.rllib.env.single_agent_episode import SingleAgentEpisode
    from ray.rllib.utils.filter import RunningStat

from tactile_gym.distributed.rllib_filter import BatchedMeanStdFilter, push_batch  # noqa: E402

OBS = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


def _observations(n: int, seed: int = 0) -> np.ndarray:
    """Columns of very different scales and offsets, as the F/T observation has."""
    rng = np.random.default_rng(seed)
    scale = np.array([1e-3, 0.1, 1.0, 5.0, 20.0, 1e3, 0.5, 2.0])
    return (rng.normal(size=(n, 8)) * scale + 10.0 * scale).astype(np.float32)


def _stats(conn: Any) -> RunningStat:
    return conn._filters[None].running_stats


def _feed(conn: Any, obs: np.ndarray, num_envs: int) -> list[np.ndarray]:
    """``obs`` through ``conn`` as a vector env of ``num_envs`` episodes would send it: one
    call per vector step with the newest observation of every episode; the filtered rows."""
    eps = [SingleAgentEpisode(observation_space=OBS, action_space=ACT) for _ in range(num_envs)]
    out = []
    for t in range(0, len(obs), num_envs):
        for e, row in zip(eps, obs[t : t + num_envs], strict=True):
            if t == 0:
                e.add_env_reset(observation=row)
            else:
                e.add_env_step(observation=row, action=np.zeros(1, np.float32), reward=0.0)
        conn(rl_module=None, batch={}, episodes=eps, explore=True, shared_data={})
        out.append(np.stack([e.get_observations(indices=-1) for e in eps]))
    return out


def _filter(cls: type = BatchedMeanStdFilter) -> Any:
    """The connector as the env runner's pipeline sets it up (RLlib's MeanStdFilter cannot
    take its spaces in the constructor: it reads its clip value before setting it)."""
    conn = cls()
    conn.input_action_space = ACT
    conn.input_observation_space = OBS
    return conn


def test_batched_statistics_are_numpys_mean_and_variance_of_every_observation() -> None:
    obs = _observations(640)
    stat = RunningStat((8,))
    for start in range(0, 640, 64):
        push_batch(stat, obs[start : start + 64])
    assert stat.n == 640
    np.testing.assert_allclose(stat.mean, obs.astype(np.float64).mean(0), rtol=1e-12)
    np.testing.assert_allclose(stat.var, obs.astype(np.float64).var(0, ddof=1), rtol=1e-6)
    # From empty, RLlib's one-at-a-time pushes give the same state, delta fields included.
    seq = RunningStat((8,))
    for row in obs:
        seq.push(row)
    for name in ("mean_array", "mean_delta_array", "sum_sq_diff_array", "sum_sq_diff_delta_array"):
        np.testing.assert_allclose(getattr(stat, name), getattr(seq, name), rtol=1e-9)
    assert (stat.num_pushes, stat.num_pushes_delta) == (seq.num_pushes, seq.num_pushes_delta)


def test_after_a_sync_the_delta_statistics_are_those_of_the_new_observations() -> None:
    """What RLlib's merge reads them as: set_state from the driver zeroes the deltas."""
    stat = RunningStat((8,))
    push_batch(stat, _observations(512, seed=1))
    stat.num_pushes_delta = 0
    stat.mean_delta_array = np.zeros(8)
    stat.sum_sq_diff_delta_array = np.zeros(8)
    new = _observations(192, seed=2).astype(np.float64)
    for start in range(0, 192, 8):
        push_batch(stat, new[start : start + 8])
    assert (stat.num_pushes, stat.num_pushes_delta) == (704, 192)
    np.testing.assert_allclose(stat.mean_delta_array, new.mean(0), rtol=1e-12)
    m2 = np.square(new - new.mean(0)).sum(0)
    np.testing.assert_allclose(stat.sum_sq_diff_delta_array, m2, rtol=1e-9)


def test_the_connector_normalises_each_vector_step_with_the_statistics_after_it() -> None:
    obs = _observations(8 * 30)
    conn = _filter()
    filtered = _feed(conn, obs, num_envs=8)
    np.testing.assert_allclose(_stats(conn).mean, obs.astype(np.float64).mean(0), rtol=1e-12)
    seen = obs[:16].astype(np.float64)  # the statistics after the second vector step
    want = (obs[8:16] - seen.mean(0)) / (seen.std(0, ddof=1).astype(np.float32) + 1e-6)
    np.testing.assert_allclose(filtered[1], np.clip(want, -10, 10), rtol=1e-5, atol=1e-6)
    assert filtered[1].dtype == np.float32 and np.all(np.abs(filtered[-1]) < 5)
    # RLlib's per-observation filter ends at the same statistics from the same observations.
    rllib = _filter(MeanStdFilter)
    _feed(rllib, obs, num_envs=8)
    np.testing.assert_allclose(_stats(conn).mean, _stats(rllib).mean, rtol=1e-12)
    np.testing.assert_allclose(_stats(conn).std, _stats(rllib).std, rtol=1e-6)


def test_runner_sync_ends_at_numpys_statistics_of_every_runners_observations() -> None:
    """Two runners' filters, synced three times as the env runner group does (``merge_states``
    on the driver's, ``set_state`` of the result on every runner): each time the statistics
    are numpy's mean / variance of all observations so far. (RLlib 2.61's own filter drifts
    from the second sync on: see the module docstring of ``rllib_filter``.)"""
    obs = [_observations(8 * 20, seed=s) for s in range(6)]
    driver, runners = _filter(), [_filter(), _filter()]
    for round_ in range(3):
        for i, r in enumerate(runners):
            _feed(r, obs[2 * round_ + i], num_envs=8)
        merged = driver.merge_states([r.get_state() for r in runners])
        for r in (driver, *runners):
            r.set_state(merged)
        seen = np.concatenate(obs[: 2 * round_ + 2]).astype(np.float64)
        for r in runners:
            assert _stats(r).n == len(seen)
            np.testing.assert_allclose(_stats(r).mean, seen.mean(0), rtol=1e-9)
            np.testing.assert_allclose(_stats(r).std, seen.std(0, ddof=1), rtol=1e-6)


def test_the_connectors_checkpoint_keeps_its_statistics(tmp_path: Path) -> None:
    conn = _filter()
    _feed(conn, _observations(64 * 4), num_envs=64)
    conn.save_to_path(str(tmp_path / "filter"))
    back = _filter()
    back.restore_from_path(str(tmp_path / "filter"))
    for name in ("mean_array", "sum_sq_diff_array", "num_pushes"):
        np.testing.assert_array_equal(getattr(_stats(back), name), getattr(_stats(conn), name))
    assert _stats(back).n == 256


_HYPERPARAMS = """\
tactile_gym/NutTrack-v0:
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]))"
"""


def _filters(algo: Any) -> list[Any]:
    """The driver's and every remote runner's filter statistics."""
    from tactile_gym.distributed.rllib_export import runner_obs_filter

    group = algo.env_runner_group
    return [runner_obs_filter(algo.env_runner), *group.foreach_env_runner(runner_obs_filter,
            local_env_runner=False)]  # fmt: skip


@pytest.mark.ray
@pytest.mark.timeout(300)
def test_an_algorithm_checkpoint_keeps_the_filter_statistics_for_resume(tmp_path: Path) -> None:
    """Two training iterations on one remote runner (two syncs), RLlib's checkpoint, a new
    algorithm restored from it (as ``--resume`` does): driver and runner hold the same
    statistics as before the checkpoint, and the runs used the batched filter. The same
    checkpoint in the layout of commits before the batched filter (its state under RLlib's
    ``MeanStdFilter``) restores the same statistics through ``restore_checkpoint``."""
    from tactile_gym.distributed.cluster import ray_session
    from tactile_gym.distributed.rllib_config import algorithm_config, plan_rllib
    from tactile_gym.distributed.rllib_train import restore_checkpoint

    (tmp_path / "hp.yml").write_text(_HYPERPARAMS)
    plan = plan_rllib(
        "ppo", "tactile_gym/NutTrack-v0", {"obs_mode": "ft", "action_mode": "residual"},
        hyperparams=tmp_path / "hp.yml", timesteps=0, num_env_runners=1,
        num_envs_per_runner=4, seed=0,
    )  # fmt: skip
    assert plan.normalize_obs
    with ray_session(None, 2):
        algo = algorithm_config(plan).build_algo()
        try:
            algo.train()
            algo.train()
            before = _filters(algo)
            algo.save_to_path(str(tmp_path / "ckpt"))
        finally:
            algo.stop()
        state = tmp_path / "ckpt/env_runner/env_to_module_connector/BatchedMeanStdFilter"
        assert state.is_dir()
        again = algorithm_config(plan).build_algo()
        try:
            again.restore_from_path(str(tmp_path / "ckpt"))
            after = _filters(again)
        finally:
            again.stop()
        state.rename(state.with_name("MeanStdFilter"))
        legacy = algorithm_config(plan).build_algo()
        try:
            legacy.restore_from_path(str(tmp_path / "ckpt"))
            skipped = _filters(legacy)
            restore_checkpoint(legacy, tmp_path / "ckpt")
            from_legacy = _filters(legacy)
        finally:
            legacy.stop()
    assert before[0] == before[1], "the runner holds the driver's merged statistics"
    assert any(m != 0 for m in before[0].mean) and all(s > 0 for s in before[0].std)
    assert after == before
    assert skipped != before, "RLlib's own restore skips the old layout's filter"
    assert from_legacy == before
