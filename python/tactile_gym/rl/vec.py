"""SB3 vector-env plumbing for training: several natively batched envs as one, and the speed
entry the policies take (see ``tactile_gym.rl.policies.policy_features``).

Needs Stable-Baselines3 (the ``[train]`` extra).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    VecEnvWrapper,
)

from tactile_gym.rl.policies import (
    OBS_DIM,
    SPEED_SCALE_MM_S,
    STATE_DIM,
    TIMING_CLIP_S,
    policy_features,
    track_length_m,
)

__all__ = ["ConcatVecEnv", "OvershootPenalty", "PolicyFeatures"]


class ConcatVecEnv(VecEnv):
    """SB3 vector envs with the same spaces side by side as one (env ``i`` of part ``k`` is
    global env ``offset_k + i``); seeding gives global env ``i`` the seed ``seed + i``, as a
    single vector env of the same size would.

    Used to train on speed strata: each part is a ``TactileForceSB3VecEnv`` randomised over its
    own speed range, so every stratum gets the same share of the training steps however long
    its episodes are.
    """

    def __init__(self, venvs: Sequence[VecEnv]) -> None:
        if not venvs:
            raise ValueError("ConcatVecEnv needs at least one vector env")
        self.venvs = list(venvs)
        first = self.venvs[0]
        for v in self.venvs[1:]:
            if (
                v.observation_space != first.observation_space
                or v.action_space != first.action_space
            ):
                raise ValueError(
                    "ConcatVecEnv parts must have the same observation and action spaces"
                )
        self._sizes = [v.num_envs for v in self.venvs]
        self._offsets = np.concatenate([[0], np.cumsum(self._sizes)]).astype(int)
        super().__init__(int(sum(self._sizes)), first.observation_space, first.action_space)

    def _locate(self, indices: VecEnvIndices) -> list[tuple[int, int]]:
        idx = (
            range(self.num_envs)
            if indices is None
            else (
                [int(indices)]
                if isinstance(indices, (int, np.integer))
                else [int(i) for i in indices]
            )
        )
        out = []
        for i in idx:
            k = int(np.searchsorted(self._offsets, i, side="right") - 1)
            out.append((k, i - int(self._offsets[k])))
        return out

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))  # noqa: NPY002  (as SB3 draws it)
        seeds: list[None | int] = []
        for k, v in enumerate(self.venvs):
            seeds += list(v.seed(seed + int(self._offsets[k])))
        return seeds

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        for v in self.venvs:
            v.set_options(options)

    def reset(self) -> VecEnvObs:
        obs = [v.reset() for v in self.venvs]
        self.reset_infos = [info for v in self.venvs for info in v.reset_infos]
        return np.concatenate([np.asarray(o) for o in obs], axis=0)

    def step_async(self, actions: np.ndarray) -> None:
        for k, v in enumerate(self.venvs):
            v.step_async(actions[self._offsets[k] : self._offsets[k + 1]])

    def step_wait(self) -> VecEnvStepReturn:
        parts = [v.step_wait() for v in self.venvs]
        obs = np.concatenate([p[0] for p in parts], axis=0)
        rewards = np.concatenate([p[1] for p in parts], axis=0)
        dones = np.concatenate([p[2] for p in parts], axis=0)
        infos = [info for p in parts for info in p[3]]
        self.reset_infos = [info for v in self.venvs for info in v.reset_infos]
        return obs, rewards, dones, infos

    def close(self) -> None:
        for v in self.venvs:
            v.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [self.venvs[k].get_attr(attr_name, j)[0] for k, j in self._locate(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for k, j in self._locate(indices):
            self.venvs[k].set_attr(attr_name, value, j)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        return [
            self.venvs[k].env_method(method_name, *method_args, indices=j, **method_kwargs)[0]
            for k, j in self._locate(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [self.venvs[k].env_is_wrapped(wrapper_class, j)[0] for k, j in self._locate(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [img for v in self.venvs for img in v.get_images()]


class PolicyFeatures(VecEnvWrapper):
    """The policies' input (``tactile_gym.rl.policies.policy_features``): each env's state
    observation with its episode's speed and nut timing appended, terminal observations
    included (with the episode that ended)."""

    def __init__(
        self, venv: VecEnv, max_speed_mm_s: float = 300.0, timing_clip_s: float = TIMING_CLIP_S
    ) -> None:
        self.timing_clip_s = float(timing_clip_s)
        box = venv.observation_space
        if not isinstance(box, spaces.Box) or box.shape != (STATE_DIM,):
            raise ValueError(
                f"PolicyFeatures needs the {STATE_DIM}-entry state observation, got {box}"
            )
        low = np.concatenate([box.low, [0.0, 0.0, 0.0]]).astype(np.float32)
        high = np.concatenate(
            [box.high, [max_speed_mm_s / SPEED_SCALE_MM_S, self.timing_clip_s, self.timing_clip_s]]
        ).astype(np.float32)
        assert low.shape == (OBS_DIM,)
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))
        n = venv.num_envs
        self._speeds = np.zeros(n)
        self._lengths = np.full(n, 0.3)
        self._starts = np.full((n, 0), np.nan)

    def _refresh(self, which: np.ndarray) -> None:
        idx = [int(i) for i in which]
        if not idx:
            return
        self._speeds[idx] = np.asarray(self.venv.get_attr("speed_mm_s", idx), dtype=np.float64)
        self._lengths[idx] = [track_length_m(c) for c in self.venv.get_attr("episode_config", idx)]
        regions = self.venv.env_method("nut_regions", indices=idx)
        k = max([len(r) for r in regions] + [self._starts.shape[1]])
        if k > self._starts.shape[1]:
            pad = np.full((self.num_envs, k - self._starts.shape[1]), np.nan)
            self._starts = np.concatenate([self._starts, pad], axis=1)
        for i, r in zip(idx, regions, strict=True):
            self._starts[i] = np.nan
            self._starts[i, : len(r)] = [float(a) for a, _ in r]

    def _features(self, obs: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        return policy_features(
            obs, self._speeds[rows], self._starts[rows], self._lengths[rows], self.timing_clip_s
        )

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        self._refresh(np.arange(self.num_envs))
        return self._features(np.asarray(obs))

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        for k in ended:
            term = infos[k].get("terminal_observation")
            if term is not None:
                infos[k]["terminal_observation"] = self._features(
                    np.asarray(term).reshape(1, -1), np.array([k])
                )[0]
        self._refresh(ended)
        return self._features(np.asarray(obs)), rewards, dones, infos


class OvershootPenalty(VecEnvWrapper):
    """Reward shaping for training: ``reward -= weight * (max(Fz - F_d, 0) / F_d) ** 2`` on the
    true normal force of each step (``info["force_true"][2]``).

    The env's tracking reward is linear in |Fz - F_d|, so a short force spike on a nut costs
    little, while the benchmark's RMSE squares it; the squared term makes a spike cost what it
    costs the RMSE (a 4 N overshoot: ``weight * 4``; a 20 N one: ``weight * 81`` per step).
    """

    def __init__(self, venv: VecEnv, weight: float, desired_force_n: float = 2.0) -> None:
        if weight < 0 or desired_force_n <= 0:
            raise ValueError("OvershootPenalty needs weight >= 0 and desired_force_n > 0")
        super().__init__(venv)
        self.weight = float(weight)
        self.desired_force_n = float(desired_force_n)

    def reset(self) -> VecEnvObs:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        fz = np.array([float(info["force_true"][2]) for info in infos])
        over = np.maximum(fz - self.desired_force_n, 0.0) / self.desired_force_n
        penalty = self.weight * over**2
        for info, p in zip(infos, penalty, strict=True):
            info["reward_overshoot"] = -float(p)
        return obs, np.asarray(rewards, dtype=np.float64) - penalty, dones, infos
