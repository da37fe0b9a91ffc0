"""The controllers the force model is checked under in the loop (``ffpm-loop``) and whose visited
states the dataset coverage report compares with (``dataset-coverage``).

A controller spec is one of:

- ``pid-va``, ``admittance``, ``force-pi``: a built-in law on the TRUE normal force;
  ``LAW@MODE`` reads the force of observation mode MODE instead (``pid-va@ffpm_ewrc``: the law
  on the shipped estimator, as the benchmark runs it);
- ``p-law``: a plain P law on the true force, ``v = 0.05 m/s/N (F - F_d)`` (8.5 times the
  admittance law's gain: it bounces, the kind of controller an RL policy is early in training;
  on the line it gives FFPM MAE 0.79 / 0.01 / 1.45 N at 5 % and 0.81 / 0.02 / 1.34 N at 10 %,
  near issue 17's P-law rows, 0.84 / 0.02 / 1.54 and 0.92 / 0.02 / 1.52: docs/results/
  ffpm_loop.md);
  ``p-law:KP`` with gain KP m/s/N, e.g. ``p-law:0.02`` (a gentler one);
- ``random-velocity``: smooth random velocity commands (the recorder's ``random-velocity``
  driver: ±25 mm/s knots on a weak force spring, guarded), the stand-in for an untrained policy;
- a shipped policy card's name (``ppo-residual-fs4-ft``) or ``policy:NAME``: the card on its own
  observation, frame stack and action mode.

Each runs one episode of ``gymnasium.make`` on the chosen track and speed (the env's own
termination: 25 N, 0.5 s out of contact), with the camera rendering every frame, and returns
the :class:`~tactile_gym.ffpm.record_drivers.Rollout` (every control row, every frame).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tactile_gym.controllers import CONTROLLER_NAMES
from tactile_gym.errors import config_error

from . import record_drivers as rd

__all__ = [
    "P_LAW_GAIN_M_S_N",
    "ControllerSpec",
    "default_controllers",
    "parse_controller",
    "rollout",
]

P_LAW_GAIN_M_S_N = 0.05
ENV_IDS = {"line": "tactile_gym/NutTrack-v0", "circle": "tactile_gym/CircleSlide-v0"}
OBS_MODES = ("oracle", "ft", "ffpm", "ffpm_ewrc")


@dataclass(frozen=True)
class ControllerSpec:
    """A parsed controller: ``kind`` ``"law"``, ``"p-law"``, ``"random-velocity"`` or
    ``"policy"``; ``name`` the law or card; ``obs_mode`` what a law reads; ``gain_m_s_n`` the
    P law's gain."""

    spec: str
    kind: str
    name: str
    obs_mode: str = "oracle"
    gain_m_s_n: float = P_LAW_GAIN_M_S_N


def parse_controller(spec: str) -> ControllerSpec:
    """A spec (module docstring) checked; a bad one is a ``ConfigError`` naming it."""
    name, _, mode = spec.partition("@")
    if name in CONTROLLER_NAMES:
        mode = mode or "oracle"
        if mode not in OBS_MODES:
            raise config_error("controller", f"{spec!r}: observation {mode!r} not in {OBS_MODES}")
        return ControllerSpec(spec, "law", name, mode)
    if mode:
        raise config_error("controller", f"{spec!r}: only a built-in law takes @MODE")
    if name in ("p-law", "random-velocity"):
        return ControllerSpec(spec, name, name)
    if name.startswith("p-law:"):
        return ControllerSpec(spec, "p-law", "p-law", gain_m_s_n=_gain(spec, name[6:]))
    card = name.removeprefix(rd.POLICY_PREFIX)
    if card in rd.shipped_policy_cards():
        return ControllerSpec(spec, "policy", card)
    known = [*CONTROLLER_NAMES, "p-law", "random-velocity", *rd.shipped_policy_cards()]
    raise config_error("controller", f"{spec!r} is not one of {known} (or LAW@MODE)")


def _gain(spec: str, text: str) -> float:
    try:
        kp = float(text)
    except ValueError:
        kp = float("nan")
    if not (0.0 < kp <= 1.0):
        raise config_error("controller", f"{spec!r}: the P gain must be in (0, 1] m/s/N")
    return kp


def default_controllers() -> list[str]:
    """Every built-in law on the true force, every shipped policy, the P law at 0.05 and at
    0.02 m/s/N, random velocity."""
    return [*CONTROLLER_NAMES, *rd.shipped_policy_cards(), "p-law", "p-law:0.02", "random-velocity"]


