"""SB3 vector-env plumbing for training: several natively batched envs as one, frame stacking
as ``gymnasium.wrappers.FrameStackObservation`` does it, and reward shaping.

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

__all__ = ["ConcatVecEnv", "FrameStack", "OvershootPenalty"]


def _concat(batches: Sequence[VecEnvObs]) -> VecEnvObs:
    """The parts' observation batches as one: arrays, or dicts of arrays by key."""
    if isinstance(batches[0], dict):
        dicts = [b for b in batches if isinstance(b, dict)]
        return {k: np.concatenate([b[k] for b in dicts], axis=0) for k in dicts[0]}
    return np.concatenate([np.asarray(b) for b in batches], axis=0)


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
        return _concat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        for k, v in enumerate(self.venvs):
            v.step_async(actions[self._offsets[k] : self._offsets[k + 1]])

    def step_wait(self) -> VecEnvStepReturn:
        parts = [v.step_wait() for v in self.venvs]
        obs = _concat([p[0] for p in parts])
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


class FrameStack(VecEnvWrapper):
    """Each env's last ``k`` observations, oldest first, flattened: what
    ``gymnasium.wrappers.FrameStackObservation(env, k)`` (padding a new episode with its reset
    observation) and flattening give, so a policy trained here runs from a card with
    ``frame_stack = k``. SB3's ``VecFrameStack`` pads with zeros instead. A terminal
    observation is stacked with the episode that ended."""

    def __init__(self, venv: VecEnv, k: int) -> None:
        box = venv.observation_space
        if not isinstance(box, spaces.Box) or k < 1:
            raise ValueError(f"FrameStack needs a Box observation and k >= 1, got {box}, {k}")
        self.k, self.dim = int(k), int(np.prod(box.shape))
        low = np.tile(np.asarray(box.low, np.float32).reshape(-1), self.k)
        high = np.tile(np.asarray(box.high, np.float32).reshape(-1), self.k)
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))
        self.frames = np.zeros((venv.num_envs, self.k, self.dim), np.float32)

    def _stacked(self) -> np.ndarray:
        return self.frames.reshape(self.num_envs, -1).copy()

    def reset(self) -> VecEnvObs:
        obs = np.asarray(self.venv.reset(), np.float32).reshape(self.num_envs, self.dim)
        self.frames[:] = obs[:, None, :]
        return self._stacked()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        obs = np.asarray(obs, np.float32).reshape(self.num_envs, self.dim)
        self.frames[:, :-1] = self.frames[:, 1:].copy()
        self.frames[:, -1] = obs
        for i in np.flatnonzero(dones):
            term = infos[i].get("terminal_observation")
            if term is not None:
                ended = self.frames[i].copy()
                ended[-1] = np.asarray(term, np.float32).reshape(self.dim)
                infos[i]["terminal_observation"] = ended.reshape(-1)
            self.frames[i] = obs[i]  # the next episode's reset observation, as padding
        return self._stacked(), rewards, dones, infos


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
