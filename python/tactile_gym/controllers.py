"""The built-in force controllers (Rust) and one-episode runs of them.

``run_controller`` runs an episode either entirely in Rust (``engine="rust"``, for the oracle and
F/T observation modes) or step by step through the Gymnasium env (``engine="python"``, any mode).
Both give the same trace, bit for bit: each step the controller reads the observed normal force
(``info["force_estimate"][2]``: the true force, the F/T reading, or a learned estimate) and its
velocity command becomes the action ``clip(command / task.max_action_velocity_m_s, -1, 1)``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from tactile_gym import _core
from tactile_gym._core import CONTROLLER_NAMES, Controller
from tactile_gym.errors import ConfigError

__all__ = ["CONTROLLER_NAMES", "TRACE_KEYS", "Controller", "TraceRecorder", "run_controller"]

#: Per-sample arrays of a trace (row 0 is the reset state).
TRACE_KEYS = (
    "time_s",
    "force_true",
    "force_measured",
    "force_estimate",
    "position_m",
    "in_nut_region",
    "progress",
    "command_m_s",
    "reward",
)
#: The ``info`` field a trace key is read from where the names differ (the measured force is
#: the wrench's first three entries); ``reward`` is the step's return value, not in ``info``.
_INFO_FIELD = {"force_measured": "wrench_measured"}


def _env_id(env_id: str) -> str:
    return env_id if "/" in env_id else f"tactile_gym/{env_id}"


def run_controller(
    env_id: str = "tactile_gym/NutTrack-v0",
    controller: str = "pid-va",
    *,
    seed: int = 0,
    obs_mode: str = "oracle",
    engine: str = "auto",
    max_steps: int | None = None,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One episode of ``controller`` on ``env_id``; returns the trace (see ``TRACE_KEYS``) plus
    ``nut_regions`` (K, 2), ``terminated``, ``truncated``, ``steps``, ``desired_force_n``,
    ``control_dt``, ``speed_mm_s`` and ``engine``.

    ``engine``: ``"rust"``, ``"python"`` or ``"auto"`` (Rust where the mode allows).
    """
    if controller not in CONTROLLER_NAMES:
        raise ConfigError(
            f"invalid config field `controller`: {controller!r} is not one of "
            f"{list(CONTROLLER_NAMES)}"
        )
    if engine not in ("auto", "rust", "python"):
        raise ConfigError(
            f"invalid config field `engine`: {engine!r} is not one of 'auto', 'rust', 'python'"
        )
    if env_kwargs.get("action_mode", "velocity") != "velocity":
        raise ConfigError(
            "invalid config field `action_mode`: a built-in controller drives the velocity action "
            "mode"
        )
    rust_ok = obs_mode in ("oracle", "ft")
    if engine == "rust" and not rust_ok:
        raise ConfigError(
            "invalid config field `engine`: 'rust' runs obs_mode 'oracle' or 'ft', not "
            f"{obs_mode!r}"
        )
    use_rust = rust_ok and engine != "python"

    import tactile_gym  # noqa: F401  (registers the ids)

    env = gym.make(_env_id(env_id), obs_mode=obs_mode, **env_kwargs)
    base: Any = env.unwrapped  # the tactile_gym env under the wrappers
    obs, info = env.reset(seed=seed)
    cfg = base.episode_config
    task = cfg["task"]
    fd, vmax = float(task["desired_force_n"]), float(task["max_action_velocity_m_s"])
    dt = 1.0 / float(cfg["rates"]["control_hz"])
    if use_rust:
        # The env's reset drew the episode (randomisation, seed); the same episode runs in Rust.
        trace = _core.rollout_controller(
            json.dumps(cfg), controller, base.episode_seed, obs_mode, max_steps
        )
    else:
        trace = _python_loop(env, controller, info, task, fd, vmax, dt, max_steps)
    env.close()
    trace.update(
        desired_force_n=fd,
        control_dt=dt,
        speed_mm_s=float(cfg["trajectory"]["speed_mm_s"]),
        engine="rust" if use_rust else "python",
    )
    return trace


class TraceRecorder:
    """Collects one episode's per-step ``info`` into the ``TRACE_KEYS`` arrays of a trace; the
    one recorder of the single env and (with ``index``) of one env of a vector env."""

    def __init__(self) -> None:
        self.rows: dict[str, list[Any]] = {k: [] for k in TRACE_KEYS}

    def record(self, info: Mapping[str, Any], reward: float, index: int | None = None) -> None:
        """Appends one step; ``index`` picks env ``index`` of a vector env's batched ``info``."""

        def field(key: str) -> Any:
            return info[key] if index is None else info[key][index]

        r = self.rows
        for key in TRACE_KEYS[:-1]:
            value = field(_INFO_FIELD.get(key, key))
            r[key].append(np.asarray(value)[:3] if key == "force_measured" else value)
        r["reward"].append(reward)

    def arrays(self, nut_regions: Any) -> dict[str, Any]:
        out: dict[str, Any] = {
            k: np.array(v, dtype=bool if k == "in_nut_region" else np.float64)
            for k, v in self.rows.items()
        }
        out["nut_regions"] = np.array(nut_regions, dtype=np.float64).reshape(-1, 2)
        return out


def _python_loop(
    env: gym.Env[Any, Any],
    controller: str,
    info: dict[str, Any],
    task: dict[str, Any],
    fd: float,
    vmax: float,
    dt: float,
    max_steps: int | None,
) -> dict[str, Any]:
    law = Controller(controller, json.dumps(task["controller"]))
    rec = TraceRecorder()
    record = rec.record
    record(info, 0.0)
    steps, terminated, truncated = 0, False, False
    limit = max_steps if max_steps is not None else np.iinfo(np.int64).max
    while steps < limit and not (terminated or truncated):
        command = law.command(float(info["force_estimate"][2]), fd, dt)
        # float64, not the action space's float32: the Rust loop uses the command unrounded.
        action = np.array([min(max(command / vmax, -1.0), 1.0)], dtype=np.float64)
        _, reward, terminated, truncated, info = env.step(action)
        record(info, float(reward))
        steps += 1
    out = rec.arrays(env.unwrapped.nut_regions())  # type: ignore[attr-defined]
    out.update(terminated=bool(terminated), truncated=bool(truncated), steps=steps)
    return out
