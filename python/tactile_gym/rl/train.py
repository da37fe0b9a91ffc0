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
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.reporting import git_commit, machine_info, package_versions
from tactile_gym.rl.checkpoint import (
    NormStats,
    load_params,
    params_path,
    read_norm_stats,
    refuse_untrusted,
    save_checkpoint,
    stats_path,
    write_norm_stats,
    write_params,
)
from tactile_gym.rl.hyperparams import (
    ALGOS,
    _Hyper,
    _resolve_hyperparams,
    load_hyperparams,
)
from tactile_gym.rl.selection import (
    _evaluations,
    _tracking_eval_callback,
    pid_va_reference,
    selection_key,
)
from tactile_gym.rl.train_envs import (
    EVAL_SPEEDS_MM_S,
    _check_choices,
    _Choices,
    _normalised_envs,
    make_eval_env,
    make_train_env,
    obs_modes_of,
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
