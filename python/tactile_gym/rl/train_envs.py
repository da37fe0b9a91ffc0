"""The envs ``train-policy`` trains and evaluates on: the randomised, speed-stratified training
vector env and the benchmark-track evaluation env (one env per eval speed and obs mode)."""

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

EVAL_SPEEDS_MM_S = (20.0, 50.0, 100.0, 150.0)


def _sb3_env(env_id: str, n: int, threads: int, **kwargs: Any) -> Any:
    from tactile_gym.sb3 import TactileForceSB3VecEnv

    return TactileForceSB3VecEnv(env_id, n, threads=threads, **kwargs)


#: Observation modes a policy can be trained and evaluated on (``ffpm_ewrc`` runs the FFPM in
#: Rust at 50 Hz: slower than ``ft``, but fast enough to train on beside the others).
TRAIN_OBS_MODES = ("oracle", "ft", "ffpm_ewrc")


def obs_modes_of(obs_mode: str | Sequence[str]) -> list[str]:
    """``"ft"``, ``"oracle,ffpm_ewrc"`` or a sequence -> the list of observation modes (checked)."""
    modes = [
        m.strip()
        for m in (obs_mode.split(",") if isinstance(obs_mode, str) else obs_mode)
        if m.strip()
    ]
    if not modes:
        raise ValueError("no observation mode given")
    for m in modes:
        if m not in TRAIN_OBS_MODES:
            raise ValueError(
                f"obs mode {m!r} is not one of {TRAIN_OBS_MODES} (the image modes are too slow to "
                "train on)"
            )
    if len(set(modes)) != len(modes):
        raise ValueError(f"obs modes repeat: {obs_mode!r}")
    return modes


def make_train_env(
    env_id: str,
    n_envs: int,
    obs_mode: str | Sequence[str],
    action_mode: str,
    strata: list[tuple[float, float]],
    env_kwargs: Mapping[str, Any] | None = None,
    threads: int = 1,
    randomization: Mapping[str, Any] | None = None,
    timing_clip_s: float = 1.0,
    overshoot_penalty: float = 0.0,
) -> Any:
    """The training env: ``n_envs`` randomised envs split over the speed ``strata`` and, within
    each stratum, over the observation modes ``obs_mode`` (one, or several: sensing randomised
    across envs, so that one policy works on each), with the policies' extra inputs appended
    (``PolicyFeatures``) and episode statistics (``VecMonitor``); ``overshoot_penalty`` > 0 adds
    the squared overshoot term of ``OvershootPenalty`` to the reward."""
    from stable_baselines3.common.vec_env import VecMonitor

    from tactile_gym.config import DomainRandomization
    from tactile_gym.rl.vec import ConcatVecEnv, OvershootPenalty, PolicyFeatures

    modes = obs_modes_of(obs_mode)
    if n_envs % (len(strata) * len(modes)):
        raise ValueError(
            f"n_envs={n_envs} is not a multiple of the {len(strata)} speed strata x {len(modes)} "
            "obs modes"
        )
    per = n_envs // (len(strata) * len(modes))
    parts = [
        _sb3_env(
            env_id,
            per,
            threads,
            obs_mode=mode,
            action_mode=action_mode,
            domain_randomization=True,
            randomization=DomainRandomization(
                **{**dict(randomization or {}), "speed_mm_s": (float(lo), float(hi))}
            ),
            **dict(env_kwargs or {}),
        )
        for lo, hi in strata
        for mode in modes
    ]
    venv: Any = ConcatVecEnv(parts)
    if overshoot_penalty > 0:
        task = (dict(env_kwargs or {}).get("config") or {}).get("task") or {}
        venv = OvershootPenalty(venv, overshoot_penalty, float(task.get("desired_force_n", 2.0)))
    return PolicyFeatures(VecMonitor(venv), timing_clip_s=timing_clip_s)


def make_eval_env(
    env_id: str,
    obs_mode: str | Sequence[str],
    action_mode: str,
    speeds_mm_s: tuple[float, ...] = EVAL_SPEEDS_MM_S,
    threads: int = 1,
    config: Mapping[str, Any] | None = None,
    timing_clip_s: float = 1.0,
    like_shaped: bool = False,
) -> Any:
    """The benchmark track at each speed (one env each, no randomisation, the default reward),
    for each observation mode in turn. ``like_shaped``: wrapped like a training env with an
    ``overshoot_penalty`` (at weight 0: the reward unchanged), as SB3's normalisation sync needs."""
    from stable_baselines3.common.vec_env import VecMonitor

    from tactile_gym.rl.vec import ConcatVecEnv, OvershootPenalty, PolicyFeatures

    parts = [
        _sb3_env(
            env_id, 1, threads, obs_mode=mode, action_mode=action_mode, speed_mm_s=s, config=config
        )
        for mode in obs_modes_of(obs_mode)
        for s in speeds_mm_s
    ]
    venv: Any = ConcatVecEnv(parts)
    if like_shaped:
        venv = OvershootPenalty(venv, 0.0)
    return PolicyFeatures(VecMonitor(venv), timing_clip_s=timing_clip_s)


def _normalised_envs(
    venv: Any, eval_env: Any, h: _Hyper, init: Path | None, trust_pickle: bool
) -> tuple[Any, Any]:
    """The training and evaluation envs wrapped in ``VecNormalize`` where the entry asks; a
    continued run goes on from its checkpoint's statistics (JSON, or the pickle if trusted)."""
    from stable_baselines3.common.vec_env import VecNormalize

    norm = h.norm
    if norm is None:
        return venv, eval_env
    if init is not None:
        stats_file = stats_path(init)
        if stats_file.is_file():
            venv = vecnormalize_from_stats(venv, read_norm_stats(stats_file), training=True)
        else:
            pkl = init.with_name(f"{init.name}_vecnormalize.pkl")
            refuse_untrusted(pkl, trust_pickle)
            venv = VecNormalize.load(str(pkl), venv)
            venv.training = True
    else:
        venv = VecNormalize(venv, **norm)
    eval_env = VecNormalize(
        eval_env,
        training=False,
        norm_obs=norm.get("norm_obs", True),
        norm_reward=False,
        clip_obs=norm.get("clip_obs", 10.0),
        gamma=h.gamma,
    )
    return venv, eval_env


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
