"""Training force-tracking policies with Stable-Baselines3 on the natively batched env.

Hyperparameters come from ``hyperparams/<algo>.yml``, keyed by env id as in rl-baselines3-zoo
(``n_envs``, ``n_timesteps``, ``policy``, ``normalize``, ``policy_kwargs`` as a string, ``lin_``
schedules, and the algorithm's own arguments), plus two keys of this project:

- ``env_kwargs``: arguments of the training env (e.g. ``config`` overrides of the reward weights);
- ``speed_strata_mm_s``: speed ranges; the ``n_envs`` training envs are split evenly over
  them, each randomising its episodes over its range (domain randomisation: speed, nut
  positions and yaw, roughness, F/T noise, plate surface), so that every range gets the same
  share of the steps although slow episodes are longer;
- ``overshoot_penalty`` (default 0): weight of a squared overshoot term added to the training
  reward (``tactile_gym.rl.vec.OvershootPenalty``), so that force spikes cost what they cost the
  RMSE.

The training envs may also be split over several observation modes
(``obs_mode="ft,oracle,ffpm_ewrc"``:
sensing randomised across envs, so that one policy works on each of them).

The evaluation env is the benchmark track itself (no randomisation, the env's default reward)
at 2, 5, 10 and 15 % speed, one env each, on the training obs mode(s) or ``eval_obs_mode``. The
best checkpoint has the fewest early-ended eval episodes, then the lowest mean RMSE over the
track (``select="mean"``) or the lowest worst ratio, over the eval speeds and obs modes, of its
RMSE to the PID-VA law's on the same episode (``select="worst-ratio"``; the residual mode at
a = 0 is PID-VA), so that no speed is traded for the others. A run writes ``NAME.onnx`` (the
actor, see ``tactile_gym.rl.export``), ``NAME.json`` (args, hyperparameters, git commit,
versions, machine, wall time, evaluation), ``NAME_params.pt`` and ``NAME_vecnormalize.json``
(weights and normalisation in the project's pickle-free formats, :mod:`tactile_gym.rl.checkpoint`)
and SB3's own ``NAME.zip`` and ``NAME_vecnormalize.pkl``; TensorBoard logs go to ``runs/tb/``,
the ``best`` and ``last`` checkpoints (the same four files each) to ``runs/NAME/``.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.config import deep_merge
from tactile_gym.reporting import git_commit, machine_info, package_versions
from tactile_gym.rl.checkpoint import (
    NormStats,
    load_params,
    params_path,
    read_norm_stats,
    refuse_untrusted,
    save_checkpoint,
    stats_path,
    vecnormalize_from_stats,
    write_norm_stats,
    write_params,
)

__all__ = [
    "ALGOS",
    "EVAL_SPEEDS_MM_S",
    "load_hyperparams",
    "make_eval_env",
    "make_train_env",
    "obs_modes_of",
    "pid_va_reference",
    "selection_key",
    "train",
]

ALGOS = ("ppo", "sac", "td3")
EVAL_SPEEDS_MM_S = (20.0, 50.0, 100.0, 150.0)
#: The project's hyperparameter keys (rl-zoo's own: n_envs, n_timesteps, policy, normalize).
_META_KEYS = (
    "n_envs",
    "n_timesteps",
    "policy",
    "normalize",
    "env_kwargs",
    "speed_strata_mm_s",
    "randomization",
    "timing_clip_s",
    "overshoot_penalty",
)


def _repo_root() -> Path:
    return Path(__file__).resolve().parents[3]


def hyperparams_path(algo: str) -> Path:
    for base in (Path.cwd(), _repo_root()):
        p = base / "hyperparams" / f"{algo}.yml"
        if p.is_file():
            return p
    raise FileNotFoundError(
        f"hyperparams/{algo}.yml not found (looked in {Path.cwd()} and {_repo_root()})"
    )


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The entry of ``env_id`` (with or without ``tactile_gym/``) in ``hyperparams/<algo>.yml``."""
    import yaml

    p = Path(path) if path is not None else hyperparams_path(algo)
    table = yaml.safe_load(p.read_text()) or {}
    for key in (env_id, env_id.split("/", 1)[-1], f"tactile_gym/{env_id}"):
        if key in table:
            return dict(table[key])
    raise KeyError(f"{p}: no entry for {env_id!r} (entries: {', '.join(table)})")


