"""The env ``train-policy`` trains on: the randomised, speed-stratified natively batched vector
env, on the observation only (optionally frame-stacked as ``FrameStackObservation`` stacks).
Checkpoints are evaluated on the suite's validation tracks (``tactile_gym.rl.selection``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tactile_gym.rl.checkpoint import (
    read_norm_stats,
    refuse_untrusted,
    stats_path,
    vecnormalize_from_stats,
)
from tactile_gym.rl.hyperparams import ALGOS, _Hyper


def _sb3_env(env_id: str, n: int, threads: int, **kwargs: Any) -> Any:
    from tactile_gym.sb3 import TactileForceSB3VecEnv

    return TactileForceSB3VecEnv(env_id, n, threads=threads, **kwargs)


#: Observation modes a policy can be trained and evaluated on (``ffpm``/``ffpm_ewrc`` run the FFPM
#: in Rust at 50 Hz: slower than ``ft``, but fast enough to train on beside the others).
TRAIN_OBS_MODES = ("oracle", "ft", "ffpm", "ffpm_ewrc")


def obs_modes_of(obs_mode: str | Sequence[str], *, image: bool = False) -> list[str]:
    """``"ft"``, ``"oracle,ffpm_ewrc"`` or a sequence -> the list of observation modes (checked;
    ``image``: ``"image"`` allowed too, for trainers with a CNN policy, ``train-baseline``)."""
    allowed = (*TRAIN_OBS_MODES, "image") if image else TRAIN_OBS_MODES
    modes = [
        m.strip()
        for m in (obs_mode.split(",") if isinstance(obs_mode, str) else obs_mode)
        if m.strip()
    ]
    if not modes:
        raise ValueError("no observation mode given")
    for m in modes:
        if m not in allowed:
            raise ValueError(
                f"obs mode {m!r} is not one of {allowed} (an MLP policy cannot take the image "
                "mode: train-baseline --obs image trains a CNN policy)"
            )
    if len(set(modes)) != len(modes):
        raise ValueError(f"obs modes repeat: {obs_mode!r}")
    return modes


def _strata_kwargs(
    strata: list[tuple[float, float]], randomization: Mapping[str, Any] | None, suite: bool
) -> list[dict[str, Any]]:
    """The env arguments of each speed stratum: domain randomisation with the speed in
    [lo, hi] mm/s; on a suite split one stratum and none of them (its tracks vary the
    episodes)."""
    from tactile_gym.config import DomainRandomization

    if suite:
        return [{}]
    return [
        {
            "domain_randomization": True,
            "randomization": DomainRandomization(
                **{**dict(randomization or {}), "speed_mm_s": (float(lo), float(hi))}
            ),
        }
        for lo, hi in strata
    ]


def make_train_env(
    env_id: str,
    n_envs: int,
    obs_mode: str | Sequence[str],
    action_mode: str,
    strata: list[tuple[float, float]],
    env_kwargs: Mapping[str, Any] | None = None,
    threads: int = 1,
    randomization: Mapping[str, Any] | None = None,
    overshoot_penalty: float = 0.0,
    frame_stack: int = 1,
) -> Any:
    """The training env: ``n_envs`` randomised envs split over the speed ``strata`` and, within
    each stratum, over the observation modes ``obs_mode`` (one, or several: sensing randomised
    across envs, so that one policy works on each), with episode statistics (``VecMonitor``) and,
    for ``frame_stack`` > 1, the last observations stacked (``FrameStack``); ``overshoot_penalty``
    > 0 adds the squared overshoot term of ``OvershootPenalty`` to the reward."""
    from stable_baselines3.common.vec_env import VecMonitor

    from tactile_gym.rl.vec import ConcatVecEnv, FrameStack, OvershootPenalty

    modes = obs_modes_of(obs_mode, image=True)
    kwargs = {"action_mode": action_mode, **dict(env_kwargs or {})}
    per_stratum = _strata_kwargs(strata, randomization, kwargs.get("suite_split") is not None)
    if n_envs % (len(per_stratum) * len(modes)):
        raise ValueError(
            f"n_envs={n_envs} is not a multiple of the {len(per_stratum)} speed strata x "
            f"{len(modes)} obs modes"
        )
    per = n_envs // (len(per_stratum) * len(modes))
    parts = [
        _sb3_env(env_id, per, threads, obs_mode=mode, **kwargs, **stratum)
        for stratum in per_stratum
        for mode in modes
    ]
    venv: Any = ConcatVecEnv(parts)
    if overshoot_penalty > 0:
        task = (dict(env_kwargs or {}).get("config") or {}).get("task") or {}
        venv = OvershootPenalty(venv, overshoot_penalty, float(task.get("desired_force_n", 2.0)))
    venv = VecMonitor(venv)
    return FrameStack(venv, frame_stack) if frame_stack > 1 else venv


def _normalised_env(venv: Any, h: _Hyper, init: Path | None, trust_pickle: bool) -> Any:
    """The training env wrapped in ``VecNormalize`` where the entry asks (over the stacked
    observation, so the exported actor folds statistics of the shape it takes); a continued run
    goes on from its checkpoint's statistics (JSON, or the pickle if trusted)."""
    from stable_baselines3.common.vec_env import VecNormalize

    if h.norm is None:
        return venv
    if init is None:
        return VecNormalize(venv, **h.norm)
    stats_file = stats_path(init)
    if stats_file.is_file():
        return vecnormalize_from_stats(venv, read_norm_stats(stats_file), training=True)
    pkl = init.with_name(f"{init.name}_vecnormalize.pkl")
    refuse_untrusted(pkl, trust_pickle)
    venv = VecNormalize.load(str(pkl), venv)
    venv.training = True
    return venv


@dataclass(frozen=True)
class _Choices:
    """The observation modes and the checkpoint selection, checked."""

    train_obs: list[str]
    eval_obs: list[str]
    sel_obs: list[str] | None


def _check_choices(
    algo: str,
    obs_mode: str,
    ship: str,
    eval_obs_mode: str | None,
    select: str,
    select_obs: str | None,
) -> _Choices:
    if algo not in ALGOS:
        raise ValueError(f"algo {algo!r} is not one of {ALGOS}")
    train_obs = obs_modes_of(obs_mode)
    if ship not in ("best", "last"):
        raise ValueError("ship must be 'best' or 'last'")
    eval_obs = obs_modes_of(eval_obs_mode or obs_mode)
    sel_obs = obs_modes_of(select_obs) if select_obs else None
    if sel_obs is not None and not set(sel_obs) <= set(eval_obs):
        raise ValueError(f"select obs {sel_obs} are not all among the eval obs {eval_obs}")
    if select not in ("mean", "worst-ratio"):
        raise ValueError(f"select must be 'mean' or 'worst-ratio', not {select!r}")
    return _Choices(train_obs, eval_obs, sel_obs)