def _make_env(
    c: ControllerSpec, track: str, speed_pct: float, sensor: str | None = None
) -> tuple[Any, int]:
    """The controller's env; ``sensor`` (a :func:`tactile_gym.config.sensor_preset` name) is
    merged into its config, so only the images change."""
    import gymnasium as gym

    import tactile_gym  # noqa: F401  (registers the ids)
    from tactile_gym.benchmarks.entrants import load_card
    from tactile_gym.config import deep_merge, sensor_preset

    extra = sensor_preset(sensor) if sensor is not None else {}
    if c.kind == "policy":
        card = load_card(rd.shipped_policy_cards()[c.name])
        kw = {**card.env_kwargs, "track": track, "speed_pct": float(speed_pct)}
        if extra:
            kw["config"] = deep_merge(kw.get("config") or {}, extra)
        return gym.make(card.env_id, **kw), card.frame_stack
    env = gym.make(
        ENV_IDS[track],
        obs_mode=c.obs_mode,
        action_mode="velocity",
        speed_pct=float(speed_pct),
        config=extra or None,
    )
    return env, 1


class _LawActor:
    """A normal-axis law as ``act(info) -> action``: a built-in law reads the observed force
    (``info["force_estimate"]``), the P law and random velocity the true force."""

    def __init__(self, c: ControllerSpec, cfg: dict[str, Any], duration_s: float, seed: int):
        from tactile_gym import _core

        task = cfg["task"]
        self.fd, self.vmax = float(task["desired_force_n"]), float(task["max_action_velocity_m_s"])
        self.dt = 1.0 / float(cfg["rates"]["control_hz"])
        self.kind, self.kp = c.kind, c.gain_m_s_n
        if c.kind == "law":
            self.law: Any = _core.Controller(c.name, json.dumps(task["controller"]))
        elif c.kind == "random-velocity":
            self.law = rd.RandomVelocity(np.random.default_rng([int(seed), 0x5EED]), duration_s)

    def __call__(self, info: dict[str, Any]) -> np.ndarray:
        if self.kind == "law":
            v = self.law.command(float(info["force_estimate"][2]), self.fd, self.dt)
        elif self.kind == "p-law":
            v = self.kp * (float(info["force_true"][2]) - self.fd)
        else:
            v = self.law.command(float(info["time_s"]), float(info["force_true"][2]), self.dt)
        return np.array([min(max(v / self.vmax, -1.0), 1.0)], dtype=np.float64)


def rollout(
    spec: str | ControllerSpec,
    track: str = "line",
    speed_pct: float = 5.0,
    seed: int = 0,
    *,
    max_steps: int | None = None,
    sensor: str | None = None,
) -> rd.Rollout:
    """One episode of ``spec`` on ``track`` at ``speed_pct`` % of the robot's top speed, reset
    with ``seed``, on sensor build ``sensor`` (default the env's); every control row and camera
    frame (``desired_n`` is the task's 2 N)."""
    import gymnasium as gym

    from tactile_gym.benchmarks.entrants import OnnxActor, load_card

    c = parse_controller(spec) if isinstance(spec, str) else spec
    if track not in ENV_IDS:
        raise config_error("track", f"{track!r} is not one of {list(ENV_IDS)}")
    env, stack = _make_env(c, track, speed_pct, sensor)
    base: Any = env.unwrapped
    base.core.set_render_camera(True)
    if stack > 1:
        env = gym.wrappers.FrameStackObservation(env, stack)
    obs, info = env.reset(seed=int(seed))
    cfg = base.episode_config
    if c.kind == "policy":
        actor = OnnxActor(load_card(rd.shipped_policy_cards()[c.name]), env.observation_space)
    law = None if c.kind == "policy" else _LawActor(c, cfg, base.core.track_duration_s, seed)
    rows = rd.RowRecorder()
    desired = float(cfg["task"]["desired_force_n"])
    rows.add(info, desired, base.core.image)
    terminated = truncated = False
    steps, limit = 0, max_steps if max_steps is not None else 10**9
    while not (terminated or truncated) and steps < limit:
        action = actor(obs) if law is None else law(info)
        obs, _, terminated, truncated, info = env.step(action)
        rows.add(info, desired, base.core.image)
        steps += 1
    env.close()
    return rows.rollout(terminated, truncated)


def rollouts(
    specs: Sequence[str], track: str, speeds_pct: Sequence[float], episodes: int, seed: int
) -> dict[tuple[str, float], list[rd.Rollout]]:
    """``episodes`` rollouts of each (controller, speed), reset seeds ``seed + i`` (the same
    for every controller, so they ride the same noise draws)."""
    return {
        (s, float(v)): [rollout(s, track, v, seed + i) for i in range(episodes)]
        for s in specs
        for v in speeds_pct
    }
