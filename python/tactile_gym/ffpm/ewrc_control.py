"""The control-rate part of the EWRC study (Eq. 16–21): NutTrack rollouts at 200 Hz with a
50 Hz camera, paired (PID-VA on the true force) and closed loop, for each EWRC form."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .ewrc_common import BETA_GRID, DEFAULT_EWRC, ewrc_config, ewrc_observe, study_estimator
from .metrics import group_label

# ----------------------------------------------------------------------------------------------
# Control rate


def env_config_json(speed_mm_s: float) -> str:
    """The full Rust config of ``NutTrack-v0`` at ``speed_mm_s`` (as ``gymnasium.make`` builds
    it)."""
    from tactile_gym.envs._common import EnvParams

    p = EnvParams.build(
        track="line",
        speed_pct=None,
        speed_mm_s=float(speed_mm_s),
        desired_force_n=2.0,
        obs_mode="ffpm_ewrc",
        action_mode="velocity",
        render_mode=None,
        roughness_rms_m=None,
        nut_positions_m=None,
        domain_randomization=False,
        randomization=None,
        frames=4,
        tactile_layout="frames",
        config=None,
    )
    return p.config_json


def rollout(config_json: str, estimator: Any, seed: int, drive: str = "estimate") -> dict[str, Any]:
    """One PID-VA episode of a ``_core.Env`` fed by ``estimator``; per control row (row 0 = reset):
    ``ticked``, ``estimate``, ``true``, ``measured`` (F/T force handed over), plus ``terminated``,
    ``truncated``, ``steps``. ``drive``: the controller reads ``"estimate"`` or ``"true"``."""
    from tactile_gym import _core

    if drive not in ("estimate", "true"):
        raise ValueError(f"drive={drive!r}: 'estimate' or 'true'")
    cfg = json.loads(config_json)
    task = cfg["task"]
    fd, vmax, dt = (
        float(task["desired_force_n"]),
        float(task["max_action_velocity_m_s"]),
        1.0 / float(cfg["rates"]["control_hz"]),
    )
    env = _core.Env(config_json, "external", "velocity")
    env.attach_estimator(estimator)
    law = _core.Controller("pid-va", json.dumps(task["controller"]))
    _, info = env.reset(int(seed))
    rows: dict[str, list[Any]] = {"ticked": [], "estimate": [], "true": [], "measured": []}

    def record(i: Mapping[str, Any]) -> None:
        rows["ticked"].append(bool(i["camera_ticked"]))
        rows["estimate"].append(np.asarray(i["force_estimate"], np.float64))
        rows["true"].append(np.asarray(i["force_true"], np.float64))
        rows["measured"].append(np.asarray(i["wrench_measured"][:3], np.float64))

    record(info)
    terminated = truncated = False
    while not (terminated or truncated):
        f = info["force_true"][2] if drive == "true" else info["force_estimate"][2]
        c = law.command(float(f), fd, dt)
        _, _, terminated, truncated, info = env.step(min(max(c / vmax, -1.0), 1.0))
        record(info)
    out: dict[str, Any] = {k: np.array(v) for k, v in rows.items()}
    out.update(
        terminated=bool(terminated), truncated=bool(truncated), steps=len(rows["ticked"]) - 1
    )
    # Why it ended early: the true normal force passed the safety limit, else contact was lost.
    out["end"] = (
        (
            "safety"
            if float(out["true"][:, 2].max()) > float(task["safety_force_n"])
            else "contact loss"
        )
        if terminated
        else "track end"
    )
    return out


def _ticks_since_frame(ticked: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(ticked)
    return np.arange(len(ticked)) - idx[np.cumsum(ticked) - 1]


def _control_errors(est: np.ndarray, r: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """|estimate − true| [steps, 3] and p for every row after the reset."""
    return np.abs(est[1:] - r["true"][1:]), _ticks_since_frame(r["ticked"])[1:]


def _control_score(errs: Sequence[np.ndarray], ps: Sequence[np.ndarray]) -> dict[str, Any]:
    e, p = np.concatenate(errs), np.concatenate(ps)
    return {
        "n_steps": int(e.shape[0]),
        "mae_n": float(e.mean()),
        "per_axis_mae_n": e.mean(axis=0).tolist(),
        "per_axis_max_abs_n": e.max(axis=0).tolist(),
        "per_tick_mae_n": [
            float(e[p == k].mean()) if np.any(p == k) else float("nan") for k in range(4)
        ],
        "per_tick_n": [int(np.sum(p == k)) for k in range(4)],
    }


def control_configs(
    alpha: float, horizon: int, beta_consistent: float, beta_printed: float
) -> list[dict[str, Any]]:
    """The configs of the control-rate comparison (name, correction, EWRC dict, description)."""
    base = {"alpha": alpha, "horizon": horizon}
    return [
        {
            "name": "raw",
            "correction": "raw",
            "ewrc": ewrc_config(),
            "what": "FFPM F_p, held between frames",
        },
        {
            "name": "hold",
            "correction": "ewrc",
            "ewrc": ewrc_config(**base, prediction_steps=0),
            "what": "EWRC F_c (Eq. 14) held between frames (prediction_steps = 0)",
        },
        {
            "name": "consistent",
            "correction": "ewrc",
            "ewrc": ewrc_config(**base, beta=beta_consistent),
            "what": f"consistent Eq. 21, tuned β = {beta_consistent:g}",
        },
        {
            "name": "printed-paper",
            "correction": "ewrc",
            "ewrc": ewrc_config(**base, beta=round(1.0 - alpha, 10), printed_form=True),
            "what": f"printed Eq. 20–21, β = 1 − α = {1.0 - alpha:g} (Remark 2)",
        },
        {
            "name": "printed-tuned",
            "correction": "ewrc",
            "ewrc": ewrc_config(**base, beta=beta_printed, printed_form=True),
            "what": f"printed Eq. 20–21, tuned β = {beta_printed:g}",
        },
        {
            "name": "rust-default",
            "correction": "ewrc",
            "ewrc": ewrc_config(),
            "what": f"the Rust default (α {DEFAULT_EWRC['alpha']}, K {DEFAULT_EWRC['horizon']}, "
            f"consistent, β {DEFAULT_EWRC['beta']}): today's obs_mode='ffpm_ewrc'",
        },
    ]


def _replica_mae(raw_rolls: Sequence[Mapping[str, Any]], cfg: Mapping[str, Any]) -> float:
    errs = [
        np.abs(ewrc_observe(r["ticked"], r["estimate"], r["measured"], cfg)[1:] - r["true"][1:])
        for r in raw_rolls
    ]
    return float(np.concatenate(errs).mean())


def _beta_grid(
    rolls: Sequence[Mapping[str, Any]], base: Mapping[str, Any], betas: Sequence[float]
) -> dict[str, Any]:
    """Replica MAE of each prediction form over ``betas``, and of holding F_c (offline replay)."""
    grid: dict[str, Any] = {
        form: [
            {
                "beta": b,
                "mae_n": _replica_mae(
                    rolls, ewrc_config(**base, beta=b, printed_form=form == "printed")
                ),
            }
            for b in betas
        ]
        for form in ("consistent", "printed")
    }
    grid["hold"] = _replica_mae(rolls, ewrc_config(**base, prediction_steps=0))
    return grid


def _rollout_score(rolls: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The control-rate scores of some rollouts of one config at one speed."""
    errs, ps = zip(*(_control_errors(r["estimate"], r) for r in rolls), strict=True)
    sc = _control_score(errs, ps)
    sc["steps"] = [int(r["steps"]) for r in rolls]
    sc["terminated"] = int(sum(r["terminated"] for r in rolls))
    sc["ends"] = [r["end"] for r in rolls]
    sc["fz_tracking_mae_n"] = float(
        np.mean(np.concatenate([np.abs(r["true"][1:, 2] - 2.0) for r in rolls]))
    )
    return sc


