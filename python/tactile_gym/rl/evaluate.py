"""One scoring path for every controller, and the ``tactile-gym compare`` pipeline.

A controller is a built-in law (``pid-va``, ``admittance``, ``force-pi``: Rust, acting on the
observed force) or a v2 policy card (a shipped name, or a card / ``.onnx`` path), run by the
benchmark runner's loop on its card's own obs mode (``policy_trace``). Each episode gives a
trace with the same keys (``tactile_gym.controllers.TRACE_KEYS``) and every trace is scored by
:func:`score_trace` on the TRUE normal force, with ``tactile_gym.metrics`` plus how far along
the track the episode got.

Episodes ``k = 0..N-1`` of every controller use the env seed ``seed + k`` on the same track, so
each controller meets the same plate, F/T noise and camera noise.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tactile_gym._core import CONTROLLER_NAMES
from tactile_gym.controllers import run_controller
from tactile_gym.errors import ConfigError, TactileGymError, config_error
from tactile_gym.metrics import metrics_from_trace
from tactile_gym.rl.compare_output import result_json, write_outputs
from tactile_gym.rl.compare_result import (
    DEFAULT_BUILTINS,
    DEFAULT_CONTROLLERS,
    DEFAULT_OBS,
    DEFAULT_SPEEDS,
    SCORE_KEYS,
    CompareResult,
)

if TYPE_CHECKING:
    from tactile_gym.rl.policies import PolicyController

__all__ = [
    "DEFAULT_CONTROLLERS",
    "DEFAULT_OBS",
    "DEFAULT_SPEEDS",
    "SCORE_KEYS",
    "CompareResult",
    "aggregate",
    "obs_mode_available",
    "policy_trace",
    "result_json",
    "run_compare",
    "run_episode",
    "score_trace",
    "write_outputs",
]


def _env_id(env_id: str) -> str:
    return env_id if "/" in env_id else f"tactile_gym/{env_id}"


# -- scoring -----------------------------------------------------------------------------------


def score_trace(trace: Mapping[str, Any], desired_n: float | None = None) -> dict[str, Any]:
    """Metrics of one episode on its TRUE normal force (see ``tactile_gym.metrics``), plus
    ``track_done`` (share of the track covered when it ended) and ``terminated`` (ended early by
    the safety force or a contact loss; its metrics cover the part it ran)."""
    fd = float(trace["desired_force_n"] if desired_n is None else desired_n)
    m = metrics_from_trace(trace, fd)
    out = {k: m[k] for k in SCORE_KEYS if k in m}
    progress = np.asarray(trace.get("progress", [1.0]), dtype=np.float64)
    out["track_done"] = float(progress[-1]) if progress.size else 0.0
    out["terminated"] = bool(trace.get("terminated", False))
    out["rmse_track_n"] = rmse_track(out["rmse_n"], int(m["samples"]), out["track_done"], fd)
    return out


def rmse_track(rmse_n: float, samples: int, track_done: float, desired_n: float) -> float:
    """RMSE over the whole track when an episode ended early: the steps it did not run (from its
    length and the share of the track done) count as lost contact, ``e = -F_d``."""
    if track_done >= 1.0 - 1e-9 or samples == 0:
        return float(rmse_n)
    missing = samples * (1.0 - track_done) / max(track_done, 1e-3)
    return float(math.sqrt((rmse_n**2 * samples + missing * desired_n**2) / (samples + missing)))


# -- running episodes --------------------------------------------------------------------------


def obs_mode_available(env_id: str, obs_mode: str) -> str | None:
    """``None`` if the env can be built and reset with ``obs_mode``, else why not (the env's
    error)."""
    import gymnasium as gym

    import tactile_gym  # noqa: F401  (registers the ids)

    try:
        env = gym.make(_env_id(env_id), obs_mode=obs_mode)
        env.reset(seed=0)
        env.close()
    except TactileGymError as exc:  # ConfigError (unknown mode), ModelError (no FFPM model), ...
        return f"{type(exc).__name__}: {exc}"
    return None


def policy_trace(
    policy: PolicyController,
    *,
    env_id: str = "tactile_gym/NutTrack-v0",
    seed: int = 0,
    obs_mode: str | None = None,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One episode of a policy card, through the benchmark runner's loop (``gymnasium.make``
    with the card's observation and action, ``FrameStackObservation``, the ONNX actor).

    A card runs only on its own ``obs_mode``: another ``obs_mode`` is a ``ConfigError``."""
    from tactile_gym.benchmarks.runner import policy_trace as runner_trace
    from tactile_gym.benchmarks.suite import Track

    if obs_mode is not None and obs_mode != policy.obs_mode:
        raise config_error(
            "obs",
            f"policy {policy.name} runs on obs {policy.obs_mode!r} (its card's obs_mode), "
            f"not {obs_mode!r}",
        )
    kw = {k: v for k, v in env_kwargs.items() if v is not None}
    track = Track(f"{policy.name}-seed{seed}", "custom", "", _env_id(env_id), kw, seed, -1, None)
    return runner_trace(policy.entrant, track)


