"""A Stable-Baselines3 ``VecEnv`` over the natively batched env, with SB3's semantics.

SB3's vector envs differ from Gymnasium's: an env that ends is reset within the same step, its
last observation goes into ``infos[i]["terminal_observation"]``,
``infos[i]["TimeLimit.truncated"]`` says whether it was cut off rather than terminated, and
infos are a list of dicts. This adapter gives exactly what ``DummyVecEnv`` over single
:class:`TactileForceEnv` s would, with one Rust call per step.

Stable-Baselines3 is an optional extra (``pip install tactile_gym[train]``); only importing this
module needs it::

    from stable_baselines3 import PPO
    from tactile_gym.sb3 import TactileForceSB3VecEnv

    venv = TactileForceSB3VecEnv("tactile_gym/NutTrack-v0", num_envs=8, obs_mode="ft")
    PPO("MlpPolicy", venv).learn(10_000)
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import (
        VecEnv,
        VecEnvIndices,
        VecEnvObs,
        VecEnvStepReturn,
    )
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "tactile_gym.sb3 needs Stable-Baselines3: pip install 'tactile_gym[train]' "
        "(or stable-baselines3)"
    ) from exc

from tactile_gym.envs._actions import batch_actions
from tactile_gym.errors import StateError, config_error
from tactile_gym.vector import TactileForceVectorEnv

__all__ = ["TactileForceSB3VecEnv"]


class _SubEnv:
    """What ``get_attr`` / ``set_attr`` / ``env_method`` see as env ``i``.

    Reads fall through to the vector env's shared attributes (``render_mode``, ``params``,
    ``desired_force_n``, ...); a few are per env (``np_random``, ``episode_config``,
    ``speed_mm_s``, ``nut_regions()``, ``render()``). ``set_attr`` stores a value on this view
    only: it does not reconfigure the simulation.
    """

    def __init__(self, venv: TactileForceVectorEnv, index: int) -> None:
        self._venv = venv
        self._index = index

    @property
    def np_random(self) -> np.random.Generator | None:
        return self._venv.np_randoms[self._index]

    @property
    def episode_config(self) -> dict[str, Any]:
        return self._venv.episode_configs[self._index]

    @property
    def speed_mm_s(self) -> float:
        return float(self.episode_config["trajectory"]["speed_mm_s"])

    @property
    def unwrapped(self) -> _SubEnv:
        return self

    def nut_regions(self) -> list[tuple[float, float]]:
        return self._venv.core.nut_regions(self._index)

    def render(self) -> npt.NDArray[np.uint8] | None:
        frames = self._venv.render()
        return None if frames is None else frames[self._index]

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self._venv, name)


class TactileForceSB3VecEnv(VecEnv):
    """``num_envs`` envs of ``env_id`` as one SB3 ``VecEnv``.

    ``env_kwargs`` are the env's arguments (see ``TactileForceEnv``) plus ``threads``
    (``autoreset_mode`` is SB3's: a reset within the ending step). In the
    ``"image"`` mode the tactile frames default to ``tactile_layout="channels"`` (3T, H, W),
    the image layout SB3's CNN feature extractors take.
    """

    def __init__(
        self, env_id: str = "tactile_gym/NutTrack-v0", num_envs: int = 1, **env_kwargs: Any
    ) -> None:
        import tactile_gym  # noqa: F401  (registers the ids)

        if "autoreset_mode" in env_kwargs:
            raise config_error("autoreset_mode", "SB3's semantics fix it (a reset within the step)")
        try:
            spec = gym.spec(env_id)
        except gym.error.Error as exc:
            raise config_error("env_id", str(exc)) from None
        entry = spec.vector_entry_point
        if entry is None or not isinstance(entry, str) or not entry.startswith("tactile_gym."):
            raise config_error(
                "env_id", f"{env_id!r} is not a tactile_gym env with a native vector env"
            )
        creator = gym.envs.registration.load_env_creator(entry)
        kwargs = {**spec.kwargs, **env_kwargs}
        kwargs.setdefault("tactile_layout", "channels")
        venv = creator(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        if not isinstance(venv, TactileForceVectorEnv):
            raise config_error("env_id", f"{env_id!r} does not make a TactileForceVectorEnv")
        self.venv = venv
        self._views = [_SubEnv(self.venv, i) for i in range(num_envs)]
        self._actions: npt.NDArray[np.float64] | None = None
        self.env_id = env_id
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )

    # -- SB3 API --------------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        obs, info = self.venv.reset(seed=list(self._seeds))
        self.reset_infos = self._split(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        # Checked here, so that a wrong batch raises ActionError naming the shapes and the
        # envs are not stepped.
        self._actions = batch_actions(actions, self.num_envs).reshape(self.num_envs, 1)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise StateError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        obs, reward, terminated, truncated, info = self.venv.step(actions)
        dones = terminated | truncated
        infos = self._split(info)
        if dones.any():
            finals = self._split(info["final_info"])
            for k in np.flatnonzero(dones):
                self.reset_infos[k] = infos[k]
                infos[k] = finals[k]
                infos[k]["terminal_observation"] = info["final_obs"][k]
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self._views[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._get_indices(indices):
            setattr(self._views[i], attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        return [
            getattr(self._views[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        # The envs are rows of one Rust VecEnv: no gymnasium wrappers sit on them.
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.render_mode}, but get_images() needs 'rgb_array'.",
                stacklevel=2,
            )
            return [None] * self.num_envs
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    # -- helpers --------------------------------------------------------------------------------

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]

    def _split(self, info: dict[str, Any]) -> list[dict[str, Any]]:
        """Gymnasium's batched info (arrays + ``_key`` masks) as SB3's list of dicts."""
        keys = [k for k in info if not k.startswith("_") and k not in ("final_obs", "final_info")]
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k in keys:
            values, mask = info[k], info.get(f"_{k}")
            for i in range(self.num_envs):
                if mask is None or mask[i]:
                    v = values[i]
                    out[i][k] = v.item() if isinstance(v, np.generic) else copy.copy(v)
        return out