def _replica_diff(
    rolls: Sequence[Mapping[str, Any]], raw: Sequence[Mapping[str, Any]], cfg: Mapping[str, Any]
) -> float:
    """The paired trajectory is the raw one: how far the offline replay is from the
    Rust rollouts."""
    diff = 0.0
    for r, rr in zip(rolls, raw, strict=True):
        rep = ewrc_observe(rr["ticked"], rr["estimate"], rr["measured"], cfg)
        diff = max(
            diff,
            float(np.max(np.abs(rep - r["estimate"]))),
            float(np.max(np.abs(rr["true"] - r["true"]))),
        )
    return diff


def _config_results(
    c: Mapping[str, Any],
    est: Any,
    cfg_json: Mapping[float, str],
    eval_seeds: Sequence[int],
    raw_eval: dict[float, list[dict[str, Any]]],
) -> tuple[dict[str, Any], float]:
    """One config's paired and closed-loop scores per speed; the replica check's max diff.
    The raw config (first) fills ``raw_eval`` with its paired rollouts."""
    res: dict[str, Any] = {"what": c["what"], "ewrc": c["ewrc"], "correction": c["correction"]}
    replica_diff = 0.0
    for drive, key in (("true", "paired"), ("estimate", "closed")):
        per_speed = {}
        for s in cfg_json:
            rolls = [rollout(cfg_json[s], est, sd, drive) for sd in eval_seeds]
            if c["name"] == "raw" and drive == "true":
                raw_eval[s] = rolls
            if c["name"] != "raw" and drive == "true":
                replica_diff = max(replica_diff, _replica_diff(rolls, raw_eval[s], c["ewrc"]))
            per_speed[group_label(s)] = _rollout_score(rolls)
            if (
                key == "paired"
                and c["name"] in ("raw", "hold", "consistent", "printed-paper")
                and s == min(cfg_json)
            ):
                res.setdefault("_trace", rolls[0])
        res[key] = per_speed
    return res, replica_diff