def _schedule(value: Any) -> Any:
    if isinstance(value, str) and value.startswith("lin_"):
        from stable_baselines3.common.utils import LinearSchedule

        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    return value


def _parse_value(value: Any) -> Any:
    """rl-zoo writes some values as Python expressions (``"dict(net_arch=[64, 64])"``)."""
    if isinstance(value, str) and (value.startswith("dict(") or value.startswith("{")):
        import torch

        return eval(
            value,
            {"__builtins__": {}},
            {"dict": dict, "nn": torch.nn, "True": True, "False": False},
        )  # noqa: S307
    return value


def _normalize_kwargs(value: Any, gamma: float) -> dict[str, Any] | None:
    value = _parse_value(value)
    if value is True:
        return {"norm_obs": True, "norm_reward": True, "gamma": gamma}
    if not value:
        return None
    kw = dict(value)
    kw.setdefault("gamma", gamma)
    return kw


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


def _callbacks(total: int, progress: bool) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback

    class TqdmCallback(BaseCallback):
        """A tqdm bar over the timesteps (SB3's own bar needs rich)."""

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, mininterval=2.0)
            self.last = int(self.model.num_timesteps)

        def _on_step(self) -> bool:
            self.bar.update(self.model.num_timesteps - self.last)
            self.last = int(self.model.num_timesteps)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return [TqdmCallback()] if progress else []


def evaluate_tracking(
    model: Any, env: Any, desired_n: float = 2.0, control_dt: float = 0.005
) -> list[dict[str, Any]]:
    """One deterministic episode per env of ``env`` (the eval env: one speed each), scored like
    ``tactile-gym compare`` (``score_trace``) plus ``return`` (the env's reward summed)."""
    from tactile_gym.rl.evaluate import score_trace

    n = env.num_envs
    obs = env.reset()
    speeds = list(env.get_attr("speed_mm_s"))
    modes = list(env.get_attr("obs_mode"))
    done = np.zeros(n, dtype=bool)
    fz: list[list[float]] = [[] for _ in range(n)]
    nut: list[list[bool]] = [[] for _ in range(n)]
    progress = np.zeros(n)
    terminated = np.zeros(n, dtype=bool)
    returns = np.zeros(n)
    while not done.all():
        actions, _ = model.predict(obs, deterministic=True)
        obs, rewards, dones, infos = env.step(actions)
        for i in np.flatnonzero(~done):
            info = infos[i]
            fz[i].append(float(info["force_true"][2]))
            nut[i].append(bool(info["in_nut_region"]))
            returns[i] += float(rewards[i])
            if dones[i]:
                done[i] = True
                progress[i] = float(info["progress"])
                terminated[i] = not info.get("TimeLimit.truncated", False)
    out = []
    for j in range(n):
        f = np.asarray(fz[j])
        trace = {
            "time_s": np.arange(f.size) * control_dt,
            "force_true": np.stack([0 * f, 0 * f, f], axis=1),
            "in_nut_region": np.asarray(nut[j]),
            "progress": np.array([progress[j]]),
            "terminated": bool(terminated[j]),
            "desired_force_n": desired_n,
        }
        out.append(
            {
                "speed_mm_s": float(speeds[j]),
                "obs_mode": str(modes[j]),
                "return": float(returns[j]),
                **score_trace(trace),
            }
        )
    return out


class _ZeroPolicy:
    """``predict`` -> zero actions: in the residual action mode, the PID-VA law alone."""

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.zeros((np.asarray(obs).shape[0], 1), dtype=np.float32), None


def pid_va_reference(
    env_id: str,
    obs_mode: str | Sequence[str],
    config: Mapping[str, Any] | None = None,
    speeds_mm_s: tuple[float, ...] = EVAL_SPEEDS_MM_S,
) -> list[dict[str, Any]]:
    """The PID-VA law on the eval track (the residual mode with a = 0), scored like the eval."""
    env = make_eval_env(env_id, obs_mode, "residual", speeds_mm_s, config=config)
    try:
        return evaluate_tracking(_ZeroPolicy(), env)
    finally:
        env.close()


