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

The policy sees the env's observation only (``--frame-stack K``: the last K observations,
stacked and flattened as ``gymnasium.wrappers.FrameStackObservation`` does, oldest first). Every
``eval_freq`` steps the checkpoint is exported as a policy card and run on the benchmark suite's
**validation** tracks (``tactile_gym.rl.selection``; never its test tracks) by the benchmark's
own runner; the best checkpoint has the fewest early-ended validation episodes, then the lowest
mean RMSE over the track (``select="mean"``) or the lowest worst ratio of its RMSE to PID-VA's
on the same track (``select="worst-ratio"``). The training envs are the randomised nominal track
(its nuts jittered around their configured places), not the suite's train split: for policies
trained on the suite's train tracks use ``tactile-gym train-baseline``.

A run writes ``NAME.onnx`` (the actor, see ``tactile_gym.rl.export``) and ``NAME.json``, a v2
policy card (``tactile_gym.rl.card``: how the policy observes and acts, and under
``"training"`` the args, hyperparameters, git commit, versions, machine, wall time and
validation), ``NAME_params.pt`` and ``NAME_vecnormalize.json`` (weights and normalisation in
the project's pickle-free formats, :mod:`tactile_gym.rl.checkpoint`) and SB3's own ``NAME.zip``
and ``NAME_vecnormalize.pkl``; TensorBoard logs go to ``runs/tb/``, the ``best`` and ``last``
checkpoints (the same four files each) to ``runs/NAME/`` (``runs/NAME-2/`` and so on when an
earlier run's files are there).
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.fileio import atomic_write_text, free_run_dir
from tactile_gym.reporting import git_commit, machine_info, package_versions
from tactile_gym.rl.card import CardSpec, action_config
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
    Validation,
    _evaluations,
    _reference,
    _tracking_eval_callback,
    pid_va_reference,
    selection_key,
    validation_tracks,
)
from tactile_gym.rl.train_envs import (
    _check_choices,
    _normalised_env,
    make_train_env,
    obs_modes_of,
)

__all__ = [
    "ALGOS",
    "load_hyperparams",
    "make_train_env",
    "obs_modes_of",
    "pid_va_reference",
    "selection_key",
    "train",
    "validation_tracks",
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
    model: Any, vn: Any | None, card: CardSpec, suite: str, steps: int = 120
) -> np.ndarray:
    """Raw actor inputs from short rollouts of the model on two validation tracks, observed as
    the card says (``FrameStackObservation`` + flatten), for the export's parity check."""
    from tactile_gym.benchmarks.training import SuiteTrackEnv

    config = {"task": dict(card.action_config)} if card.action_config else {}
    env = SuiteTrackEnv(
        "validation",
        suite,
        card.frame_stack,
        obs_mode=card.obs_mode,
        action_mode=card.action_mode,
        config=config,
    )
    rows = []
    for episode in range(2):
        obs, _ = env.reset(seed=episode)
        for _ in range(steps // 2):
            rows.append(np.asarray(obs, np.float32).reshape(-1))
            x = vn.normalize_obs(rows[-1][None, :]) if vn is not None else rows[-1][None, :]
            action, _ = model.predict(x, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(np.asarray(action).reshape(-1))
            if terminated or truncated:
                break
    env.close()
    return np.stack(rows[::4]).astype(np.float32)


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


def _trained_on(h: _Hyper) -> dict[str, Any]:
    """What the record says the policy trained on."""
    split = h.env_kwargs.get("suite_split")
    if split is not None:
        return {"trained_on": f"the tracks of the benchmark split {split}"}
    return {
        "trained_on": "the randomised nominal track of the env (train-policy's own "
        "randomisation, not the suite's train split)",
        "speed_strata_mm_s": [list(s) for s in h.strata],
        "domain_randomization": True,
    }


def _train_section(
    h: _Hyper,
    seed: int,
    wall: float,
    eval_freq: int,
    torch_threads: int,
    init: Path | None,
    run_dir: Path,
) -> dict[str, Any]:
    return {
        "timesteps": h.total,
        "n_envs": h.n_envs,
        "seed": seed,
        "wall_s": wall,
        "steps_per_s": h.total / wall,
        **_trained_on(h),
        "env_kwargs": h.env_kwargs,
        "randomization": h.randomization,
        "overshoot_penalty": h.overshoot_penalty,
        "normalize": h.norm,
        "eval_freq": eval_freq,
        "torch_threads": torch_threads,
        "init_from": None if init is None else str(init),
        "run_dir": str(run_dir),
    }


def _run_folder(run_dir: str | Path | None, out: Path) -> Path:
    """``run_dir``, or ``runs/NAME`` (``runs/NAME-2`` and so on when an earlier run's
    checkpoints are there, so they are kept), created."""
    folder = Path(run_dir) if run_dir is not None else free_run_dir(Path("runs") / out.name)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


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


def _write_record(record: dict[str, Any], out: Path, run_dir: Path, init: Path | None) -> None:
    """``OUT.json`` (the card) and ``run_dir/record.json``; a continued run carries its
    parent's training record (the policy's full lineage)."""
    if init is not None and (init.parent / "record.json").is_file():
        parent = json.loads((init.parent / "record.json").read_text()).get("training") or {}
        lineage = {k: parent.get(k) for k in ("train", "args", "git_commit", "date", "parent")}
        lineage["evaluations"] = {
            k: v for k, v in (parent.get("evaluations") or {}).items() if k != "history"
        }
        record["training"]["parent"] = lineage
    text = json.dumps(record, indent=2, default=str) + "\n"
    atomic_write_text(out.with_suffix(".json"), text)
    (run_dir / "record.json").write_text(text)


def _export(
    model: Any, vecnorm: NormStats | None, out: Path, card: CardSpec, suite: str
) -> dict[str, Any]:
    """``OUT.onnx``, checked against SB3 on real (stacked) observations of validation tracks."""
    from tactile_gym.rl.export import export_actor

    sample = _sample_obs(model, vecnorm, card, suite)
    return export_actor(
        model,
        vecnorm,
        out.with_suffix(".onnx"),
        sample_obs=sample,
        metadata={
            "tactile_gym.policy": out.name,
            "algo": card.algo,
            "obs_mode": card.obs_mode,
            "action_mode": card.action_mode,
            "frame_stack": str(card.frame_stack),
        },
    )


def _train_env(env_id: str, h: _Hyper, v: Validation, init: Path | None, trust: bool) -> Any:
    """The (normalised) training vector env, observed as the card says."""
    venv = make_train_env(
        env_id,
        h.n_envs,
        v.choices.train_obs,
        v.card.action_mode,
        h.strata,
        h.env_kwargs,
        randomization=h.randomization,
        overshoot_penalty=h.overshoot_penalty,
        frame_stack=v.card.frame_stack,
    )
    return _normalised_env(venv, h, init, trust)


def _setup(
    algo: str,
    env_id: str,
    obs_mode: str,
    action_mode: str,
    out: Path,
    h: _Hyper,
    frame_stack: int,
    sel: Mapping[str, Any],
) -> Validation:
    """The card the run writes and what its checkpoints are validated on."""
    choices = _check_choices(
        algo, obs_mode, sel["ship"], sel["eval_obs_mode"], sel["select"], sel["select_obs"]
    )
    if not 1 <= frame_stack <= 64:
        raise ValueError(f"frame_stack must be in [1, 64], not {frame_stack}")
    card = CardSpec(
        out.name,
        algo,
        env_id,
        choices.train_obs[0],
        action_mode,
        frame_stack,
        action_config(h.env_kwargs.get("config")),
    )
    tracks = validation_tracks(sel["validation_tracks"], sel["suite"])
    return Validation(
        card, tracks, choices, sel["select"], _reference(tracks, choices, sel["select"])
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
    frame_stack: int = 1,
    validation_tracks: int = 8,
    suite: str = "nut_track_v1",
    eval_obs_mode: str | None = None,
    select: str = "mean",
    select_obs: str | None = None,
    suite_split: str | None = None,
    progress: bool = True,
    torch_threads: int = 1,
    args: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Trains ``algo`` on the observation (stacked over ``frame_stack`` steps) and writes the
    policy card at ``out`` (``out`` + .json/.onnx, and the checkpoint files); returns the card.

    ``init_from`` (``runs/NAME/last``) continues a checkpoint from its ``_params.pt`` and
    ``_vecnormalize.json``; its pickle-based SB3 files are loaded only with ``trust_pickle``.
    ``suite_split`` (``"nut_track_v1:train"``): train on that split's tracks."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3

    # (the env ids are registered: importing this module imported tactile_gym)
    env_id = env_id if "/" in env_id else f"tactile_gym/{env_id}"
    out = Path(out)
    h = _resolve_hyperparams(
        algo, env_id, hyperparams, n_envs, timesteps, action_mode, residual_velocity_m_s
    )
    h.env_kwargs.update({} if suite_split is None else {"suite_split": suite_split})
    sel = {
        "ship": ship,
        "eval_obs_mode": eval_obs_mode,
        "select": select,
        "select_obs": select_obs,
        "validation_tracks": validation_tracks,
        "suite": suite,
    }
    v = _setup(algo, env_id, obs_mode, action_mode, out, h, frame_stack, sel)
    torch.set_num_threads(torch_threads)
    run_dir = _run_folder(run_dir, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    init = Path(init_from) if init_from is not None else None
    venv = _train_env(env_id, h, v, init, trust_pickle)
    eval_cb = _tracking_eval_callback(v, max(eval_freq // h.n_envs, 1), run_dir)
    cls: Any = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
    tb = str(tensorboard_log) if tensorboard_log is not None else None
    model = _model(cls, h, venv, seed, tb, init, trust_pickle)
    wall = _learn(model, h.total, [eval_cb, *_callbacks(h.total, progress)], out.name)
    save_checkpoint(model, run_dir / "last_model.zip", run_dir / "last")
    shipped, vecnorm = _ship(model, eval_cb.history, run_dir, out, h, ship)
    exported = _export(model, vecnorm, out, v.card, suite)
    training = {
        "train": _train_section(h, seed, wall, eval_freq, torch_threads, init, run_dir),
        "evaluations": _evaluations(eval_cb.history, v),
        "export": {**exported, "shipped_checkpoint": shipped},
        **_provenance(h, args),
    }
    record = v.card.card(training)
    _write_record(record, out, run_dir, init)
    venv.close()
    if shipped == "best":
        shutil.copy(run_dir / "best_model.zip", run_dir / "shipped_model.zip")
    return record
