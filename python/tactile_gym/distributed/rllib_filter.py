"""RLlib's ``MeanStdFilter`` connector with its running statistics updated once per vector step
on the whole ``[num_envs, obs_dim]`` batch, and merged exactly over env runners.

RLlib's connector pushes every env's observation through ``RunningStat.push`` (a dozen numpy
calls each), which cost a third of an env runner's time on the native vector env. This
subclass keeps RLlib's state (the same ``RunningStat`` fields), so RLlib's runner sync
(``merge_states`` on the driver, ``set_state`` on every runner), checkpoints, ``--resume`` and
the ONNX export read it as they read RLlib's own. What differs:

- a batch is merged with Chan et al.'s parallel update (the formula of RLlib's own
  ``RunningStat.update``, in place): the mean and variance equal pushing the rows one by one,
  up to float rounding;
- the ``*_delta`` fields are the mean and sum of squares of the observations since the last
  sync, which is what RLlib's merge (``RunningStat.update``) takes them for. RLlib 2.61's
  ``push`` instead moves the delta mean by the change of the overall mean, so from the second
  sync on its merged mean shrinks toward zero (about 1 / iterations) and its std grows; with
  this filter the synced statistics are numpy's mean / variance of every runner's observations
  (``tests/test_rllib_filter.py``);
- every observation of a vector step is normalised with the statistics after the whole step
  (RLlib's: after the observations before it and itself), the same for all envs of a step;
- the filter's ``buffer`` (a second ``RunningStat`` that no ConnectorV2 state or merge reads)
  is not updated.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from ray.rllib.connectors.env_to_module import MeanStdFilter

__all__ = ["BatchedMeanStdFilter", "push_batch"]


def _merge(
    mean: np.ndarray, m2: np.ndarray, n: int, bm: np.ndarray, bm2: np.ndarray, k: int
) -> None:
    """Merges a batch of ``k`` values (mean ``bm``, sum of squared deviations ``bm2``) into the
    statistics of ``n`` values (``mean``, ``m2``), in place. The formula is RLlib's own merge
    (``RunningStat.update``, Chan et al.'s parallel update); that method takes a second
    ``RunningStat``, one more object per vector step on the sampling path."""
    if n == 0:
        mean[...], m2[...] = bm, bm2
        return
    delta = bm - mean
    mean += delta * (k / (n + k))
    m2 += bm2 + delta * delta * (n * k / (n + k))


def push_batch(stat: Any, rows: np.ndarray) -> None:
    """Merges ``rows`` ([k, *shape]) into RLlib's ``RunningStat`` ``stat`` in one update: its
    statistics of everything seen, and its delta statistics of what it saw since the last sync
    (``num_pushes_delta`` values; zero after ``set_state`` from the driver's merged state)."""
    k = int(rows.shape[0])
    if k == 0:
        return
    rows = np.asarray(rows, np.float64)
    batch_mean = rows.mean(axis=0)
    dev = rows - batch_mean
    batch_m2 = (dev * dev).sum(axis=0)
    n, nd = int(stat.num_pushes), int(stat.num_pushes_delta)
    _merge(stat.mean_array, stat.sum_sq_diff_array, n, batch_mean, batch_m2, k)
    _merge(stat.mean_delta_array, stat.sum_sq_diff_delta_array, nd, batch_mean, batch_m2, k)
    stat.num_pushes, stat.num_pushes_delta = n + k, nd + k


class BatchedMeanStdFilter(MeanStdFilter):
    """``MeanStdFilter`` for one agent and a Box observation, updated once per vector step;
    anything else (multi-agent, nested spaces) takes RLlib's own per-observation path."""

    def single_agent_filter(self) -> Any:
        """RLlib's filter of the one agent's Box observation, or None where this connector
        takes RLlib's per-observation path (multi-agent, nested spaces)."""
        if self._filters is None:
            self._init_new_filters()
        f = None if self._multi_agent else (self._filters or {}).get(None)
        return None if f is None or f.no_preprocessor else f

    def normalise_batch(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` ([num_envs, obs_dim], the newest observation of every env) merged into the
        statistics (when they are being updated) and normalised with them."""
        f = self.single_agent_filter()
        if f is None:
            raise TypeError("BatchedMeanStdFilter.normalise_batch needs one agent's Box obs")
        if self._update_stats:
            push_batch(f.running_stats, obs)
        return np.asarray(f(obs, update=False))  # RLlib's own arithmetic, over the batch

    def __call__(self, *, episodes: list[Any], **kwargs: Any) -> Any:
        if self.single_agent_filter() is None:
            return super().__call__(episodes=episodes, **kwargs)
        eps = list(self.single_agent_episode_iterator(episodes))
        if not eps:
            return kwargs["batch"]
        normalised = self.normalise_batch(np.stack([e.get_observations(indices=-1) for e in eps]))
        space = self.observation_space
        for e, row in zip(eps, normalised, strict=True):
            e.set_observations(at_indices=-1, new_data=row)
            if e.observation_space is not space:
                e.observation_space = space
        return kwargs["batch"]