def selection_key(
    rows: list[dict[str, Any]],
    select: str = "mean",
    reference: list[dict[str, Any]] | None = None,
    select_obs: Sequence[str] | None = None,
) -> tuple[int, float, float]:
    """How an evaluation ranks (lower is better): (early-ended episodes, primary, mean RMSE).

    ``select="mean"``: primary = the mean ``rmse_track_n`` over the eval speeds;
    ``"worst-ratio"``: primary = the largest ``rmse_track_n`` / the reference's (PID-VA's) at the
    same speed, so that no speed is traded for the others (the slowest included). ``select_obs``:
    the obs modes the ratio is taken over (default all rows'); early-ended episodes count on all."""
    mean_rmse = float(np.mean([r["rmse_track_n"] for r in rows]))
    terminated = int(sum(bool(r["terminated"]) for r in rows))
    if select == "mean":
        return terminated, mean_rmse, mean_rmse
    if select != "worst-ratio":
        raise ValueError(f"select must be 'mean' or 'worst-ratio', not {select!r}")
    if reference is None or len(reference) != len(rows):
        raise ValueError("select='worst-ratio' needs a reference row per eval speed")
    ratio = max(
        r["rmse_track_n"] / max(ref["rmse_track_n"], 1e-9)
        for r, ref in zip(rows, reference, strict=True)
        if select_obs is None or r.get("obs_mode") in select_obs
    )
    return terminated, float(ratio), mean_rmse


def _tracking_eval_callback(
    eval_env: Any,
    eval_freq: int,
    run_dir: Path,
    select: str = "mean",
    reference: list[dict[str, Any]] | None = None,
    select_obs: Sequence[str] | None = None,
) -> Any:
    """An ``EvalCallback`` that ranks checkpoints by force tracking, not by the summed reward.

    The env's reward is a sum of per-step costs, so an episode that ends early at a nut (a
    safety stop) can have a higher return than one that rides the nut out; the best
    checkpoint is therefore the one with the fewest early-ended eval episodes, then the lowest
    mean whole-track RMSE over the eval speeds (``rmse_track_n``: the part of the track an
    early-ended episode missed counts as lost contact). Each evaluation is logged to
    TensorBoard (``eval/*``) and to ``run_dir/evaluations.json``. With ``select="worst-ratio"``
    the mean is replaced by the worst per-speed ratio to ``reference`` (``selection_key``).
    """
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.vec_env import sync_envs_normalization

    class TrackingEvalCallback(EvalCallback):
        def __init__(self) -> None:
            super().__init__(
                eval_env,
                n_eval_episodes=eval_env.num_envs,
                eval_freq=eval_freq,
                best_model_save_path=str(run_dir),
                log_path=None,
                deterministic=True,
                verbose=0,
            )
            self.history: list[dict[str, Any]] = []
            self.best_key: tuple[int, float, float] = (2**31, float("inf"), float("inf"))

        def _on_step(self) -> bool:
            if self.eval_freq <= 0 or self.n_calls % self.eval_freq != 0:
                return True
            if self.model.get_vec_normalize_env() is not None:
                sync_envs_normalization(self.training_env, self.eval_env)
            rows = evaluate_tracking(self.model, self.eval_env)
            mean_rmse = float(np.mean([r["rmse_track_n"] for r in rows]))
            entry = {
                "timesteps": int(self.num_timesteps),
                "mean_rmse_track_n": mean_rmse,
                "per_speed": rows,
            }
            self.history.append(entry)
            self.logger.record("eval/mean_rmse_track_n", mean_rmse)
            self.logger.record("eval/mean_return", float(np.mean([r["return"] for r in rows])))
            self.logger.record("eval/completed", int(sum(not r["terminated"] for r in rows)))
            for r in rows:
                self.logger.record(
                    f"eval/rmse_track_n_{r['obs_mode']}_{r['speed_mm_s']:g}mm_s", r["rmse_track_n"]
                )
            self.last_mean_reward = -mean_rmse
            key = selection_key(rows, select, reference, select_obs)
            entry["terminated"] = key[0]
            if select == "worst-ratio":
                entry["worst_ratio_to_pid_va"] = key[1]
                self.logger.record("eval/worst_ratio_to_pid_va", key[1])
            if key < self.best_key:
                self.best_key = key
                self.best_mean_reward = -mean_rmse
                save_checkpoint(self.model, run_dir / "best_model.zip", run_dir / "best")
                entry["best"] = True
            (run_dir / "evaluations.json").write_text(json.dumps(self.history, indent=1))
            self.logger.dump(self.num_timesteps)
            return True

    return TrackingEvalCallback()