def run_episode(
    controller: str | Any,
    *,
    env_id: str = "tactile_gym/NutTrack-v0",
    speed_pct: float | None = 2.0,
    obs_mode: str = "oracle",
    seed: int = 0,
    max_steps: int | None = None,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One episode of a built-in law (by name) or a policy (a ``PolicyController``, a shipped
    name or a card / ``.onnx`` path); the trace has ``TRACE_KEYS`` and the episode's settings
    (a policy's: ``policy_trace``, on its card's own obs mode).

    ``env_kwargs`` are the env's arguments (``speed_mm_s`` instead of ``speed_pct=None``,
    ``desired_force_n``, ``domain_randomization``, ``config``, ...); a policy's env gets the
    policy's action mode."""
    kw = dict(env_kwargs)
    if speed_pct is not None:
        kw["speed_pct"] = speed_pct
    if isinstance(controller, str) and controller in CONTROLLER_NAMES:
        return run_controller(
            env_id, controller, seed=seed, obs_mode=obs_mode, max_steps=max_steps, **kw
        )
    if max_steps is not None:
        raise config_error("max_steps", "applies to the built-in laws only, not to a policy")
    if isinstance(controller, (str, os.PathLike)):
        from tactile_gym.rl.policies import load_controller

        controller = load_controller(os.fspath(controller))
    kw.pop("action_mode", None)
    return policy_trace(controller, env_id=env_id, seed=seed, obs_mode=obs_mode, **kw)


# -- aggregation -------------------------------------------------------------------------------


def _mean_std(values: Iterable[Any]) -> tuple[float, float]:
    v = np.array([np.nan if x is None else float(x) for x in values], dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std())