def control_rate_eval(
    model_path: str | os.PathLike[str],
    alpha: float,
    horizon: int,
    *,
    speeds: Sequence[float] = (20.0, 150.0),
    seed: int = 0,
    n_seeds: int = 3,
    threads: int = 1,
    betas: Sequence[float] = BETA_GRID,
    log: Any = None,
) -> dict[str, Any]:
    """The control-rate comparison of the module docstring."""
    t0 = time.perf_counter()
    say = log or (lambda *_: None)
    cfg_json = {float(s): env_config_json(s) for s in speeds}
    eval_seeds = [seed + i for i in range(n_seeds)]
    tune_seeds = [seed + 100 + i for i in range(n_seeds)]
    raw_est = study_estimator(model_path, "raw", threads=threads)
    base = {"alpha": alpha, "horizon": horizon}

    # β tuning: paired raw rollouts on the tuning seeds, the observer replayed offline.
    tune_rolls = [rollout(cfg_json[s], raw_est, sd, "true") for s in cfg_json for sd in tune_seeds]
    tune_grid = _beta_grid(tune_rolls, base, betas)
    tune: dict[str, Any] = {
        form: {
            "grid": tune_grid[form],
            "best_beta": min(tune_grid[form], key=lambda r: r["mae_n"])["beta"],
        }
        for form in ("consistent", "printed")
    }
    tune["hold_mae_n"] = tune_grid["hold"]
    say(
        f"control: tuned β consistent {tune['consistent']['best_beta']}, "
        f"printed {tune['printed']['best_beta']}"
    )
    configs = control_configs(
        alpha, horizon, tune["consistent"]["best_beta"], tune["printed"]["best_beta"]
    )
    results: dict[str, Any] = {}
    raw_eval: dict[float, list[dict[str, Any]]] = {}
    replica_diff = 0.0
    for c in configs:
        est = (
            raw_est
            if c["name"] == "raw"
            else study_estimator(model_path, c["correction"], c["ewrc"], threads=threads)
        )
        results[c["name"]], diff = _config_results(c, est, cfg_json, eval_seeds, raw_eval)
        replica_diff = max(replica_diff, diff)
        say(f"control: {c['name']} done ({time.perf_counter() - t0:.0f} s)")

    # The β grid on the evaluation seeds (paired, offline replay, verified above).
    grid: dict[str, Any] = {}
    for s in cfg_json:
        rolls = raw_eval[s]
        grid[group_label(s)] = _beta_grid(rolls, base, betas)
        grid[group_label(s)]["raw"] = float(
            np.concatenate([np.abs(r["estimate"][1:] - r["true"][1:]) for r in rolls]).mean()
        )

    # obs_mode="ffpm_ewrc" through gymnasium is the same code as the Rust-default config here.
    gym_check = _gym_equivalence(model_path, max(cfg_json), seed, cfg_json[max(cfg_json)], threads)
    return {
        "speeds_mm_s": [float(s) for s in cfg_json],
        "eval_seeds": eval_seeds,
        "tune_seeds": tune_seeds,
        "alpha": alpha,
        "horizon": horizon,
        "tuning": tune,
        "configs": results,
        "beta_grid_eval": grid,
        "replica_max_abs_diff_n": replica_diff,
        "gym_equivalence_max_abs_diff_n": gym_check,
        "seconds": time.perf_counter() - t0,
    }


def _gym_equivalence(
    model_path: str | os.PathLike[str], speed: float, seed: int, config_json: str, threads: int
) -> float:
    """Max |difference| of the estimates of ``gymnasium.make(obs_mode="ffpm_ewrc")`` and of a
    ``_core.Env`` with an attached default-config estimator, same episode and PID-VA drive."""
    import gymnasium as gym

    import tactile_gym  # noqa: F401  (registers the ids)
    from tactile_gym import _core

    env = gym.make(
        "tactile_gym/NutTrack-v0",
        obs_mode="ffpm_ewrc",
        speed_mm_s=float(speed),
        ffpm_model=str(model_path),
    )
    base: Any = env.unwrapped  # the tactile_gym env under the wrappers
    _, info = env.reset(seed=seed)
    task = base.episode_config["task"]
    law = _core.Controller("pid-va", json.dumps(task["controller"]))
    fd, vmax, dt = (
        float(task["desired_force_n"]),
        float(task["max_action_velocity_m_s"]),
        base.control_dt,
    )
    ests = [np.asarray(info["force_estimate"])]
    done = False
    while not done:
        c = law.command(float(info["force_estimate"][2]), fd, dt)
        _, _, te, tr, info = env.step(np.array([min(max(c / vmax, -1.0), 1.0)]))
        ests.append(np.asarray(info["force_estimate"]))
        done = te or tr
    env.close()
    mine = rollout(
        config_json,
        study_estimator(model_path, "ewrc", None, threads=threads),
        base.episode_seed,
        "estimate",
    )
    a = np.array(ests)
    if a.shape != mine["estimate"].shape:
        return float("inf")
    return float(np.max(np.abs(a - mine["estimate"])))