def _machine() -> dict[str, Any]:
    m = machine_info()
    return {"platform": m.platform, "processor": m.processor, "cpu_count": m.logical_cores}


def _versions() -> dict[str, str]:
    names = ("tactile_gym", "stable_baselines3", "torch", "gymnasium", "numpy")
    out = package_versions(names)
    out["python"] = machine_info().python
    out.update(package_versions(["onnxruntime"]))
    return out


def _sample_obs(
    model: Any,
    vn: Any | None,
    env_id: str,
    obs_mode: str,
    action_mode: str,
    config: Mapping[str, Any] | None = None,
    steps: int = 120,
    timing_clip_s: float = 1.0,
) -> np.ndarray:
    """Raw actor inputs from short rollouts of the model on the benchmark track (4 speeds)."""
    venv = make_eval_env(env_id, obs_mode, action_mode, config=config, timing_clip_s=timing_clip_s)
    venv.seed(123)
    rows = []
    obs = venv.reset()
    for _ in range(steps):
        rows.append(obs.copy())
        x = vn.normalize_obs(obs) if vn is not None else obs
        action, _ = model.predict(x, deterministic=True)
        obs, _, _, _ = venv.step(action)
    venv.close()
    return np.concatenate(rows[::4], axis=0).astype(np.float32)


@dataclass
class _Hyper:
    """A hyperparameter file's entry, resolved against the command line's overrides."""

    hp_file: Path
    raw: dict[str, Any]
    n_envs: int
    total: int
    policy: str
    env_kwargs: dict[str, Any]
    randomization: dict[str, Any]
    clip_s: float
    overshoot_penalty: float
    #: Part of the controller, not of the plant: the evaluation (compare, run) applies it too.
    controller_config: dict[str, Any]
    strata: list[tuple[float, float]]
    gamma: float
    norm: dict[str, Any] | None
    kwargs: dict[str, Any]


def _resolve_hyperparams(
    algo: str,
    env_id: str,
    hyperparams: str | Path | None,
    n_envs: int | None,
    timesteps: int | None,
    timing_clip_s: float | None,
    action_mode: str,
    residual_velocity_m_s: float | None,
) -> _Hyper:
    from stable_baselines3.common.noise import NormalActionNoise

    hp_file = Path(hyperparams) if hyperparams is not None else hyperparams_path(algo)
    hp_raw = load_hyperparams(algo, env_id, hp_file)
    hp = dict(hp_raw)
    n = int(n_envs or hp.pop("n_envs", 8))
    hp.pop("n_envs", None)
    total = int(timesteps if timesteps is not None else float(hp.pop("n_timesteps", 100_000)))
    hp.pop("n_timesteps", None)
    policy = hp.pop("policy", "MlpPolicy")
    env_kwargs = dict(_parse_value(hp.pop("env_kwargs", {})) or {})
    randomization = dict(_parse_value(hp.pop("randomization", {})) or {})
    clip_s = float(timing_clip_s if timing_clip_s is not None else hp.pop("timing_clip_s", 1.0))
    hp.pop("timing_clip_s", None)
    overshoot_penalty = float(hp.pop("overshoot_penalty", 0.0) or 0.0)
    controller_config: dict[str, Any] = {}
    if residual_velocity_m_s is not None:
        if action_mode != "residual":
            raise ValueError("--residual-velocity-m-s applies to the residual action mode only")
        controller_config = {"task": {"residual_velocity_m_s": float(residual_velocity_m_s)}}
        env_kwargs["config"] = deep_merge(env_kwargs.get("config") or {}, controller_config)
    strata = [(float(lo), float(hi)) for lo, hi in hp.pop("speed_strata_mm_s", [[10.0, 150.0]])]
    gamma = float(hp.get("gamma", 0.99))
    norm = _normalize_kwargs(hp.pop("normalize", False), gamma)
    noise_std = hp.pop("noise_std", None)
    noise_type = hp.pop("noise_type", None)
    kwargs = {k: _schedule(_parse_value(v)) for k, v in hp.items()}
    if noise_type == "normal" and noise_std is not None:
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), float(noise_std) * np.ones(1))
    return _Hyper(
        hp_file,
        hp_raw,
        n,
        total,
        policy,
        env_kwargs,
        randomization,
        clip_s,
        overshoot_penalty,
        controller_config,
        strata,
        gamma,
        norm,
        kwargs,
    )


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