def aggregate(scores: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean and (population) std over episodes of each score; ``None`` entries (no nut samples)
    are left out; ``terminated`` becomes a count."""
    out: dict[str, Any] = {
        "episodes": len(scores),
        "terminated": int(sum(bool(s["terminated"]) for s in scores)),
    }
    for k in SCORE_KEYS:
        if k in ("terminated", "samples"):
            continue
        out[f"{k}_mean"], out[f"{k}_std"] = _mean_std(s.get(k) for s in scores)
    return out


# -- the comparison ----------------------------------------------------------------------------


def resolve_controllers(spec: str | Sequence[str]) -> list[str]:
    """``"all"`` (the built-ins and every shipped policy) or a list / comma list of names."""
    from tactile_gym.rl.policies import list_policies

    names = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    out: list[str] = []
    for n in names:
        if n == "all":
            out += [*DEFAULT_BUILTINS, *list_policies()]
        elif n == "policies":
            out += list(list_policies())
        else:
            out.append(n)
    return list(dict.fromkeys(out))


_LAW_DESCRIPTIONS = {
    "pid-va": "PID variable admittance (Eq. 25-26), Rust",
    "admittance": "fixed-gain admittance v = dF/B, Rust",
    "force-pi": "force PI loop, Rust",
}


def _describe(name: str, policy: PolicyController | None) -> str:
    """One line on a controller: a law's kind, or what a policy card sees, does, was trained on."""
    if policy is None:
        return _LAW_DESCRIPTIONS.get(name, "built-in law")
    first = f"{policy.algo.upper()} policy card (ONNX actor), action mode `{policy.action_mode}`"
    if policy.action_mode == "residual":
        scale = policy.entrant.action_config.get("residual_velocity_m_s", 0.02)
        first += f" (PID-VA + a × {scale:g} m/s)"
    stack = f", stacked over {policy.frame_stack} steps" if policy.frame_stack > 1 else ""
    parts = [first, f"sees obs `{policy.obs_mode}` only{stack}"]
    training = policy.meta.get("training") or {}
    steps = training.get("timesteps") or (training.get("spec") or {}).get("timesteps")
    if steps:
        parts.append(f"{int(steps):,} steps")
    for key in ("trained_on", "selected_on"):
        if training.get(key):
            parts.append(f"{key.replace('_', ' ')} {training[key]}")
    return ", ".join(parts)


def _check_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> None:
    """Builds the env once with ``env_kwargs``, so that an unknown keyword (gymnasium's
    ``TypeError``) is a ``ConfigError`` before any episode runs."""
    import gymnasium as gym

    try:
        gym.make(env_id, **dict(env_kwargs)).close()
    except TypeError as exc:
        raise ConfigError(f"invalid config field `env_kwargs`: {exc}") from None


def _labelled_controllers(controllers: str | Sequence[str]) -> dict[str, PolicyController | None]:
    """Label → policy (None for a built-in law), in the order asked; a policy given by path is
    labelled by its file name (``models/x/ppo.json`` -> ``ppo``)."""
    from tactile_gym.rl.policies import load_controller

    names = resolve_controllers(controllers)
    if not names:
        raise ConfigError("invalid config field `controllers`: no controller to compare")
    labels: dict[str, str] = {}
    for n in names:
        by_path = n not in CONTROLLER_NAMES and n.endswith((".onnx", ".json"))
        label = Path(n).stem if by_path else n
        labels[n] = label if label not in labels.values() else n
    return {labels[n]: (None if n in CONTROLLER_NAMES else load_controller(n)) for n in names}


#: The per-step keys a comparison keeps of each row's first episode (for the figures).
_PLOT_TRACE_KEYS = ("time_s", "force_true", "in_nut_region", "desired_force_n", "terminated")


def _row_traces(
    name: str,
    policy: PolicyController | None,
    obs: str,
    speed: float,
    res: CompareResult,
    env_id: str,
    env_kwargs: Mapping[str, Any],
) -> Iterator[dict[str, Any]]:
    """The row's episodes, one by one: a law through ``run_episode``, a policy card through the
    benchmark runner's loop (``policy_trace``)."""
    for sd in (res.seed + k for k in range(res.episodes)):
        if policy is not None:
            yield policy_trace(policy, env_id=env_id, seed=sd, speed_pct=speed, **env_kwargs)
        else:
            yield run_episode(
                name, env_id=env_id, speed_pct=speed, obs_mode=obs, seed=sd, **env_kwargs
            )


def _obs_only_notes(
    policies: Mapping[str, PolicyController | None], obs_modes: Sequence[str]
) -> dict[str, str]:
    """Why a policy card has rows on one obs mode only (or none, when its mode is not run)."""
    notes = {}
    for name, p in policies.items():
        if p is None:
            continue
        where = (
            "its rows of the other obs modes are left empty"
            if p.obs_mode in obs_modes
            else "that mode is not among the obs run here, so it has no rows"
        )
        notes[name] = (
            f"runs only on obs `{p.obs_mode}`, its card's obs_mode (a policy acts on the "
            f"observation it was trained on): {where}"
        )
    return notes


def _jobs(
    res: CompareResult, policies: Mapping[str, PolicyController | None]
) -> list[tuple[str, str, float]]:
    """(controller, obs, speed) rows to run: laws on every obs mode, a card on its own."""
    return [
        (n, o, s)
        for o in res.obs_modes
        for s in res.speeds
        for n, p in policies.items()
        if p is None or p.obs_mode == o
    ]


def run_compare(
    controllers: str | Sequence[str] = DEFAULT_CONTROLLERS,
    speeds: Sequence[float] = DEFAULT_SPEEDS,
    obs_modes: Sequence[str] = DEFAULT_OBS,
    *,
    episodes: int = 3,
    seed: int = 0,
    env_id: str = "tactile_gym/NutTrack-v0",
    progress: bool = True,
    env_kwargs: Mapping[str, Any] | None = None,
    log: Callable[[str], None] = print,
) -> CompareResult:
    """Every controller x speed x obs mode, ``episodes`` seeds each, scored on the true force
    (a policy card only on its own obs mode)."""
    from tqdm import tqdm

    if episodes < 1:
        raise ConfigError("invalid config field `episodes`: must be >= 1")
    env_id = _env_id(env_id)
    policies = _labelled_controllers(controllers)
    if env_kwargs:
        _check_env_kwargs(env_id, env_kwargs)
    kw = dict(env_kwargs or {})
    res = CompareResult(
        env_id,
        list(policies),
        [float(s) for s in speeds],
        [],
        episodes,
        seed,
        env_kwargs=kw or None,
    )
    for mode in obs_modes:
        why = obs_mode_available(env_id, mode)
        if why is None:
            res.obs_modes.append(mode)
        else:
            res.skipped_obs[mode] = why
            log(f"compare: skipping obs {mode!r}: {why}")
    res.described = {n: _describe(n, p) for n, p in policies.items()}
    res.obs_only = _obs_only_notes(policies, res.obs_modes)
    jobs = _jobs(res, policies)
    t0 = time.perf_counter()
    bar = tqdm(total=len(jobs) * episodes, desc="compare", unit="ep", disable=not progress)
    for name, obs, speed in jobs:
        bar.set_postfix_str(f"{name} {obs} {speed:g}%")
        scores = []
        for k, trace in enumerate(_row_traces(name, policies[name], obs, speed, res, env_id, kw)):
            sc = score_trace(trace)
            scores.append(sc)
            res.episode_scores.append(
                {"controller": name, "obs": obs, "speed_pct": speed, "seed": seed + k, **sc}
            )
            if k == 0:
                res.traces[(name, obs, speed)] = {key: trace[key] for key in _PLOT_TRACE_KEYS}
            bar.update(1)
        res.rows[(name, obs, speed)] = aggregate(scores)
    bar.close()
    res.wall_s = time.perf_counter() - t0
    return res


# -- outputs -----------------------------------------------------------------------------------
