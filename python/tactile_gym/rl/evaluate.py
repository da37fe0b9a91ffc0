"""One scoring path for every controller, and the ``tactile-gym compare`` pipeline.

A controller is a built-in law (``pid-va``, ``admittance``, ``force-pi``: Rust, acting on the
observed force) or a learned policy (a shipped name or an ``.onnx`` path, run by onnxruntime in
the env loop). Each episode gives a trace with the same keys (``tactile_gym.controllers.
TRACE_KEYS``) and every trace is scored by :func:`score_trace` on the TRUE normal force, with
``tactile_gym.metrics`` plus how far along the track the episode got.

Episodes ``k = 0..N-1`` of every controller use the env seed ``seed + k`` on the same track, so
each controller meets the same plate, F/T noise and camera noise.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym._core import CONTROLLER_NAMES
from tactile_gym.controllers import run_controller
from tactile_gym.errors import ConfigError, TactileGymError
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

__all__ = [
    "DEFAULT_CONTROLLERS",
    "DEFAULT_OBS",
    "DEFAULT_SPEEDS",
    "SCORE_KEYS",
    "CompareResult",
    "aggregate",
    "obs_mode_available",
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


def _state(obs: Any) -> np.ndarray:
    return np.asarray(obs["state"] if isinstance(obs, dict) else obs)


def _policy_episode(
    policy: Any,
    env_id: str,
    seed: int,
    obs_mode: str,
    max_steps: int | None,
    env_kwargs: Mapping[str, Any],
) -> dict[str, Any]:
    import gymnasium as gym

    import tactile_gym  # noqa: F401

    kwargs = (
        policy.env_kwargs(**env_kwargs)
        if hasattr(policy, "env_kwargs")
        else {**env_kwargs, "action_mode": policy.action_mode}
    )
    env = gym.make(_env_id(env_id), obs_mode=obs_mode, **kwargs)
    base: Any = env.unwrapped  # the tactile_gym env under the wrappers
    obs, info = env.reset(seed=seed)
    cfg = base.episode_config
    speed = float(cfg["trajectory"]["speed_mm_s"])
    from tactile_gym.rl.policies import track_length_m

    policy.reset(
        speed_mm_s=speed, nut_regions=base.nut_regions(), track_length_m=track_length_m(cfg)
    )
    from tactile_gym.controllers import TraceRecorder

    rec = TraceRecorder()
    record = rec.record
    record(info, 0.0)
    steps, terminated, truncated = 0, False, False
    limit = max_steps if max_steps is not None else np.iinfo(np.int64).max
    while steps < limit and not (terminated or truncated):
        action = policy(_state(obs))
        obs, reward, terminated, truncated, info = env.step(action)
        record(info, float(reward))
        steps += 1
    trace = rec.arrays(base.nut_regions())
    trace.update(terminated=bool(terminated), truncated=bool(truncated), steps=steps)
    trace.update(_episode_settings(cfg, speed, "onnx"))
    env.close()
    return trace


@dataclass
class _Batch:
    """A natively batched env reset for one episode per seed, and what each policy call needs."""

    venv: Any
    obs: Any
    info: Any
    cfgs: list[dict[str, Any]]
    speeds: np.ndarray
    lengths: np.ndarray
    regions: list[Any]
    starts: np.ndarray


def _batch(seeds: Sequence[int], env_id: str, obs_mode: str, kw: Mapping[str, Any]) -> _Batch:
    import gymnasium as gym

    import tactile_gym  # noqa: F401
    from tactile_gym.rl.policies import track_length_m
    from tactile_gym.vector import TactileForceVectorEnv

    spec = gym.spec(_env_id(env_id))
    creator = gym.envs.registration.load_env_creator(str(spec.vector_entry_point))
    n = len(seeds)
    venv = creator(num_envs=n, obs_mode=obs_mode, threads=1, **{**spec.kwargs, **kw})
    if not isinstance(venv, TactileForceVectorEnv):
        raise ConfigError(f"invalid config field `env`: {env_id!r} has no tactile_gym vector env")
    obs, info = venv.reset(seed=[int(s) for s in seeds])
    cfgs = list(venv.episode_configs)
    regions = [venv.core.nut_regions(i) for i in range(n)]
    k = max([len(r) for r in regions] + [0])
    starts = np.full((n, k), np.nan)
    for i, r in enumerate(regions):
        starts[i, : len(r)] = [a for a, _ in r]
    return _Batch(
        venv,
        obs,
        info,
        cfgs,
        speeds=np.array([float(c["trajectory"]["speed_mm_s"]) for c in cfgs]),
        lengths=np.array([track_length_m(c) for c in cfgs]),
        regions=regions,
        starts=starts,
    )


def _episode_settings(cfg: Mapping[str, Any], speed: float, engine: str) -> dict[str, Any]:
    """The settings a trace carries beside its arrays."""
    return {
        "desired_force_n": float(cfg["task"]["desired_force_n"]),
        "control_dt": 1.0 / float(cfg["rates"]["control_hz"]),
        "speed_mm_s": speed,
        "engine": engine,
    }


def policy_episodes(
    policy: Any,
    seeds: Sequence[int],
    *,
    env_id: str = "tactile_gym/NutTrack-v0",
    speed_pct: float | None = 2.0,
    obs_mode: str = "oracle",
    max_steps: int | None = None,
    **env_kwargs: Any,
) -> list[dict[str, Any]]:
    """Episodes of a policy for each seed, stepped together in one natively batched env (one
    Rust call and one actor call per step); trace ``k`` equals
    ``run_episode(policy, seed=seeds[k])``."""
    from tactile_gym.controllers import TraceRecorder
    from tactile_gym.rl.policies import policy_features

    kw = dict(env_kwargs)
    if speed_pct is not None:
        kw["speed_pct"] = speed_pct
    kw.pop("action_mode", None)
    b = _batch(seeds, env_id, obs_mode, policy.env_kwargs(**kw))
    n = len(seeds)
    recs = [TraceRecorder() for _ in range(n)]
    for i in range(n):
        recs[i].record(b.info, 0.0, i)
    active = np.ones(n, dtype=bool)
    ends = [(False, False, 0)] * n
    steps, obs = 0, b.obs
    limit = int(max_steps) if max_steps is not None else 2**62
    while active.any() and steps < limit:
        feats = policy_features(_state(obs), b.speeds, b.starts, b.lengths, policy.timing_clip_s)
        obs, reward, terminated, truncated, info = b.venv.step(policy.act(feats).astype(np.float64))
        steps += 1
        for j in np.flatnonzero(active):
            i = int(j)
            recs[i].record(info, float(reward[i]), i)
            if terminated[i] or truncated[i] or steps >= limit:
                active[i] = False
                ends[i] = (bool(terminated[i]), bool(truncated[i]), steps)
    b.venv.close()
    out = []
    for i in range(n):
        trace = recs[i].arrays(b.regions[i])
        trace.update(terminated=ends[i][0], truncated=ends[i][1], steps=ends[i][2])
        trace.update(_episode_settings(b.cfgs[i], float(b.speeds[i]), "onnx-batched"))
        out.append(trace)
    return out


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
    name or an ``.onnx`` path); the trace has ``TRACE_KEYS`` and the episode's settings.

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
    if isinstance(controller, (str, os.PathLike)):
        from tactile_gym.rl.policies import load_controller

        controller = load_controller(os.fspath(controller))
    kw.pop("action_mode", None)
    return _policy_episode(controller, env_id, seed, obs_mode, max_steps, kw)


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


def _describe(name: str, policy: Any | None) -> str:
    if policy is None:
        return {
            "pid-va": "PID variable admittance (Eq. 25-26), Rust",
            "admittance": "fixed-gain admittance v = dF/B, Rust",
            "force-pi": "force PI loop, Rust",
        }.get(name, "built-in law")
    meta = policy.meta
    train = meta.get("train", {})
    parts = [f"{policy.algo.upper()} policy (ONNX actor), action mode `{policy.action_mode}`"]
    scale = policy.env_config.get("task", {}).get("residual_velocity_m_s")
    if policy.action_mode == "residual":
        parts[0] += f" (PID-VA + a × {scale if scale is not None else 0.02:g} m/s)"
    parts.append(f"trained on obs `{policy.trained_obs_mode}`")
    if train.get("timesteps"):
        chain, node = [], meta
        while node:
            chain.append(int(node.get("train", {}).get("timesteps") or 0))
            node = node.get("parent") or {}
        steps = f"{sum(chain):,} steps"
        if len(chain) > 1:
            steps += " (" + " + ".join(f"{c:,}" for c in reversed(chain)) + ", continued)"
        parts.append(steps)
    if train.get("speed_strata_mm_s"):
        lo = min(s[0] for s in train["speed_strata_mm_s"])
        hi = max(s[1] for s in train["speed_strata_mm_s"])
        parts.append(f"randomised episodes at {lo:g}-{hi:g} mm/s")
    if meta.get("policy", {}).get("features"):
        parts.append(f"inputs {meta['policy']['features']}")
    return ", ".join(parts)


def _check_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> None:
    """Builds the env once with ``env_kwargs``, so that an unknown keyword (gymnasium's
    ``TypeError``) is a ``ConfigError`` before any episode runs."""
    import gymnasium as gym

    try:
        gym.make(env_id, **dict(env_kwargs)).close()
    except TypeError as exc:
        raise ConfigError(f"invalid config field `env_kwargs`: {exc}") from None


def _labelled_controllers(controllers: str | Sequence[str]) -> dict[str, Any]:
    """Label → policy (None for a built-in law), in the order asked; a policy given by path is
    labelled by its file name (``models/x/ppo.onnx`` -> ``ppo``)."""
    from tactile_gym.rl.policies import load_controller

    names = resolve_controllers(controllers)
    if not names:
        raise ConfigError("invalid config field `controllers`: no controller to compare")
    labels: dict[str, str] = {}
    for n in names:
        label = n if n in CONTROLLER_NAMES or not n.endswith(".onnx") else Path(n).stem
        labels[n] = label if label not in labels.values() else n
    return {labels[n]: (None if n in CONTROLLER_NAMES else load_controller(n)) for n in names}


#: The per-step keys a comparison keeps of each row's first episode (for the figures).
_PLOT_TRACE_KEYS = ("time_s", "force_true", "in_nut_region", "desired_force_n", "terminated")


def _row_traces(
    name: str,
    policy: Any,
    obs: str,
    speed: float,
    res: CompareResult,
    env_id: str,
    env_kwargs: Mapping[str, Any],
) -> Iterator[dict[str, Any]]:
    """The row's episodes: a policy's stepped together in one vector env, a law's one by one."""
    seeds = [res.seed + k for k in range(res.episodes)]
    if policy is not None:
        yield from policy_episodes(
            policy, seeds, env_id=env_id, speed_pct=speed, obs_mode=obs, **env_kwargs
        )
        return
    for sd in seeds:
        yield run_episode(name, env_id=env_id, speed_pct=speed, obs_mode=obs, seed=sd, **env_kwargs)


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
    """Every controller x speed x obs mode, ``episodes`` seeds each, scored on the true force."""
    from tqdm import tqdm

    if episodes < 1:
        raise ConfigError("invalid config field `episodes`: must be >= 1")
    env_id = _env_id(env_id)
    policies = _labelled_controllers(controllers)
    names = list(policies)
    if env_kwargs:
        _check_env_kwargs(env_id, env_kwargs)
    kw = dict(env_kwargs or {})
    res = CompareResult(
        env_id, names, [float(s) for s in speeds], [], episodes, seed, env_kwargs=kw or None
    )
    for mode in obs_modes:
        why = obs_mode_available(env_id, mode)
        if why is None:
            res.obs_modes.append(mode)
        else:
            res.skipped_obs[mode] = why
            log(f"compare: skipping obs {mode!r}: {why}")
    res.described = {n: _describe(n, p) for n, p in policies.items()}
    jobs = [(n, o, s) for o in res.obs_modes for s in res.speeds for n in names]
    t0 = time.perf_counter()
    bar = tqdm(
        total=len(jobs) * episodes,
        desc="compare",
        unit="ep",
        disable=not progress,
        dynamic_ncols=True,
    )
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