def _model(
    cls: Any, h: _Hyper, venv: Any, seed: int, tb: str | None, init: Path | None, trust: bool
) -> Any:
    """A new model, or one continued from ``init``: its ``_params.pt`` (no pickle), else its
    SB3 ``_model.zip`` if pickle is trusted."""
    if init is None:
        return cls(
            h.policy, venv, seed=seed, device="cpu", verbose=0, tensorboard_log=tb, **h.kwargs
        )
    if params_path(init).is_file():
        model = cls(
            h.policy, venv, seed=seed, device="cpu", verbose=0, tensorboard_log=tb, **h.kwargs
        )
        load_params(model, params_path(init))
    else:
        zip_path = init.with_name(f"{init.name}_model.zip")
        refuse_untrusted(zip_path, trust)
        overrides = {k: v for k, v in h.kwargs.items() if k in ("learning_rate", "clip_range")}
        model = cls.load(
            str(zip_path), env=venv, device="cpu", tensorboard_log=tb, custom_objects=overrides
        )
    model.set_random_seed(seed)
    return model


def _ship(
    model: Any, history: Sequence[Mapping[str, Any]], run_dir: Path, out: Path, h: _Hyper, ship: str
) -> tuple[str, NormStats | None]:
    """Which checkpoint is shipped (``best`` only if this run evaluated one), loaded into
    ``model``, saved at ``out``; its normalisation statistics."""
    shipped = "last"
    best = run_dir / "best"
    # A stale best model of an earlier run in the same folder must not be shipped.
    if (
        ship == "best"
        and history
        and params_path(best).is_file()
        and (h.norm is None or stats_path(best).is_file())
    ):
        shipped = "best"
        load_params(model, params_path(best))
    vecnorm = None
    if h.norm is not None:
        stem = run_dir / shipped
        shutil.copy(stem.with_name(f"{shipped}_vecnormalize.pkl"), _pkl(out))
        vecnorm = read_norm_stats(stats_path(stem))
        write_norm_stats(vecnorm, stats_path(out))
    model.save(str(out.with_suffix(".zip")))
    write_params(model, params_path(out))
    return shipped, vecnorm


def _pkl(stem: Path) -> Path:
    return stem.with_name(f"{stem.name}_vecnormalize.pkl")


def _criterion(select: str, sel_obs: Sequence[str] | None) -> str:
    if select != "worst-ratio":
        return (
            "fewest terminated eval episodes, then the lowest mean rmse_track_n over the eval "
            "speeds"
        )
    text = (
        "fewest terminated eval episodes, then the lowest worst per-speed ratio of rmse_track_n "
        "to PID-VA's"
    )
    return text + (f" on obs {'+'.join(sel_obs)}" if sel_obs is not None else "")


def _evaluations(
    history: list[dict[str, Any]],
    select: str,
    choices: _Choices,
    reference: Sequence[Mapping[str, Any]] | None,
) -> dict[str, Any]:
    evaluations: dict[str, Any] = {
        "criterion": _criterion(select, choices.sel_obs),
        "select": select,
        "eval_obs_mode": "+".join(choices.eval_obs),
        "history": history,
    }
    if reference is not None:
        evaluations["pid_va_reference"] = [
            {k: r[k] for k in ("obs_mode", "speed_mm_s", "rmse_track_n", "rmse_nut_n")}
            for r in reference
        ]
    best = [e for e in history if e.get("best")]
    if best:
        evaluations.update(
            best_mean_rmse_track_n=best[-1]["mean_rmse_track_n"],
            best_at_timesteps=best[-1]["timesteps"],
        )
    return evaluations


def _nominal_track(env_id: str) -> tuple[float, list[list[float]]]:
    """The benchmark track's length and nut regions (what the policy card records)."""
    import gymnasium as gym

    from tactile_gym.rl.policies import track_length_m

    probe = gym.make(env_id)
    probe.reset(seed=0)
    regions = [list(r) for r in probe.unwrapped.nut_regions()]  # type: ignore[attr-defined]
    length = track_length_m(probe.unwrapped.params.config)  # type: ignore[attr-defined]
    probe.close()
    return length, regions


