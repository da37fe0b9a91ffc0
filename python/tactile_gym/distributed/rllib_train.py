"""``train-policy --engine rllib``: PPO or SAC on RLlib's new API stack, every env runner
stepping one native Rust vector env, ending in the same policy card + ONNX actor as SB3
training (``OUT.json``, ``OUT.onnx``), so ``run``, ``benchmark`` and users' loops take the
policy unchanged. RLlib's own checkpoint is kept in ``runs/NAME/rllib_checkpoint`` (or
``runs/NAME-2/...`` when an earlier run's files are in ``runs/NAME``) for ``--resume``. The
shipped policy is the last one (no checkpoint ranking on validation tracks, unlike the SB3
path)."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.distributed.cluster import ray_session
from tactile_gym.distributed.rllib_config import RllibPlan, algorithm_config
from tactile_gym.errors import config_error
from tactile_gym.fileio import atomic_write_text
from tactile_gym.rl.card import CardSpec

__all__ = ["CHECKPOINT_DIR", "check_env_config", "restore_checkpoint", "set_log_std", "train_rllib"]

#: The RLlib checkpoint's folder inside the run folder.
CHECKPOINT_DIR = "rllib_checkpoint"

#: The observation filter's state in checkpoints written before ``BatchedMeanStdFilter``
#: (commit 0870e57): under RLlib's class name, which today's pipeline does not look for.
_LEGACY_FILTER = Path("env_runner/env_to_module_connector/MeanStdFilter/state.pkl")


def _save_checkpoint(algo: Any, run_dir: Path) -> Path:
    """RLlib's checkpoint written beside the last one, then moved into its place."""
    dest = run_dir / CHECKPOINT_DIR
    tmp = run_dir / f".{CHECKPOINT_DIR}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(str(tmp.resolve()))
    old = run_dir / f".{CHECKPOINT_DIR}.old"
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        dest.rename(old)
    tmp.rename(dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest


def _set_filter_state(state: Mapping[str, Any], runner: Any) -> None:
    """Inside an env runner: ``state`` onto its batched observation filter (a module-level
    function, so Ray can send it to the runners)."""
    from tactile_gym.distributed.rllib_filter import BatchedMeanStdFilter

    for connector in getattr(getattr(runner, "_env_to_module", None), "connectors", []):
        if isinstance(connector, BatchedMeanStdFilter):
            connector.set_state(dict(state))


def set_log_std(algo: Any, value: float) -> None:
    """Starts the PPO module's log-std near ``value`` (SB3's ``log_std_init``), on the learner
    and every env runner: the bias of the policy head's log-std outputs (the second half of its
    last layer's outputs; the first half is the mean)."""
    import torch
    from ray.rllib.core import DEFAULT_MODULE_ID

    def start(learner: Any) -> None:
        head = learner.module[DEFAULT_MODULE_ID].pi
        last = [m for m in head.modules() if isinstance(m, torch.nn.Linear)][-1]
        with torch.no_grad():
            last.bias[last.out_features // 2 :] = value

    algo.learner_group.foreach_learner(start)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group)


def restore_checkpoint(algo: Any, checkpoint: Path) -> None:
    """RLlib's restore of ``checkpoint``; one written before the batched filter also gets its
    filter statistics onto the driver and every runner (RLlib's restore skips them)."""
    import pickle

    algo.restore_from_path(str(Path(checkpoint).resolve()))
    legacy = Path(checkpoint) / _LEGACY_FILTER
    if legacy.is_file() and not (legacy.parent.parent / "BatchedMeanStdFilter").exists():
        state = pickle.loads(legacy.read_bytes())  # RLlib's restore unpickles the same folder
        algo.env_runner_group.foreach_env_runner(
            functools.partial(_set_filter_state, state), local_env_runner=True
        )


def _iteration_row(r: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers of one ``algo.train()`` result the training record keeps."""
    runners, timers = r.get("env_runners") or {}, r.get("timers") or {}
    return {
        "iteration": int(r.get("training_iteration", 0)),
        "env_steps": int(runners.get("num_env_steps_sampled_lifetime", 0)),
        "episode_return_mean": runners.get("episode_return_mean"),
        "episode_len_mean": runners.get("episode_len_mean"),
        "sampling_s": timers.get("env_runner_sampling_timer"),
        "learner_s": timers.get("learner_update_timer"),
        "iteration_s": r.get("time_this_iter_s"),
    }


def _lifetime_steps(algo: Any) -> int:
    """Env steps the algorithm has sampled so far (a resumed one counts its checkpoint's)."""
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

    try:
        key = (ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME)
        return int(algo.metrics.peek(key, default=0))
    except (KeyError, AttributeError, TypeError, ValueError):
        return 0


def _learn(
    algo: Any, total: int, progress: bool, checkpoint_every: int, run_dir: Path
) -> tuple[list[dict[str, Any]], int]:
    """``algo.train()`` until ``total`` more env steps were sampled: one row per iteration
    and the steps sampled; RLlib's checkpoint saved every ``checkpoint_every`` iterations."""
    from tqdm import tqdm

    base = _lifetime_steps(algo)
    rows: list[dict[str, Any]] = []
    with tqdm(total=total, unit="step", disable=not progress, mininterval=2.0) as bar:
        while not rows or rows[-1]["env_steps"] - base < total:
            rows.append(_iteration_row(algo.train()))
            bar.update(min(rows[-1]["env_steps"] - base, total) - bar.n)
            if checkpoint_every and len(rows) % checkpoint_every == 0:
                _save_checkpoint(algo, run_dir)
    return rows, rows[-1]["env_steps"] - base


def _sample_obs(
    card: CardSpec, env_config: Mapping[str, Any], actor: Any, steps: int = 120
) -> np.ndarray:
    """Observations of a short rollout of ``actor`` on one env of the training kind, for the
    export's parity check."""
    import gymnasium as gym
    import torch

    kwargs: dict[str, Any] = {"obs_mode": card.obs_mode, "action_mode": card.action_mode}
    if env_config.get("config"):
        kwargs["config"] = env_config["config"]
    env = gym.make(card.env_id, **kwargs)
    obs, _ = env.reset(seed=0)
    rows = []
    for _ in range(steps):
        rows.append(np.asarray(obs, np.float32).reshape(-1))
        with torch.no_grad():
            action = actor(torch.as_tensor(rows[-1][None, :])).numpy()[0]
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return np.stack(rows[::4])


def _record_section(
    plan: RllibPlan, rows: list[dict[str, Any]], steps: int, wall: float
) -> dict[str, Any]:
    return {
        "engine": "rllib",
        "timesteps": steps,
        "iterations": len(rows),
        "num_env_runners": plan.num_env_runners,
        "num_envs_per_runner": plan.num_envs_per_runner,
        "seed": plan.seed,
        "wall_s": wall,
        "steps_per_s": steps / wall if wall > 0 else None,
        "sampling_s": sum(r["sampling_s"] or 0.0 for r in rows),
        "learner_s": sum(r["learner_s"] or 0.0 for r in rows),
        "env_config": plan.env_config,
        "rllib_training": plan.training,
        "fcnet_hiddens": plan.hidden,
        "trained_on": f"the tracks of the benchmark split {plan.env_config['suite_split']}"
        if plan.env_config.get("suite_split")
        else "the randomised nominal track of the env (domain randomisation over the "
        "whole speed range of the hyperparams' strata in one vector env per runner)",
        "last_iteration": rows[-1],
    }


def _provenance(plan: RllibPlan, args: Mapping[str, Any] | None) -> dict[str, Any]:
    from tactile_gym.reporting import git_commit, machine_info, package_versions

    m = machine_info()
    versions = package_versions(["tactile_gym", "ray", "torch", "gymnasium", "numpy"])
    return {
        "hyperparams": plan.hyperparams,
        "args": dict(args or {}),
        "git_commit": git_commit(short=False),
        "versions": {**versions, "python": m.python},
        "machine": {"platform": m.platform, "processor": m.processor, "cpu_count": m.logical_cores},
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _obs_filter(algo: Any, plan: RllibPlan) -> Any:
    """The observation filter's statistics of the first env runner (RLlib syncs them over the
    runners after every iteration), or None when the run has no filter."""
    from tactile_gym.distributed.rllib_export import runner_obs_filter

    if not plan.normalize_obs:
        return None
    remote = plan.num_env_runners > 0
    found = algo.env_runner_group.foreach_env_runner(runner_obs_filter, local_env_runner=not remote)
    return found[0] if found else None


def check_env_config(plan: RllibPlan) -> None:
    """Builds one env of the runners' kind here first, so a bad env setting is the project's
    one-line error now instead of every env runner dying with a traceback later; checks the
    action space that ``algorithm_config``'s ``normalize_actions=False`` relies on."""
    from tactile_gym.distributed.rllib_env import make_env

    env = make_env({**plan.env_config, "num_envs": 1})
    try:
        space = env.single_action_space
        if not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
            raise config_error(
                "action_space",
                f"{space}: RLlib runs send actions unclipped (normalize_actions=False), "
                "for envs whose action space is Box(-1, 1) and that clip actions themselves",
            )
    finally:
        env.close()


def _checked_config(plan: RllibPlan) -> Any:
    """The RLlib config, validated before Ray starts; RLlib's refusal as one ConfigError."""
    config = algorithm_config(plan)
    try:
        config.validate()
    except (ValueError, TypeError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise config_error(
            "hyperparams", f"RLlib refused the config ({first}); fix the hyperparams entry"
        ) from None
    return config


def _local_cpus(plan: RllibPlan) -> int:
    """A local Ray's CPUs: every core, and at least one per env runner (so a run with more
    runners than cores shares them instead of waiting for CPUs that never come)."""
    return max(os.cpu_count() or 1, plan.num_env_runners)


def train_rllib(
    plan: RllibPlan,
    card: CardSpec,
    out: Path,
    *,
    run_dir: Path,
    address: str | None = None,
    resume: Path | None = None,
    checkpoint_every: int = 10,
    progress: bool = True,
    args: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Trains ``plan`` on Ray (the cluster of ``address`` / ``RAY_ADDRESS``, else a local
    instance), continuing RLlib's checkpoint ``resume`` if given; writes ``out``.onnx and
    ``out``.json (the policy card, returned) and keeps the checkpoint in ``run_dir``."""
    import torch

    from tactile_gym.distributed.rllib_export import RllibActor, export_rllib_actor

    check_env_config(plan)
    config = _checked_config(plan)
    with ray_session(address, _local_cpus(plan)):
        algo = config.build_algo()
        run_dir.mkdir(parents=True, exist_ok=True)  # once Ray and the config are fine
        try:
            if resume is not None:
                restore_checkpoint(algo, Path(resume))
            elif plan.log_std_init is not None:
                set_log_std(algo, plan.log_std_init)
            t0 = time.perf_counter()
            rows, steps = _learn(algo, plan.timesteps, progress, checkpoint_every, run_dir)
            wall = time.perf_counter() - t0
            checkpoint = _save_checkpoint(algo, run_dir)
            module = algo.get_module()
            obs_filter = _obs_filter(algo, plan)
        finally:
            algo.stop()
    module = module.to("cpu").eval()
    torch.set_grad_enabled(True)
    actor = RllibActor(module, 1, plan.algo == "sac", obs_filter).eval()
    sample = _sample_obs(card, plan.env_config, actor)
    meta = {
        "tactile_gym.policy": out.name,
        "algo": card.algo,
        "engine": "rllib",
        "obs_mode": card.obs_mode,
        "action_mode": card.action_mode,
        "frame_stack": str(card.frame_stack),
    }
    exported = export_rllib_actor(actor, out.with_suffix(".onnx"), sample, meta)
    if obs_filter is not None:
        exported["obs_filter"] = dataclasses.asdict(obs_filter)
    training = {
        "train": _record_section(plan, rows, steps, wall),
        "export": {**exported, "shipped_checkpoint": "last", "rllib_checkpoint": str(checkpoint)},
        "iterations": rows,
        **_provenance(plan, args),
    }
    if resume is not None:
        training["train"]["resumed_from"] = str(resume)
    record = card.card(training)
    text = json.dumps(record, indent=2, default=str) + "\n"
    atomic_write_text(out.with_suffix(".json"), text)
    atomic_write_text(run_dir / "record.json", text)
    return record
