"""Which checkpoint ``train-policy`` ships: force-tracking evaluations of each checkpoint on the
benchmark track, ranked by early-ended episodes, then mean RMSE or the worst ratio to PID-VA."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.rl.checkpoint import (
    save_checkpoint,
)
from tactile_gym.rl.train_envs import EVAL_SPEEDS_MM_S, _Choices, make_eval_env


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