def _policy_card(
    algo: str,
    action_mode: str,
    env_id: str,
    choices: _Choices,
    h: _Hyper,
    exported: Mapping[str, Any],
    shipped: str,
) -> dict[str, Any]:
    from tactile_gym.config import default_config
    from tactile_gym.rl.policies import FEATURES, OBS_DIM, SPEED_SCALE_MM_S

    length, regions = _nominal_track(env_id)
    return {
        "algo": algo,
        "action_mode": action_mode,
        "obs_mode": "+".join(choices.train_obs),
        "obs_dim": OBS_DIM,
        "act_dim": 1,
        "features": FEATURES,
        "speed_scale_mm_s": SPEED_SCALE_MM_S,
        "timing_clip_s": h.clip_s,
        "env_id": env_id,
        "track_length_m": length,
        "nut_regions": regions,
        "control_dt": 1.0 / float(default_config()["rates"]["control_hz"]),
        "onnx": exported["path"],
        "onnx_bytes": exported["bytes"],
        "onnx_max_abs_diff": exported["max_abs_diff"],
        "shipped_checkpoint": shipped,
        # Env config the policy must run with (its action scale); applied by compare / run.
        "env_config": h.controller_config,
    }


def _train_section(
    h: _Hyper, seed: int, wall: float, eval_freq: int, torch_threads: int, init: Path | None
) -> dict[str, Any]:
    return {
        "timesteps": h.total,
        "n_envs": h.n_envs,
        "seed": seed,
        "wall_s": wall,
        "steps_per_s": h.total / wall,
        "speed_strata_mm_s": [list(s) for s in h.strata],
        "domain_randomization": True,
        "env_kwargs": h.env_kwargs,
        "randomization": h.randomization,
        "overshoot_penalty": h.overshoot_penalty,
        "normalize": h.norm,
        "eval_speeds_mm_s": list(EVAL_SPEEDS_MM_S),
        "eval_freq": eval_freq,
        "torch_threads": torch_threads,
        "init_from": None if init is None else str(init),
    }


def _learn(model: Any, total: int, callbacks: list[Any], name: str) -> float:
    """``model.learn`` for ``total`` steps; its wall time, s."""
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, callback=callbacks, tb_log_name=name, progress_bar=False)
    return time.perf_counter() - t0


