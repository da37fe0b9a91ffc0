"""A natively batched Gymnasium ``VectorEnv`` over the Rust ``VecEnv`` (like
``CartPoleVectorEnv``): one Rust call steps every env, in parallel, with the GIL released.

Each env behaves exactly like a :class:`~tactile_gym.envs.nut_track.TactileForceEnv` with the
same arguments: ``reset(seed=s)`` seeds env ``i`` with ``s + i`` and its rows then equal those
of a single env reset with that seed and fed the same actions, autoresets included.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from tactile_gym import _core
from tactile_gym.config import DomainRandomization
from tactile_gym.envs._common import OBS_NAMES, BatchFrameStack, EnvParams, batch_actions, state_obs
from tactile_gym.envs._render import ForceHistory, render_frame
from tactile_gym.errors import ConfigError, StateError
from tactile_gym.estimators import ForceEstimator, as_estimate

__all__ = ["CircleSlideVectorEnv", "TactileForceVectorEnv"]


def _autoreset_mode(value: AutoresetMode | str) -> AutoresetMode:
    if isinstance(value, AutoresetMode):
        return value
    for mode in AutoresetMode:
        if value in (mode.value, mode.name, mode.name.lower()):
            return mode
    raise ConfigError(
        f"invalid config field `autoreset_mode`: {value!r} is not one of {[m.name.lower() for m in AutoresetMode]}"
    )


class TactileForceVectorEnv(VectorEnv[Any, npt.NDArray[np.float32], Any]):
    """``num_envs`` copies of :class:`~tactile_gym.envs.nut_track.TactileForceEnv` stepped as one.

    The arguments are those of ``TactileForceEnv`` (see its docstring for the spaces, rewards
    and episode end), plus:

    - ``num_envs``: number of envs, 1-4096;
    - ``threads``: worker threads of the Rust pool (0: one per core), which are also the
      ONNX Runtime threads of the batched FFPM call in the ``ffpm`` modes; the pool is rebuilt
      after a ``fork``;
    - ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default: the step after an episode
      ended returns that env's reset observation with reward 0 and ignores its action),
      ``SAME_STEP`` (the reset happens within the ending step; the final observation and info
      are in ``infos["final_obs"]`` / ``infos["final_info"]``) or ``DISABLED`` (reset ended
      envs with ``reset(options={"reset_mask": mask})``).

    ``infos`` maps each key of the single env's ``info`` to an array with one row per env, with
    the usual ``"_key"`` masks. ``render()`` returns one picture per env.
    Pickling keeps the arguments only: an unpickled vector env is fresh and must be reset.
    """

    metadata: dict[str, Any] = {
        "render_modes": ["rgb_array"],
        "render_fps": 200,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        speed_pct: float | None = None,
        speed_mm_s: float | None = None,
        desired_force_n: float = 2.0,
        obs_mode: str = "oracle",
        action_mode: str = "velocity",
        render_mode: str | None = None,
        roughness_rms_m: float | None = None,
        nut_positions_m: Sequence[Sequence[float]] | None = None,
        domain_randomization: bool = False,
        randomization: DomainRandomization | None = None,
        frames: int = 4,
        tactile_layout: str = "frames",
        config: Mapping[str, Any] | None = None,
        track: str = "line",
        ffpm_model: str | os.PathLike[str] | None = None,
        ewrc: Mapping[str, Any] | None = None,
        threads: int = 0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    ) -> None:
        env_kwargs: dict[str, Any] = dict(
            speed_pct=speed_pct,
            speed_mm_s=speed_mm_s,
            desired_force_n=desired_force_n,
            obs_mode=obs_mode,
            action_mode=action_mode,
            render_mode=render_mode,
            roughness_rms_m=roughness_rms_m,
            nut_positions_m=nut_positions_m,
            domain_randomization=domain_randomization,
            randomization=randomization,
            frames=frames,
            tactile_layout=tactile_layout,
            config=config,
            track=track,
            ffpm_model=ffpm_model,
            ewrc=ewrc,
        )
        self._init_kwargs = {
            **env_kwargs,
            "num_envs": num_envs,
            "threads": threads,
            "autoreset_mode": autoreset_mode,
        }
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or not 1 <= num_envs <= 4096
        ):
            raise ConfigError(f"invalid config field `num_envs`: {num_envs!r} is outside [1, 4096]")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
            raise ConfigError(f"invalid config field `threads`: {threads!r} must be an int >= 0")
        self.params = p = EnvParams.build(**env_kwargs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.metadata = {
            **type(self).metadata,
            "render_fps": int(p.config["rates"]["control_hz"]),
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_observation_space = p.observation_space()
        self.single_action_space = p.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n = self.num_envs
        self._core = _core.VecEnv(p.config_json, n, p.force_source, p.action_mode, int(threads))
        if p.needs_camera:
            self._core.set_render_camera(True)
        # The batched FFPM call runs between the parallel physics steps, so it may use the
        # pool's cores (a single env keeps one thread: it is the latency case).
        ffpm = p.rust_estimator(n, threads=int(threads) if n > 1 else 1)
        if ffpm is not None:
            # FFPM (+ EWRC) runs inside the Rust step, batched over the envs whose camera ticked.
            self._core.attach_estimator(ffpm)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self.episode_configs: list[dict[str, Any]] = [p.config] * n
        self._frames = (
            BatchFrameStack(n, p.frames, p.image_shape, p.tactile_layout) if p.image_obs else None
        )
        self._estimators: list[ForceEstimator] | None = None
        if ffpm is None and p.uses_estimator:
            # Registered Python estimators, one per env.
            self._estimators = [est for est in (p.estimator() for _ in range(n)) if est is not None]
        self._estimates = np.zeros((n, 3))
        self._histories = (
            [ForceHistory(p.control_dt) for _ in range(n)] if render_mode is not None else None
        )
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._ready = np.zeros(n, dtype=np.bool_)

    # -- the Gymnasium API --------------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Any, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
            super().reset(seed=int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ConfigError(f"invalid config field `seed`: {len(seeds)} seeds for {n} envs")
        mask = np.ones(n, dtype=np.bool_)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=np.bool_)
            if mask.shape != (n,):
                raise ConfigError(
                    f"invalid config field `reset_mask`: shape {mask.shape}, expected ({n},)"
                )
        rows: dict[int, tuple[npt.NDArray[np.float64], dict[str, Any]]] = {}
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            rows[int(i)] = self._reset_env(int(i))
        self._autoreset[mask] = False
        self._ready[mask] = True
        obs64 = self._core.observations()
        info = self._batched_infos([rows[i][1] for i in sorted(rows)], np.flatnonzero(mask))
        return self._observation(obs64), info

    def step(
        self, actions: Any
    ) -> tuple[
        Any, npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]
    ]:
        a = batch_actions(actions, self.num_envs)
        if not self._ready.all():
            raise StateError("call reset() before step(): some envs have never been reset")
        mode = self.autoreset_mode
        mask: npt.NDArray[np.bool_] | None = None
        if mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            for i in np.flatnonzero(self._autoreset):
                self._reset_env(int(i))
            mask = ~self._autoreset
        obs64, reward, terminated, truncated, info = self._core.step(a, mask)
        stepped = np.ones(self.num_envs, np.bool_) if mask is None else mask
        obs64 = self._after_step(obs64, info, info["camera_ticked"] & stepped)
        done = terminated | truncated
        self._record(info, stepped)
        if mode == AutoresetMode.SAME_STEP and done.any():
            info = self._reset_within_step(obs64, info, done)
        else:
            self._add_masks(info)
        if mode == AutoresetMode.DISABLED:
            self._ready &= ~done
        self._autoreset = done
        return self._observation(obs64), reward, terminated, truncated, info

    def render(self) -> tuple[npt.NDArray[np.uint8], ...] | None:
        if self._histories is None:
            return None
        images = self._core.images()
        return tuple(
            render_frame(images[i], h, self.params.desired_force_n)
            for i, h in enumerate(self._histories)
        )

    def close_extras(self, **kwargs: Any) -> None:
        pass

    # -- helpers --------------------------------------------------------------------------------

    def _reset_env(self, i: int) -> tuple[npt.NDArray[np.float64], dict[str, Any]]:
        rng = self._rngs[i]
        if rng is None:
            rng, _ = seeding.np_random(None)
            self._rngs[i] = rng
        cfg, text, core_seed = self.params.episode_config(rng)
        obs64, info = self._core.reset_one(i, core_seed, text)
        self.episode_configs[i] = cfg
        if self._estimators is not None:
            frame = self._core.image(i)
            self._estimates[i] = as_estimate(
                self._estimators[i].reset(frame, info["wrench_measured"])
            )
            self._core.set_external_estimates(self._estimates)
            info["force_estimate"] = self._estimates[i].copy()
            obs64 = self._core.observations()[i]
        if self._frames is not None:
            self._frames.reset(i, self._core.image(i))
        if self._histories is not None:
            self._histories[i].clear()
            self._histories[i].push(
                info["time_s"],
                info["force_true"][2],
                info["force_estimate"][2],
                info["in_nut_region"],
            )
        return obs64, info

    def _after_step(
        self, obs64: npt.NDArray[np.float64], info: dict[str, Any], ticked: npt.NDArray[np.bool_]
    ) -> npt.NDArray[np.float64]:
        """Feeds new camera frames to the frame stacks and estimators."""
        if self._estimators is not None:
            info["force_estimate"] = self._estimates.copy()
        if not ticked.any() or (self._frames is None and self._estimators is None):
            return obs64
        images = self._core.images()
        idx = np.flatnonzero(ticked)
        if self._frames is not None:
            self._frames.push(idx, images)
        if self._estimators is not None:
            wrench = info["wrench_measured"]
            for i in idx:
                self._estimates[i] = as_estimate(self._estimators[i].update(images[i], wrench[i]))
            self._core.set_external_estimates(self._estimates)
            info["force_estimate"] = self._estimates.copy()
            obs64 = self._core.observations()
        return obs64

    def _reset_within_step(
        self, obs64: npt.NDArray[np.float64], info: dict[str, Any], done: npt.NDArray[np.bool_]
    ) -> dict[str, Any]:
        final_obs = np.full(self.num_envs, None, dtype=object)
        final_info = {k: v.copy() for k, v in info.items()}
        self._add_masks(final_info, done)
        finals = self._observation(obs64)
        for i in np.flatnonzero(done):
            final_obs[i] = (
                {k: v[i] for k, v in finals.items()} if isinstance(finals, dict) else finals[i]
            )
            row, reset_info = self._reset_env(int(i))
            obs64[i] = row
            for k, v in reset_info.items():
                info[k][i] = v
        self._add_masks(info)
        info["final_obs"], info["_final_obs"] = final_obs, done.copy()
        info["final_info"], info["_final_info"] = final_info, done.copy()
        return info

    def _observation(self, obs64: npt.NDArray[np.float64]) -> Any:
        state = state_obs(obs64)
        if self._frames is None:
            return state
        return {"tactile": self._frames.get(), "state": state}

    def _batched_infos(
        self, infos: list[dict[str, Any]], idx: npt.NDArray[np.intp]
    ) -> dict[str, Any]:
        out: dict[str, Any] = {}
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[idx] = True
        for key in infos[0] if infos else ():
            first = np.asarray(infos[0][key])
            arr = np.zeros((self.num_envs, *first.shape), dtype=first.dtype)
            for i, info in zip(idx, infos):
                arr[i] = info[key]
            out[key], out[f"_{key}"] = arr, mask.copy()
        return out

    def _add_masks(self, info: dict[str, Any], mask: npt.NDArray[np.bool_] | None = None) -> None:
        m = np.ones(self.num_envs, dtype=np.bool_) if mask is None else mask
        for key in [k for k in info if not k.startswith("_")]:
            info[f"_{key}"] = m.copy()

    def _record(self, info: dict[str, Any], stepped: npt.NDArray[np.bool_]) -> None:
        if self._histories is None:
            return
        ft, fe, t, nut = (
            info["force_true"],
            info["force_estimate"],
            info["time_s"],
            info["in_nut_region"],
        )
        for i in np.flatnonzero(stepped):
            self._histories[i].push(float(t[i]), float(ft[i, 2]), float(fe[i, 2]), bool(nut[i]))

    # -- extras ---------------------------------------------------------------------------------

    @property
    def core(self) -> _core.VecEnv:
        """The Rust VecEnv."""
        return self._core

    @property
    def np_randoms(self) -> list[np.random.Generator | None]:
        """Each env's generator (``None`` until its first reset)."""
        return list(self._rngs)

    @property
    def obs_names(self) -> tuple[str, ...]:
        return OBS_NAMES

    @property
    def obs_mode(self) -> str:
        return self.params.obs_mode

    @property
    def action_mode(self) -> str:
        return self.params.action_mode

    @property
    def desired_force_n(self) -> float:
        return self.params.desired_force_n

    @property
    def control_dt(self) -> float:
        return self.params.control_dt

    def __getstate__(self) -> dict[str, Any]:
        return {"kwargs": self._init_kwargs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])  # type: ignore[misc]


class CircleSlideVectorEnv(TactileForceVectorEnv):
    """:class:`TactileForceVectorEnv` on the 50 mm circle (``tactile_gym/CircleSlide-v0``)."""

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        kwargs.setdefault("track", "circle")
        super().__init__(num_envs, **kwargs)