def _provenance(h: _Hyper, args: Mapping[str, Any] | None) -> dict[str, Any]:
    """The record's hyperparameters, arguments, commit, versions, machine and date."""
    return {
        "hyperparams_file": str(h.hp_file),
        "hyperparams": h.raw,
        "args": dict(args or {}),
        "git_commit": git_commit(short=False),
        "versions": _versions(),
        "machine": _machine(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _envs(
    env_id: str, h: _Hyper, choices: _Choices, action_mode: str, select: str
) -> tuple[Any, Any, list[dict[str, Any]] | None]:
    """The training env, the evaluation env and (for ``worst-ratio``) PID-VA's reference on the
    same eval track and obs, which checkpoints are ranked against."""
    venv = make_train_env(
        env_id,
        h.n_envs,
        choices.train_obs,
        action_mode,
        h.strata,
        h.env_kwargs,
        randomization=h.randomization,
        timing_clip_s=h.clip_s,
        overshoot_penalty=h.overshoot_penalty,
    )
    eval_env = make_eval_env(
        env_id,
        choices.eval_obs,
        action_mode,
        config=h.controller_config or None,
        timing_clip_s=h.clip_s,
        like_shaped=h.overshoot_penalty > 0,
    )
    reference = (
        pid_va_reference(env_id, choices.eval_obs, h.controller_config or None)
        if select == "worst-ratio"
        else None
    )
    return venv, eval_env, reference


def _write_record(record: dict[str, Any], out: Path, run_dir: Path, init: Path | None) -> None:
    """``OUT.json`` and ``run_dir/record.json``; a continued run carries its parent's record
    (the policy's full lineage)."""
    if init is not None and (init.parent / "record.json").is_file():
        parent = json.loads((init.parent / "record.json").read_text())
        record["parent"] = {
            k: parent.get(k) for k in ("name", "train", "args", "git_commit", "date", "parent")
        }
        record["parent"]["evaluations"] = {
            k: v for k, v in parent.get("evaluations", {}).items() if k != "history"
        }
    text = json.dumps(record, indent=2, default=str) + "\n"
    out.with_suffix(".json").write_text(text)
    (run_dir / "record.json").write_text(text)


def _export(
    model: Any,
    vecnorm: NormStats | None,
    out: Path,
    env_id: str,
    algo: str,
    action_mode: str,
    choices: _Choices,
    h: _Hyper,
) -> dict[str, Any]:
    from tactile_gym.rl.export import export_actor
    from tactile_gym.rl.policies import FEATURES

    sample = _sample_obs(
        model,
        vecnorm,
        env_id,
        choices.train_obs[0],
        action_mode,
        config=h.controller_config or None,
        timing_clip_s=h.clip_s,
    )
    return export_actor(
        model,
        vecnorm,
        out.with_suffix(".onnx"),
        sample_obs=sample,
        metadata={
            "tactile_gym.policy": out.name,
            "algo": algo,
            "action_mode": action_mode,
            "obs_mode": "+".join(choices.train_obs),
            "features": FEATURES,
        },
    )


def train(
    algo: str = "ppo",
    env_id: str = "NutTrack-v0",
    obs_mode: str = "ft",
    action_mode: str = "velocity",
    timesteps: int | None = None,
    seed: int = 0,
    out: str | Path = "models/policies/ppo",
    *,
    hyperparams: str | Path | None = None,
    n_envs: int | None = None,
    eval_freq: int = 50_000,
    tensorboard_log: str | Path | None = "runs/tb",
    run_dir: str | Path | None = None,
    ship: str = "best",
    residual_velocity_m_s: float | None = None,
    init_from: str | Path | None = None,
    trust_pickle: bool = False,
    timing_clip_s: float | None = None,
    eval_obs_mode: str | None = None,
    select: str = "mean",
    select_obs: str | None = None,
    progress: bool = True,
    torch_threads: int = 1,
    args: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Trains ``algo`` and writes the policy files at ``out`` (``out`` + .zip/.onnx/.json);
    returns the run record (what ``NAME.json`` holds).

    ``init_from`` (``runs/NAME/last``) continues a checkpoint from its ``_params.pt`` and
    ``_vecnormalize.json``; its pickle-based SB3 files are loaded only with ``trust_pickle``."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3

    import tactile_gym  # noqa: F401

    choices = _check_choices(algo, obs_mode, ship, eval_obs_mode, select, select_obs)
    env_id = env_id if "/" in env_id else f"tactile_gym/{env_id}"
    torch.set_num_threads(torch_threads)
    out = Path(out)
    run_dir = Path(run_dir) if run_dir is not None else Path("runs") / out.name
    run_dir.mkdir(parents=True, exist_ok=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    h = _resolve_hyperparams(
        algo,
        env_id,
        hyperparams,
        n_envs,
        timesteps,
        timing_clip_s,
        action_mode,
        residual_velocity_m_s,
    )
    venv, eval_env, reference = _envs(env_id, h, choices, action_mode, select)
    init = Path(init_from) if init_from is not None else None
    venv, eval_env = _normalised_envs(venv, eval_env, h, init, trust_pickle)
    eval_cb = _tracking_eval_callback(
        eval_env, max(eval_freq // h.n_envs, 1), run_dir, select, reference, choices.sel_obs
    )
    cls: Any = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
    tb = str(tensorboard_log) if tensorboard_log is not None else None
    model = _model(cls, h, venv, seed, tb, init, trust_pickle)
    wall = _learn(model, h.total, [eval_cb, *_callbacks(h.total, progress)], out.name)
    save_checkpoint(model, run_dir / "last_model.zip", run_dir / "last")
    shipped, vecnorm = _ship(model, eval_cb.history, run_dir, out, h, ship)
    exported = _export(model, vecnorm, out, env_id, algo, action_mode, choices, h)
    record = {
        "name": out.name,
        "policy": _policy_card(algo, action_mode, env_id, choices, h, exported, shipped),
        "train": _train_section(h, seed, wall, eval_freq, torch_threads, init),
        "evaluations": _evaluations(eval_cb.history, select, choices, reference),
        **_provenance(h, args),
    }
    _write_record(record, out, run_dir, init)
    venv.close()
    eval_env.close()
    if shipped == "best":
        shutil.copy(run_dir / "best_model.zip", run_dir / "shipped_model.zip")
    return record
