"""EWRC evaluation (Sec. III-E): builds ``docs/results/ewrc.md`` and its figures.

Everything runs through the Rust estimator ``tactile_gym._core.FfpmEstimator``, the code behind
the env's ``ffpm`` / ``ffpm_ewrc`` observation modes (ONNX Runtime, 1 intra-op thread).

Frame rate (Eq. 14)
===================

Each episode of a split goes through ``FfpmEstimator.run_sequence(frames, ft_measured[:, :3])``
once with ``correction="raw"`` (F_p) and once with ``correction="ewrc"`` (F_c). The dataset's
``ft_measured`` at frame t is the F/T reading that *arrives* at frame t (the simulated sensor is
already 4 frames = 80 ms late, low-passed and noisy), exactly what the env hands the estimator.
Scored against ``force_true`` on every frame from the model's T-th on (the first T − 1 frames
of an episode have no full window; :mod:`tactile_gym.ffpm.evaluate` scores the same frames):
MAE per axis, overall MAE (all axes pooled), max |error| per axis, per sliding speed.

Tuning: α and K (``horizon``) are picked on the **validation** split by overall frame MAE, on a
grid. The grid is scored with :func:`ewrc_correct_np`, a numpy copy of ``ffpm::ewrc`` fed with
the Rust raw outputs (one model pass); the copy is checked against the Rust EWRC on the chosen
point (``replica_max_abs_diff_n``), and every reported test number comes from the Rust path.

Control rate (Eq. 16–21)
========================

Rollouts of the NutTrack env (``_core.Env(config, "external", "velocity")`` with an attached
``FfpmEstimator``; the same code as ``gymnasium.make("tactile_gym/NutTrack-v0",
obs_mode="ffpm_ewrc")``, checked bit for bit for the default config), driven by the PID
variable-admittance law (``_core.Controller("pid-va")``, action = command / v_max clipped to
[−1, 1]), 200 Hz control, 50 Hz camera. The estimate after every control step is scored against
the true force (all steps after the reset, ticks p = 0 … 3 after a frame). Two drives:

- ``paired``: the controller reads the TRUE force, so every estimator sees the same trajectory,
  frames and F/T readings; differences are the estimator's alone. β is tuned here on separate
  seeds (``seed + 100 + i``) with the numpy copy of the prediction (checked against Rust), then
  every config is rolled out in Rust on the evaluation seeds (``seed + i``).
- ``closed``: the controller reads the estimate (the deployed loop); trajectories differ per
  estimator, episodes may end early (safety force or contact loss), both reported.

Configs: raw FFPM held between frames; EWRC holding F_c (``prediction_steps = 0``: predict(p)
returns F_c for every p, the β → 1 limit of the consistent form, since ``validate()`` requires
β < 1); consistent form with the tuned β; printed form (Eq. 20–21 as printed) with β = 1 − α
(Remark 2) and with its own tuned β; and the Rust default config (what ``ffpm_ewrc`` runs).

Result keys
===========

:func:`evaluate_frame_rate` returns :data:`FRAME_RESULT_KEYS` (and ``_preds``, the per-episode
estimates, for plots); its ``"raw"`` and ``"ewrc"``
entries are :func:`score_frames` dicts with :data:`SCORE_KEYS` (``per_speed`` maps a speed label
to the same keys without ``per_speed``). :func:`build_report` returns the whole result dict
(``frame``, ``tuning``, ``frame_default``, ``frame_tuned``, ``control``, ``figures``, ``header``).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.reporting import command_line, machine_info, sha256_file, utc_now

from .dataset import load_dataset, manifest_sha256
from .metrics import group_label

__all__ = [
    "DEFAULT_EWRC",
    "FRAME_RESULT_KEYS",
    "SCORE_KEYS",
    "add_parser",
    "add_report_parser",
    "build_report",
    "ewrc_config",
    "ewrc_correct_np",
    "ewrc_predict_np",
    "evaluate_frame_rate",
    "study_estimator",
    "rollout",
    "run",
    "run_sequences",
    "score_frames",
    "tune_frame_rate",
]

AXES = ("x", "y", "z")
#: ``ffpm::EwrcConfig::default()`` (rust/ffpm/src/ewrc.rs).
DEFAULT_EWRC: dict[str, Any] = {
    "alpha": 0.6,
    "beta": 0.6,
    "delay_frames": 4,
    "horizon": 2,
    "prediction_steps": 3,
    "printed_form": False,
}
ALPHA_GRID = tuple(round(0.30 + 0.05 * i, 2) for i in range(14))  # 0.30 … 0.95
HORIZON_GRID = (0, 1, 2, 3, 4, 6, 8, 12)
BETA_GRID = (0.0, 0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.99)
SCORE_KEYS = ("n_frames", "mae_n", "per_axis_mae_n", "per_axis_max_abs_n", "per_speed")
FRAME_RESULT_KEYS = (
    "split",
    "n_episodes",
    "scored",
    "skip_frames",
    "ewrc_config",
    "raw",
    "ewrc",
    "reduction_pct",
    "max_abs_change_n",
    "target_mae_cut_pct",
    "target_met",
    "seconds",
)
TARGET_CUT_PCT = 10.0
PAPER_MAE = {"ffpm": [0.15, 0.12, 0.16], "ewrc": [0.13, 0.10, 0.15]}


# ----------------------------------------------------------------------------------------------
# The Rust estimator and the numpy copy of EWRC


def ewrc_config(**overrides: Any) -> dict[str, Any]:
    """A full EwrcConfig dict: the Rust defaults with ``overrides``."""
    unknown = set(overrides) - set(DEFAULT_EWRC)
    if unknown:
        raise ValueError(f"unknown EWRC fields {sorted(unknown)}")
    return {**DEFAULT_EWRC, **overrides}


#: The estimator's correction → the env's obs mode that selects it.
_OBS_MODE = {"raw": "ffpm", "ewrc": "ffpm_ewrc"}


def study_estimator(
    model_path: str | os.PathLike[str],
    correction: str,
    ewrc: Mapping[str, Any] | None = None,
    *,
    threads: int = 1,
) -> Any:
    """The env's Rust ``FfpmEstimator`` (:func:`tactile_gym.ffpm_runtime.make_ffpm_estimator`)
    for one env, streaming; ``correction`` "raw" (F_p) or "ewrc" (F_c; ``ewrc=None``: the Rust
    default EwrcConfig)."""
    from tactile_gym.ffpm_runtime import make_ffpm_estimator

    return make_ffpm_estimator(
        _OBS_MODE[correction],
        1,
        model_path,
        threads=threads,
        ewrc_json=None if ewrc is None else json.dumps(dict(ewrc)),
    )


def ewrc_correct_np(
    fp: np.ndarray, fr_arrived: np.ndarray, alpha: float, delay: int = 4, horizon: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """numpy copy of ``Ewrc::update_frame`` + ``correct`` over one episode: (F_c [N, 3], S [N, 3]).

    ``fp[t]`` is F_p(t), ``fr_arrived[t]`` the reading that arrives at frame t, F_r(t − d). The
    residual formed at frame t ≥ d is r[t] = fr_arrived[t] − fp[t − d] (= e(t − d)), and
    S(t) = Σ_{j=0}^{K} α^{d+j} r[t − j], missing residuals counting 0.
    """
    fp = np.asarray(fp, np.float64)
    fr = np.asarray(fr_arrived, np.float64)
    n = fp.shape[0]
    res = np.zeros_like(fp)
    if n > delay:
        res[delay:] = fr[delay:] - fp[: n - delay]
    s = np.zeros_like(fp)
    for j in range(horizon + 1):
        w = alpha ** (delay + j)
        if j == 0:
            s += w * res
        elif j < n:
            s[j:] += w * res[: n - j]
    return fp + s, s


def prediction_gain(
    p: np.ndarray, beta: float, prediction_steps: int, printed_form: bool
) -> np.ndarray:
    """The multiple of S that ``Ewrc::predict(p)`` adds to F_c (0 at p = 0)."""
    p = np.minimum(np.asarray(p, np.int64), prediction_steps)
    if printed_form:
        g = -np.array([sum(beta**i for i in range(k + 1)) for k in range(prediction_steps + 1)])
    else:
        g = 1.0 - beta ** np.arange(prediction_steps + 1, dtype=np.float64)
    g[0] = 0.0
    return g[p]


def ewrc_predict_np(
    ticked: np.ndarray, fp_held: np.ndarray, fr_arrived: np.ndarray, cfg: Mapping[str, Any]
) -> np.ndarray:
    """numpy copy of ``ForceObserver`` with EWRC at control rate, from a raw-mode rollout.

    ``ticked[i]``: the camera ticked at control row i (row 0, the reset, must tick);
    ``fp_held[i]``: the raw estimate after row i (F_p of the newest frame); ``fr_arrived[i]``:
    the F/T force handed over at row i. Returns the EWRC estimate after every row.
    """
    ticked = np.asarray(ticked, bool)
    if not ticked[0]:
        raise ValueError("row 0 (the reset) must carry a camera frame")
    idx = np.flatnonzero(ticked)
    fc, s = ewrc_correct_np(
        np.asarray(fp_held)[idx],
        np.asarray(fr_arrived)[idx],
        cfg["alpha"],
        cfg["delay_frames"],
        cfg["horizon"],
    )
    frame = np.cumsum(ticked) - 1
    rows = np.arange(len(ticked))
    p = rows - idx[frame]
    g = prediction_gain(p, cfg["beta"], cfg["prediction_steps"], cfg["printed_form"])
    return fc[frame] + g[:, None] * s[frame]


# ----------------------------------------------------------------------------------------------
# Frame rate


def _episodes(data_dir: str | os.PathLike[str], split: str) -> list[dict[str, Any]]:
    ds = load_dataset(data_dir)
    out = []
    for ep in ds.episodes(split):
        out.append(
            {
                "episode_id": ep.episode_id,
                "speed_mm_s": ep.speed_mm_s,
                "trajectory": ep.trajectory,
                "frames": np.ascontiguousarray(ep.frames),
                "force_true": ep.force_true.astype(np.float64),
                "ft": np.ascontiguousarray(ep.ft_measured[:, :3], dtype=np.float64),
                "time_s": ep.time_s,
            }
        )
    if not out:
        raise ValueError(f"split {split!r} of {data_dir} has no episodes")
    return out


def run_sequences(estimator: Any, episodes: Sequence[Mapping[str, Any]]) -> list[np.ndarray]:
    """``run_sequence`` on each episode: the estimate after each frame, [N, 3] per episode."""
    return [np.asarray(estimator.run_sequence(ep["frames"], ep["ft"])) for ep in episodes]


def _abs_errors(
    preds: Sequence[np.ndarray], episodes: Sequence[Mapping[str, Any]], skip: int
) -> tuple[np.ndarray, np.ndarray]:
    errs, speeds = [], []
    for p, ep in zip(preds, episodes):
        e = np.abs(p[skip:] - ep["force_true"][skip:])
        errs.append(e)
        speeds.append(np.full(len(e), np.nan if ep["speed_mm_s"] is None else ep["speed_mm_s"]))
    return np.concatenate(errs), np.concatenate(speeds)


def _score(err: np.ndarray) -> dict[str, Any]:
    return {
        "n_frames": int(err.shape[0]),
        "mae_n": float(err.mean()),
        "per_axis_mae_n": err.mean(axis=0).tolist(),
        "per_axis_max_abs_n": err.max(axis=0).tolist(),
    }


def score_frames(
    preds: Sequence[np.ndarray], episodes: Sequence[Mapping[str, Any]], skip: int
) -> dict[str, Any]:
    """MAE (overall, per axis) and max |error| per axis vs ``force_true``, frames ``skip:`` of each
    episode, and the same per sliding speed (keys :data:`SCORE_KEYS`)."""
    err, speeds = _abs_errors(preds, episodes, skip)
    out = _score(err)
    labels = np.array([group_label(s) for s in speeds], dtype=object)
    keys = sorted(
        set(labels.tolist()), key=lambda s: (s == "unknown", float(s) if s != "unknown" else 0.0)
    )
    out["per_speed"] = {k: _score(err[labels == k]) for k in keys}
    return out


def _compare(raw: Mapping[str, Any], cor: Mapping[str, Any]) -> dict[str, Any]:
    red = [
        100.0 * (1.0 - c / r) if r > 0 else float("nan")
        for r, c in zip(raw["per_axis_mae_n"], cor["per_axis_mae_n"])
    ]
    dmax = [c - r for r, c in zip(raw["per_axis_max_abs_n"], cor["per_axis_max_abs_n"])]
    return {
        "reduction_pct": {"per_axis": red, "overall": 100.0 * (1.0 - cor["mae_n"] / raw["mae_n"])},
        "max_abs_change_n": dmax,
        "target_met": bool(all(r >= TARGET_CUT_PCT for r in red) and all(d <= 0.0 for d in dmax)),
    }


def _model_frames(model_path: str | os.PathLike[str]) -> int:
    from .evaluate import model_window_shape, open_session

    return model_window_shape(open_session(model_path, 1))[0]


def evaluate_frame_rate(
    data_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    split: str = "test",
    ewrc: Mapping[str, Any] | None = None,
    *,
    threads: int = 1,
    raw_preds: Sequence[np.ndarray] | None = None,
    episodes: Sequence[Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """Raw FFPM vs EWRC (Eq. 14) on ``split``, both through the Rust estimator; keys
    :data:`FRAME_RESULT_KEYS` (``ewrc=None``: the Rust default config). ``raw_preds`` /
    ``episodes`` reuse an earlier raw pass over the same split."""
    t0 = time.perf_counter()
    eps = list(episodes) if episodes is not None else _episodes(data_dir, split)
    skip = _model_frames(model_path) - 1
    cfg = ewrc_config(**(ewrc or {}))
    raw = (
        list(raw_preds)
        if raw_preds is not None
        else run_sequences(study_estimator(model_path, "raw", threads=threads), eps)
    )
    cor = run_sequences(study_estimator(model_path, "ewrc", cfg, threads=threads), eps)
    raw_s, cor_s = score_frames(raw, eps, skip), score_frames(cor, eps, skip)
    cmp = _compare(raw_s, cor_s)
    return {
        "split": split,
        "n_episodes": len(eps),
        "scored": f"every frame from the T-th (T = {skip + 1}) of each episode, vs force_true",
        "skip_frames": skip,
        "ewrc_config": cfg,
        "raw": raw_s,
        "ewrc": cor_s,
        "reduction_pct": cmp["reduction_pct"],
        "max_abs_change_n": cmp["max_abs_change_n"],
        "target_mae_cut_pct": TARGET_CUT_PCT,
        "target_met": cmp["target_met"],
        "seconds": time.perf_counter() - t0,
        "_preds": {"raw": raw, "ewrc": cor},
    }


def tune_frame_rate(
    raw_preds: Sequence[np.ndarray],
    episodes: Sequence[Mapping[str, Any]],
    skip: int,
    alphas: Sequence[float] = ALPHA_GRID,
    horizons: Sequence[int] = HORIZON_GRID,
    delay: int = 4,
) -> dict[str, Any]:
    """Grid over (α, K) of the overall frame MAE of F_c (numpy copy) on these episodes."""
    grid = []
    true = np.concatenate([ep["force_true"][skip:] for ep in episodes])
    raw_mae = float(np.abs(np.concatenate([p[skip:] for p in raw_preds]) - true).mean())
    for k in horizons:
        for a in alphas:
            fc = np.concatenate(
                [
                    ewrc_correct_np(p, ep["ft"], a, delay, k)[0][skip:]
                    for p, ep in zip(raw_preds, episodes)
                ]
            )
            err = np.abs(fc - true)
            grid.append(
                {
                    "alpha": float(a),
                    "horizon": int(k),
                    "weight_sum": float(sum(a ** (delay + j) for j in range(k + 1))),
                    "mae_n": float(err.mean()),
                    "per_axis_mae_n": err.mean(axis=0).tolist(),
                }
            )
    best = min(grid, key=lambda g: g["mae_n"])
    return {"grid": grid, "best": best, "raw_mae_n": raw_mae}


def _residual_design(fp: np.ndarray, past: np.ndarray, delay: int, horizon: int) -> np.ndarray:
    """[N, 3, K + 1]: column j holds the residual formed at frame t − j, r[t] = past[t] − F_p(t − d)."""
    n = fp.shape[0]
    res = np.zeros_like(fp)
    if n > delay:
        res[delay:] = past[delay:] - fp[: n - delay]
    x = np.zeros((n, 3, horizon + 1))
    for j in range(horizon + 1):
        if j < n:
            x[j:, :, j] = res[: n - j]
    return x


def residual_ceiling(
    val_raw: Sequence[np.ndarray],
    val: Sequence[Mapping[str, Any]],
    test_raw: Sequence[np.ndarray],
    test: Sequence[Mapping[str, Any]],
    skip: int,
    delay: int = 4,
    horizon: int = 12,
) -> dict[str, Any]:
    """How much of FFPM's error any Eq. 14-like correction could remove on test.

    Eq. 14 adds Σ_j w_j e(t − d − j) with w_j = α^(d+j). Here the K + 1 weights are free per axis
    and fitted by least squares on **val** (the best linear correction from the same inputs, by
    squared error), then scored on test by MAE. ``measured`` uses the residuals EWRC has (the
    late, filtered, noisy F/T reading minus F_p); ``oracle`` the true force's residual delayed by
    the same d frames (a perfect but still late sensor). Also the correlation of FFPM's error
    with itself d frames earlier, per axis, on test.
    """

    def design(
        raw: Sequence[np.ndarray], eps: Sequence[Mapping[str, Any]], source: str
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xs, ys, fps = [], [], []
        for fp, ep in zip(raw, eps):
            fp = np.asarray(fp, np.float64)
            if source == "measured":
                past = np.asarray(ep["ft"], np.float64)  # the reading that arrives at t: F_r(t − d)
            else:
                past = np.zeros_like(fp)
                past[delay:] = ep["force_true"][: len(fp) - delay]  # the true force d frames ago
            xs.append(_residual_design(fp, past, delay, horizon)[skip:])
            ys.append((ep["force_true"] - fp)[skip:])
            fps.append(fp[skip:])
        return np.concatenate(xs), np.concatenate(ys), np.concatenate(fps)

    out: dict[str, Any] = {"delay": delay, "horizon": horizon}
    for source in ("measured", "oracle"):
        xv, yv, _ = design(val_raw, val, source)
        xt, yt, _ = design(test_raw, test, source)
        weights, cut, dmax = [], [], []
        for a in range(3):
            w, *_ = np.linalg.lstsq(xv[:, a, :], yv[:, a], rcond=None)
            left = yt[:, a] - xt[:, a, :] @ w  # the error after the correction
            weights.append(w.tolist())
            cut.append(100.0 * (1.0 - np.abs(left).mean() / np.abs(yt[:, a]).mean()))
            dmax.append(float(np.abs(left).max() - np.abs(yt[:, a]).max()))
        out[source] = {"weights": weights, "mae_cut_pct": cut, "max_abs_change_n": dmax}
    e = [
        np.asarray(ep["force_true"] - np.asarray(fp, np.float64))[skip:]
        for fp, ep in zip(test_raw, test)
    ]
    now = np.concatenate([x[delay:] for x in e if len(x) > delay])
    then = np.concatenate([x[:-delay] for x in e if len(x) > delay])
    out["autocorr_lag_d"] = [float(np.corrcoef(now[:, a], then[:, a])[0, 1]) for a in range(3)]
    return out


def frame_rate_study(
    data_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    *,
    threads: int = 1,
    alphas: Sequence[float] = ALPHA_GRID,
    horizons: Sequence[int] = HORIZON_GRID,
    say: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Section 1 and 2 of the report on one dataset: (α, K) tuned on val, raw / default / tuned
    EWRC scored on test, and the free-weight residual ceiling. ``_test`` / ``_test_raw`` hold
    the test episodes and raw estimates (for figures; drop them before serialising)."""
    skip = _model_frames(model_path) - 1
    # Tuning on validation (Rust raw pass, numpy grid, Rust check of the chosen point).
    val = _episodes(data_dir, "val")
    raw_est = study_estimator(model_path, "raw", threads=threads)
    val_raw = run_sequences(raw_est, val)
    tuning = tune_frame_rate(val_raw, val, skip, alphas, horizons, DEFAULT_EWRC["delay_frames"])
    best = tuning["best"]
    tuned_cfg = ewrc_config(alpha=best["alpha"], horizon=best["horizon"])
    val_rust = run_sequences(study_estimator(model_path, "ewrc", tuned_cfg, threads=threads), val)
    rep = [
        ewrc_correct_np(p, ep["ft"], best["alpha"], 4, best["horizon"])[0]
        for p, ep in zip(val_raw, val)
    ]
    tuning["replica_max_abs_diff_n"] = float(
        max(np.max(np.abs(a - b)) for a, b in zip(rep, val_rust))
    )
    tuning["val_rust_tuned"] = score_frames(val_rust, val, skip)
    tuning["val_rust_default"] = score_frames(
        run_sequences(study_estimator(model_path, "ewrc", None, threads=threads), val), val, skip
    )
    tuning["val_raw"] = score_frames(val_raw, val, skip)
    val_eps = [
        {k: v for k, v in ep.items() if k != "frames"} for ep in val
    ]  # for the residual ceiling below
    del val, val_rust, rep
    say(f"tuning: α {best['alpha']}, K {best['horizon']}, val MAE {best['mae_n']:.4f} N")

    # Test: default and tuned.
    test = _episodes(data_dir, "test")
    test_raw = run_sequences(raw_est, test)
    frame_default = evaluate_frame_rate(
        data_dir, model_path, "test", None, threads=threads, raw_preds=test_raw, episodes=test
    )
    frame_tuned = evaluate_frame_rate(
        data_dir, model_path, "test", tuned_cfg, threads=threads, raw_preds=test_raw, episodes=test
    )
    say(
        f"test: raw {frame_default['raw']['mae_n']:.4f}, default {frame_default['ewrc']['mae_n']:.4f}, tuned {frame_tuned['ewrc']['mae_n']:.4f} N"
    )

    ceiling = residual_ceiling(
        val_raw, val_eps, test_raw, test, skip, DEFAULT_EWRC["delay_frames"], max(horizons)
    )
    say(
        "residual ceiling (measured, % MAE cut x/y/z): "
        + " / ".join(f"{c:.1f}" for c in ceiling["measured"]["mae_cut_pct"])
    )
    return {
        "skip_frames": skip,
        "tuning": tuning,
        "tuned_config": tuned_cfg,
        "frame_default": frame_default,
        "frame_tuned": frame_tuned,
        "ceiling": ceiling,
        "_test": test,
        "_test_raw": test_raw,
    }


# ----------------------------------------------------------------------------------------------
# Control rate


def env_config_json(speed_mm_s: float) -> str:
    """The full Rust config of ``NutTrack-v0`` at ``speed_mm_s`` (as ``gymnasium.make`` builds it)."""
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
            "what": f"the Rust default (α {DEFAULT_EWRC['alpha']}, K {DEFAULT_EWRC['horizon']}, consistent, β {DEFAULT_EWRC['beta']}): today's obs_mode='ffpm_ewrc'",
        },
    ]


def _replica_mae(raw_rolls: Sequence[Mapping[str, Any]], cfg: Mapping[str, Any]) -> float:
    errs = [
        np.abs(ewrc_predict_np(r["ticked"], r["estimate"], r["measured"], cfg)[1:] - r["true"][1:])
        for r in raw_rolls
    ]
    return float(np.concatenate(errs).mean())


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

    # β tuning: paired raw rollouts on the tuning seeds, numpy copy of the prediction.
    tune_rolls = [rollout(cfg_json[s], raw_est, sd, "true") for s in cfg_json for sd in tune_seeds]
    tune: dict[str, Any] = {}
    for form in ("consistent", "printed"):
        rows = [
            {
                "beta": b,
                "mae_n": _replica_mae(
                    tune_rolls, ewrc_config(**base, beta=b, printed_form=form == "printed")
                ),
            }
            for b in betas
        ]
        tune[form] = {"grid": rows, "best_beta": min(rows, key=lambda r: r["mae_n"])["beta"]}
    tune["hold_mae_n"] = _replica_mae(tune_rolls, ewrc_config(**base, prediction_steps=0))
    say(
        f"control: tuned β consistent {tune['consistent']['best_beta']}, printed {tune['printed']['best_beta']}"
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
        res: dict[str, Any] = {"what": c["what"], "ewrc": c["ewrc"], "correction": c["correction"]}
        for drive, key in (("true", "paired"), ("estimate", "closed")):
            per_speed = {}
            for s in cfg_json:
                rolls = [rollout(cfg_json[s], est, sd, drive) for sd in eval_seeds]
                if c["name"] == "raw" and drive == "true":
                    raw_eval[s] = rolls
                if c["name"] != "raw" and drive == "true":
                    # The paired trajectory is the raw one: the numpy copy must reproduce Rust.
                    for r, rr in zip(rolls, raw_eval[s]):
                        rep = ewrc_predict_np(
                            rr["ticked"], rr["estimate"], rr["measured"], c["ewrc"]
                        )
                        replica_diff = max(
                            replica_diff,
                            float(np.max(np.abs(rep - r["estimate"]))),
                            float(np.max(np.abs(rr["true"] - r["true"]))),
                        )
                errs, ps = zip(*(_control_errors(r["estimate"], r) for r in rolls))
                sc = _control_score(errs, ps)
                sc["steps"] = [int(r["steps"]) for r in rolls]
                sc["terminated"] = int(sum(r["terminated"] for r in rolls))
                sc["ends"] = [r["end"] for r in rolls]
                sc["fz_tracking_mae_n"] = float(
                    np.mean(np.concatenate([np.abs(r["true"][1:, 2] - 2.0) for r in rolls]))
                )
                per_speed[group_label(s)] = sc
                if (
                    key == "paired"
                    and c["name"] in ("raw", "hold", "consistent", "printed-paper")
                    and s == min(cfg_json)
                ):
                    res.setdefault("_trace", rolls[0])
            res[key] = per_speed
        results[c["name"]] = res
        say(f"control: {c['name']} done ({time.perf_counter() - t0:.0f} s)")

    # The β grid on the evaluation seeds (paired, numpy copy, verified above).
    grid: dict[str, Any] = {}
    for s in cfg_json:
        rolls = raw_eval[s]
        grid[group_label(s)] = {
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
        grid[group_label(s)]["hold"] = _replica_mae(rolls, ewrc_config(**base, prediction_steps=0))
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
    base = env.unwrapped
    _, info = env.reset(seed=seed)
    task = base.episode_config["task"]  # type: ignore[attr-defined]
    law = _core.Controller("pid-va", json.dumps(task["controller"]))
    fd, vmax, dt = (
        float(task["desired_force_n"]),
        float(task["max_action_velocity_m_s"]),
        base.control_dt,
    )  # type: ignore[attr-defined]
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
    )  # type: ignore[attr-defined]
    a = np.array(ests)
    if a.shape != mine["estimate"].shape:
        return float("inf")
    return float(np.max(np.abs(a - mine["estimate"])))


# ----------------------------------------------------------------------------------------------
# Figures


def _plot_episode(
    ep: Mapping[str, Any], raw: np.ndarray, cor: np.ndarray, skip: int, out_dir: Path, label: str
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(ep["time_s"])[skip:]
    true = ep["force_true"][skip:]
    raw, cor = raw[skip:], cor[skip:]
    title = f"test episode {ep['episode_id']} ({ep['trajectory']}, {ep['speed_mm_s']:g} mm/s)"
    files = []
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, true[:, j], color="k", lw=1.4, label="measured (true) force")
        ax.plot(t, raw[:, j], color="tab:blue", lw=0.9, label="FFPM (raw)")
        ax.plot(t, cor[:, j], color="tab:red", lw=0.9, label=f"EWRC corrected ({label})")
        ax.set_ylabel(f"F{AXES[j]} (N)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[0].set_title(f"Fig. 6 style: forces, {title}")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = out_dir / "fig6_forces.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p.name)

    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for j, ax in enumerate(axes):
        er, ec = raw[:, j] - true[:, j], cor[:, j] - true[:, j]
        ax.plot(
            t, er, color="tab:blue", lw=0.9, label=f"FFPM error (MAE {np.abs(er).mean():.3f} N)"
        )
        ax.plot(t, ec, color="tab:red", lw=0.9, label=f"EWRC error (MAE {np.abs(ec).mean():.3f} N)")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel(f"error {AXES[j]} (N)")
        ax.legend(loc="upper right", fontsize=8, ncol=2)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Fig. 7 style: estimate − true, {title}")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = out_dir / "fig7_errors.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p.name)
    return files


def _plot_control(control: Mapping[str, Any], out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfgs = control["configs"]
    traces = {
        k: cfgs[k]["_trace"]
        for k in ("raw", "hold", "consistent", "printed-paper")
        if "_trace" in cfgs.get(k, {})
    }
    if "raw" not in traces:
        return []
    dt = 0.005
    r0 = traces["raw"]
    n = len(r0["true"])
    # 0.4 s around the largest change of the true Fz between two control steps.
    centre = int(np.argmax(np.abs(np.diff(r0["true"][:, 2])))) + 1
    a, b = max(1, centre - 40), min(n, centre + 40)
    t = np.arange(n)[a:b] * dt
    colors = {
        "raw": "tab:blue",
        "hold": "tab:green",
        "consistent": "tab:red",
        "printed-paper": "tab:purple",
    }
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for j, ax in zip((0, 2), axes[:2]):
        ax.plot(t, r0["true"][a:b, j], color="k", lw=1.4, label="true")
        for k, r in traces.items():
            ax.step(
                t,
                r["estimate"][a:b, j],
                where="post",
                color=colors[k],
                lw=0.9,
                label=cfgs[k]["what"] if k != "raw" else "raw FFPM",
            )
        ax.set_ylabel(f"F{AXES[j]} (N)")
    for k, r in traces.items():
        axes[2].step(
            t,
            np.abs(r["estimate"][a:b, 2] - r["true"][a:b, 2]),
            where="post",
            color=colors[k],
            lw=0.9,
        )
    axes[2].set_ylabel("|error z| (N)")
    for ax in axes:
        for i in np.flatnonzero(r0["ticked"][a:b]):
            ax.axvline(t[i], color="0.85", lw=0.5, zorder=0)
        ax.grid(alpha=0.2)
    axes[0].legend(loc="best", fontsize=7)
    speed = min(control["speeds_mm_s"])
    axes[0].set_title(
        f"control rate (200 Hz; grey lines: camera frames), {speed:g} mm/s, seed {control['eval_seeds'][0]}, paired drive,\n"
        "0.4 s around the largest step change of the true Fz"
    )
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    p = out_dir / "control_rate.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p.name]


# ----------------------------------------------------------------------------------------------
# Report


def machine_description() -> str:
    m = machine_info()
    return f"{m.cpu}, {m.logical_cores} logical cores, {m.platform}"


def build_report(
    data_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    seed: int = 0,
    n_seeds: int = 3,
    speeds: Sequence[float] = (20.0, 150.0),
    threads: int = 1,
    alphas: Sequence[float] = ALPHA_GRID,
    horizons: Sequence[int] = HORIZON_GRID,
    plot_episode: int | None = None,
    control: bool = True,
    command: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Runs everything and writes ``out`` (markdown) and ``<out stem>/*.png``; returns the results."""
    t_start = time.perf_counter()
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    out = Path(out)
    fig_dir = out.parent / out.stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    header = {
        "command": command or command_line(),
        "seed": seed,
        "data": str(data_dir),
        "manifest_sha256": manifest_sha256(data_dir),
        "model": str(model_path),
        "model_sha256": sha256_file(model_path),
        "machine": machine_description(),
        "date": utc_now().isoformat(timespec="seconds"),
        "loadavg_start": list(os.getloadavg()),
        "threads": threads,
    }
    study = frame_rate_study(
        data_dir, model_path, threads=threads, alphas=alphas, horizons=horizons, say=say
    )
    skip, test, test_raw = study["skip_frames"], study.pop("_test"), study.pop("_test_raw")
    tuning, tuned_cfg, frame_tuned = study["tuning"], study["tuned_config"], study["frame_tuned"]
    frame_default, ceiling = study["frame_default"], study["ceiling"]

    # Figures over one test episode.
    if plot_episode is None:
        pick = next(
            (
                i
                for i, ep in enumerate(test)
                if ep["speed_mm_s"] == 50.0 and ep["trajectory"] == "line"
            ),
            0,
        )
    else:
        ids = [ep["episode_id"] for ep in test]
        if plot_episode not in ids:
            raise ValueError(f"episode {plot_episode} is not in the test split ({ids})")
        pick = ids.index(plot_episode)
    figures = _plot_episode(
        test[pick],
        test_raw[pick],
        frame_tuned["_preds"]["ewrc"][pick],
        skip,
        fig_dir,
        f"α {tuned_cfg['alpha']:g}, K {tuned_cfg['horizon']}",
    )
    plotted = {
        "episode_id": test[pick]["episode_id"],
        "raw": _score(np.abs(test_raw[pick][skip:] - test[pick]["force_true"][skip:])),
        "ewrc": _score(
            np.abs(frame_tuned["_preds"]["ewrc"][pick][skip:] - test[pick]["force_true"][skip:])
        ),
    }
    del test, test_raw

    ctrl = None
    if control:
        ctrl = control_rate_eval(
            model_path,
            tuned_cfg["alpha"],
            tuned_cfg["horizon"],
            speeds=speeds,
            seed=seed,
            n_seeds=n_seeds,
            threads=threads,
            log=say,
        )
        figures += _plot_control(ctrl, fig_dir)
    result = {
        "header": header,
        "tuning": tuning,
        "tuned_config": tuned_cfg,
        "frame_default": frame_default,
        "frame_tuned": frame_tuned,
        "ceiling": ceiling,
        "control": ctrl,
        "figures": [f"{fig_dir.name}/{f}" for f in figures],
        "plotted_episode": plotted,
        "wall_s": time.perf_counter() - t_start,
    }
    out.write_text(format_report(result))
    out.with_suffix(".json").write_text(
        json.dumps(summary(result), indent=1, allow_nan=False) + "\n"
    )
    say(f"wrote {out} and {out.with_suffix('.json').name} ({result['wall_s']:.0f} s)")
    return result


def summary(r: Mapping[str, Any]) -> dict[str, Any]:
    """The frame-rate results that ``report ffpm`` embeds (written beside the markdown as JSON)."""
    fd, ft = r["frame_default"], r["frame_tuned"]

    def scores(s: Mapping[str, Any]) -> dict[str, Any]:
        return {k: s[k] for k in ("mae_n", "per_axis_mae_n", "per_axis_max_abs_n", "n_frames")}

    return {
        "header": r["header"],
        "paper_mae_n": PAPER_MAE,
        "raw": scores(fd["raw"]),
        "default": {
            "config": fd["ewrc_config"],
            **scores(fd["ewrc"]),
            "reduction_pct": fd["reduction_pct"],
            "max_abs_change_n": fd["max_abs_change_n"],
            "target_met": fd["target_met"],
        },
        "tuned": {
            "config": ft["ewrc_config"],
            **scores(ft["ewrc"]),
            "reduction_pct": ft["reduction_pct"],
            "max_abs_change_n": ft["max_abs_change_n"],
            "target_met": ft["target_met"],
        },
        "target_mae_cut_pct": TARGET_CUT_PCT,
        "ceiling": r.get("ceiling"),
        "figures": r["figures"],
    }


def _f(x: float, nd: int = 3) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{x:+.1f} %"


def format_report(r: Mapping[str, Any]) -> str:
    h = r["header"]
    fd, ft, tun, tc = r["frame_default"], r["frame_tuned"], r["tuning"], r["tuned_config"]
    L: list[str] = []
    w = L.append
    w("# EWRC: frame-rate correction (Eq. 14) and control-rate prediction (Eq. 16–21)\n")
    w("Generated by `tactile_gym.ffpm.ewrc_eval`; every number below comes from this run.\n")
    w(f"- Command: `{h['command']}`")
    w(
        f"- Seed: {h['seed']} (control-rate evaluation seeds seed + i, β-tuning seeds seed + 100 + i)"
    )
    w(f"- Data: `{h['data']}` (manifest sha256 `{h['manifest_sha256'][:16]}…`)")
    w(
        f"- Model: `{h['model']}` (sha256 `{h['model_sha256'][:16]}…`), Rust `FfpmEstimator`, streaming, {h['threads']} ONNX Runtime thread"
    )
    w(
        f"- Machine: {h['machine']}; load average at start {', '.join(f'{x:.2f}' for x in h['loadavg_start'])}"
    )
    w(f"- Date (UTC): {h['date']}; wall time {r['wall_s']:.0f} s\n")

    w("## 1. Frame rate (Eq. 14), test split\n")
    w(
        f"{fd['n_episodes']} test episodes, {fd['raw']['n_frames']} frames scored ({fd['scored']}). "
        "Inputs per frame: the frame and the F/T force that arrives with it (`ft_measured[:, :3]`, "
        "80 ms late, low-passed, noisy). MAE and max |error| vs `force_true`, N.\n"
    )
    w("| estimate | MAE x | MAE y | MAE z | MAE all | max x | max y | max z |")
    w("|---|---|---|---|---|---|---|---|")
    w(
        "| paper FFPM (real bench) | "
        + " | ".join(f"{v:.2f}" for v in PAPER_MAE["ffpm"])
        + " | – | – | – | – |"
    )
    w(
        "| paper FFPM + EWRC | "
        + " | ".join(f"{v:.2f}" for v in PAPER_MAE["ewrc"])
        + " | – | – | – | – |"
    )

    def row(name: str, s: Mapping[str, Any]) -> str:
        return (
            f"| {name} | "
            + " | ".join(_f(v) for v in s["per_axis_mae_n"])
            + f" | {_f(s['mae_n'])} | "
            + " | ".join(_f(v, 2) for v in s["per_axis_max_abs_n"])
            + " |"
        )

    dc, tcfg = fd["ewrc_config"], ft["ewrc_config"]
    w(row("FFPM raw (Rust)", fd["raw"]))
    w(row(f"EWRC default (α {dc['alpha']:g}, K {dc['horizon']})", fd["ewrc"]))
    w(row(f"EWRC tuned on val (α {tcfg['alpha']:g}, K {tcfg['horizon']})", ft["ewrc"]))
    w("")
    w(
        "Change vs raw (MAE: negative is better; max: positive means EWRC raised the largest error):\n"
    )
    w("| EWRC | MAE x | MAE y | MAE z | MAE all | Δmax x (N) | Δmax y | Δmax z | target met? |")
    w("|---|---|---|---|---|---|---|---|---|")
    for name, res in (("default", fd), ("tuned", ft)):
        red = res["reduction_pct"]
        w(
            f"| {name} | "
            + " | ".join(_pct(-v) for v in red["per_axis"])
            + f" | {_pct(-red['overall'])} | "
            + " | ".join(f"{v:+.2f}" for v in res["max_abs_change_n"])
            + f" | {'yes' if res['target_met'] else 'no'} |"
        )
    w("")
    for name, res in (("default", fd), ("tuned", ft)):
        red = res["reduction_pct"]["per_axis"]
        cut_ok = [AXES[j] for j in range(3) if red[j] >= TARGET_CUT_PCT]
        cut_no = [AXES[j] for j in range(3) if red[j] < TARGET_CUT_PCT]
        raised = [AXES[j] for j in range(3) if res["max_abs_change_n"][j] > 0]
        w(
            f"- Target (MAE cut ≥ {TARGET_CUT_PCT:g} % on every axis, max error not raised), {name} EWRC: "
            f"**{'met' if res['target_met'] else 'missed'}**. Cut ≥ {TARGET_CUT_PCT:g} % on: {', '.join(cut_ok) or 'no axis'}; "
            f"below on: {', '.join(cut_no) or 'no axis'}; max error raised on: {', '.join(raised) or 'no axis'}."
        )
    w("")
    w("Per sliding speed (MAE per axis x / y / z, N; max |error| on z):\n")
    w(
        "| speed (mm/s) | frames | raw MAE | default EWRC MAE | tuned EWRC MAE | raw max z | tuned max z |"
    )
    w("|---|---|---|---|---|---|---|")
    for k, s in fd["raw"]["per_speed"].items():
        d_, t_ = fd["ewrc"]["per_speed"][k], ft["ewrc"]["per_speed"][k]
        w(
            f"| {k} | {s['n_frames']} | "
            + " / ".join(_f(v) for v in s["per_axis_mae_n"])
            + " | "
            + " / ".join(_f(v) for v in d_["per_axis_mae_n"])
            + " | "
            + " / ".join(_f(v) for v in t_["per_axis_mae_n"])
            + f" | {_f(s['per_axis_max_abs_n'][2], 2)} | {_f(t_['per_axis_max_abs_n'][2], 2)} |"
        )
    w("")

    c = r.get("ceiling")
    if c:
        w("### How much of the FFPM error delayed residuals can remove at all\n")
        w(
            f"Eq. 14 adds Σ_j α^(d+j) e(t − d − j). Here the {c['horizon'] + 1} weights (j = 0 … {c['horizon']}, d = {c['delay']}) "
            "are free per axis, fitted by least squares on **val** and scored on test: the best linear correction from the "
            "same residuals (by squared error; a guide, not a strict bound on MAE). `measured`: the residuals EWRC gets (late, "
            "filtered, noisy F/T minus F_p); `oracle`: a perfect sensor with the same delay. Change vs raw FFPM on test "
            "(MAE: negative is better).\n"
        )
        w("| residuals | MAE x | MAE y | MAE z | Δmax x (N) | Δmax y | Δmax z |")
        w("|---|---|---|---|---|---|---|")
        for name in ("measured", "oracle"):
            v = c[name]
            w(
                f"| {name} | "
                + " | ".join(_pct(-x) for x in v["mae_cut_pct"])
                + " | "
                + " | ".join(f"{x:+.2f}" for x in v["max_abs_change_n"])
                + " |"
            )
        w("")
        short = [AXES[j] for j in range(3) if c["measured"]["mae_cut_pct"][j] < TARGET_CUT_PCT]
        best_axis = int(np.argmax(c["measured"]["mae_cut_pct"]))
        w(
            "Correlation of the FFPM error with itself d frames earlier (test), x / y / z: "
            + " / ".join(f"{x:.2f}" for x in c["autocorr_lag_d"])
            + ". "
            + (
                f"On {', '.join(short)} even the free-weight fit stays below the {TARGET_CUT_PCT:g} % target: the error there is "
                "barely predictable from residuals that are d frames old (it is fast next to the sensor's delay), so no "
                "Eq. 14 weighting is likely to meet it with this model. The largest cut the fit finds is on "
                f"{AXES[best_axis]} ({c['measured']['mae_cut_pct'][best_axis]:.1f} %; that axis's lag-d error correlation "
                f"{c['autocorr_lag_d'][best_axis]:.2f}). Where the error does persist (a sensor whose skin differs from "
                "the training sensor's), EWRC removes much more: `tactile-gym ewrc-shift` measures that.\n"
                if short
                else f"The free-weight fit reaches the {TARGET_CUT_PCT:g} % cut on every axis.\n"
            )
        )

    w("## 2. Tuning α and K on the validation split\n")
    b = tun["best"]
    w(
        f"Grid: α ∈ {{{', '.join(f'{a:g}' for a in sorted({g['alpha'] for g in tun['grid']}))}}} × "
        f"K ∈ {{{', '.join(str(k) for k in sorted({g['horizon'] for g in tun['grid']}))}}}, delay d = 4, "
        "criterion: overall frame MAE of F_c on val (numpy copy of `ffpm::ewrc` on the Rust raw outputs; "
        f"the copy matches the Rust EWRC on the chosen point to {tun['replica_max_abs_diff_n']:.1e} N).\n"
    )
    w(
        f"- Val raw FFPM MAE {_f(tun['val_raw']['mae_n'], 4)} N; default EWRC {_f(tun['val_rust_default']['mae_n'], 4)} N; "
        f"best **α = {b['alpha']:g}, K = {b['horizon']}** (Σα^k = {b['weight_sum']:.3f}): {_f(tun['val_rust_tuned']['mae_n'], 4)} N (Rust)."
    )
    by_k: dict[int, dict[str, Any]] = {}
    for g in tun["grid"]:
        if g["horizon"] not in by_k or g["mae_n"] < by_k[g["horizon"]]["mae_n"]:
            by_k[g["horizon"]] = g
    w("")
    w("Best α for each K (val MAE, N; per axis x / y / z):\n")
    w("| K | best α | Σ_{k=d}^{d+K} α^k | val MAE | per axis |")
    w("|---|---|---|---|---|")
    for k in sorted(by_k):
        g = by_k[k]
        w(
            f"| {k} | {g['alpha']:g} | {g['weight_sum']:.3f} | {g['mae_n']:.4f} | "
            + " / ".join(f"{v:.4f}" for v in g["per_axis_mae_n"])
            + " |"
        )
    w("")
    k_def = [g for g in tun["grid"] if g["horizon"] == DEFAULT_EWRC["horizon"]]
    if k_def:
        w(
            f"α at the default K = {DEFAULT_EWRC['horizon']} (val MAE, N): "
            + ", ".join(f"{g['alpha']:g}: {g['mae_n']:.4f}" for g in k_def)
            + "\n"
        )
    w(
        f"The chosen point weights the residuals by Σα^k = {b['weight_sum']:.3f} (the default: "
        f"{sum(DEFAULT_EWRC['alpha'] ** (4 + j) for j in range(DEFAULT_EWRC['horizon'] + 1)):.3f}): "
        + (
            "validation prefers removing only part of the delayed residual, i.e. the FFPM error four frames ago "
            "predicts only part of today's error.\n"
            if b["weight_sum"] < 0.9
            else "close to a full bias correction.\n"
        )
    )
    same = b["alpha"] == DEFAULT_EWRC["alpha"] and b["horizon"] == DEFAULT_EWRC["horizon"]
    gain_test = fd["ewrc"]["mae_n"] - ft["ewrc"]["mae_n"]
    if same:
        w("**Recommendation:** keep the Rust defaults; validation picks them.\n")
    elif gain_test > 0:
        w(
            f"**Recommendation:** set the Rust `EwrcConfig` default to α = {b['alpha']:g}, K = {b['horizon']} "
            f"(test MAE {_f(fd['ewrc']['mae_n'], 4)} → {_f(ft['ewrc']['mae_n'], 4)} N, chosen on val only).\n"
        )
    else:
        w(
            f"**Recommendation:** keep the defaults: the val-tuned α = {b['alpha']:g}, K = {b['horizon']} does not "
            f"improve test MAE ({_f(fd['ewrc']['mae_n'], 4)} → {_f(ft['ewrc']['mae_n'], 4)} N).\n"
        )
    w(
        f'The val-tuned settings in an env: `gymnasium.make(..., obs_mode="ffpm_ewrc", ewrc={{"alpha": {b["alpha"]:g}, '
        f'"horizon": {b["horizon"]}}})` (the vector env takes the same `ewrc=`).\n'
    )

    c = r.get("control")
    if c:
        w("## 3. Control rate (Eq. 16–21): the P-step prediction between frames\n")
        spd = [group_label(s) for s in c["speeds_mm_s"]]
        w(
            f"`NutTrack-v0` line track, PID-VA, 200 Hz control / 50 Hz camera, speeds {', '.join(spd)} mm/s, "
            f"evaluation seeds {c['eval_seeds']} (β tuned on seeds {c['tune_seeds']}), α = {c['alpha']:g}, K = {c['horizon']} "
            "for every EWRC row except `rust-default`. MAE of the estimate vs the true force over every control step "
            "after the reset, all axes pooled and per axis, N. `paired`: PID-VA reads the true force, so all estimators see "
            "the same trajectory; `closed`: PID-VA reads the estimate.\n"
        )
        w(
            f"Checks: the numpy copy of the prediction reproduces every paired Rust rollout to {c['replica_max_abs_diff_n']:.1e} N; "
            f"`gymnasium.make(obs_mode='ffpm_ewrc')` and `_core.Env` + default `FfpmEstimator` give the same estimates to "
            f"{c['gym_equivalence_max_abs_diff_n']:.1e} N.\n"
        )
        w(
            "| config | what | "
            + " | ".join(f"paired {s}: all (x / y / z)" for s in spd)
            + " | paired, per tick p = 0/1/2/3 (all speeds) |"
        )
        w("|---|---|" + "---|" * len(spd) + "---|")
        for name, res in c["configs"].items():
            cells = []
            for s in spd:
                sc = res["paired"][s]
                cells.append(
                    f"**{sc['mae_n']:.4f}** ({' / '.join(f'{v:.3f}' for v in sc['per_axis_mae_n'])})"
                )
            # per-tick pooled over speeds, weighted by steps
            ticks = []
            for p in range(4):
                num = sum(
                    res["paired"][s]["per_tick_mae_n"][p] * res["paired"][s]["per_tick_n"][p]
                    for s in spd
                )
                den = sum(res["paired"][s]["per_tick_n"][p] for s in spd)
                ticks.append(num / den if den else float("nan"))
            w(
                f"| {name} | {res['what']} | "
                + " | ".join(cells)
                + " | "
                + " / ".join(f"{v:.4f}" for v in ticks)
                + " |"
            )
        w("")
        w(
            "p = control ticks since the newest frame (p = 0: the step the frame arrived; every form returns F_c there). "
            "Printed form at β = 0 is F_c − S = F_p for p ≥ 1, i.e. the raw FFPM between frames.\n"
        )
        w(
            "Closed loop (PID-VA on the estimate): MAE, episodes ended early (of "
            f"{len(c['eval_seeds'])}; S = true Fz above the safety limit, C = contact lost > 0.5 s), control steps run per seed "
            "(the paired runs, which all reach the track end unless marked, ran "
            + ", ".join(
                f"{max(c['configs']['raw']['paired'][s]['steps'])} steps at {s} mm/s" for s in spd
            )
            + "), "
            "and the true-Fz tracking MAE |Fz − 2 N|, N:\n"
        )
        w(
            "| config | "
            + " | ".join(f"closed {s}: MAE all / ended early / steps / Fz tracking" for s in spd)
            + " |"
        )
        w("|---|" + "---|" * len(spd))
        for name, res in c["configs"].items():
            cells = []
            for s in spd:
                sc = res["closed"][s]
                ends = "".join({"safety": "S", "contact loss": "C"}.get(e, "") for e in sc["ends"])
                cells.append(
                    f"{sc['mae_n']:.4f} / {sc['terminated']}{f' ({ends})' if ends else ''} / {','.join(str(x) for x in sc['steps'])} / {sc['fz_tracking_mae_n']:.3f}"
                )
            w(f"| {name} | " + " | ".join(cells) + " |")
        w("")
        w("β grid on the evaluation seeds (paired, numpy copy verified above; overall MAE, N):\n")
        betas = [g["beta"] for g in c["beta_grid_eval"][spd[0]]["consistent"]]
        w("| speed | form | " + " | ".join(f"β {x:g}" for x in betas) + " | hold (β→1) | raw |")
        w("|---|---|" + "---|" * (len(betas) + 2))
        for s in spd:
            g = c["beta_grid_eval"][s]
            for form in ("consistent", "printed"):
                w(
                    f"| {s} | {form} | "
                    + " | ".join(f"{x['mae_n']:.4f}" for x in g[form])
                    + f" | {g['hold']:.4f} | {g['raw']:.4f} |"
                )
        w("")
        tu = c["tuning"]
        w(
            f"Tuning seeds (paired, all speeds pooled): best consistent β = {tu['consistent']['best_beta']:g} "
            f"({min(x['mae_n'] for x in tu['consistent']['grid']):.4f} N), best printed β = {tu['printed']['best_beta']:g} "
            f"({min(x['mae_n'] for x in tu['printed']['grid']):.4f} N), hold {tu['hold_mae_n']:.4f} N.\n"
        )

        # Verdict from the paired numbers, per speed and pooled over all paired steps.
        def verdict(mae: Mapping[str, float]) -> str:
            hold = mae["hold"]
            parts = [f"{k} {mae[k]:.4f}" for k in sorted(mae, key=mae.get)]  # type: ignore[arg-type]
            rel = [
                f"consistent vs hold {100 * (mae['consistent'] / hold - 1):+.1f} %",
                f"printed (β = 1 − α) vs hold {100 * (mae['printed-paper'] / hold - 1):+.1f} %",
                f"printed (tuned β) vs hold {100 * (mae['printed-tuned'] / hold - 1):+.1f} %",
                f"hold vs raw {100 * (hold / mae['raw'] - 1):+.1f} %",
            ]
            return "ranking " + ", ".join(parts) + "; " + "; ".join(rel)

        w("**Which form reduces the error (paired drive, MAE in N):**\n")
        for s in spd:
            w(
                f"- {s} mm/s: "
                + verdict({k: v["paired"][s]["mae_n"] for k, v in c["configs"].items()})
                + "."
            )
        pooled = {}
        for name, res in c["configs"].items():
            num = sum(res["paired"][s]["mae_n"] * res["paired"][s]["n_steps"] for s in spd)
            pooled[name] = num / sum(res["paired"][s]["n_steps"] for s in spd)
        w("- all paired steps pooled (the slow runs have most steps): " + verdict(pooled) + ".\n")
    w("## Figures\n")
    pe = r["plotted_episode"]
    w(
        f"Test episode {pe['episode_id']}: raw MAE x/y/z "
        + " / ".join(f"{v:.3f}" for v in pe["raw"]["per_axis_mae_n"])
        + " N, tuned EWRC "
        + " / ".join(f"{v:.3f}" for v in pe["ewrc"]["per_axis_mae_n"])
        + " N.\n"
    )
    for f in r["figures"]:
        w(f"![{Path(f).stem}]({f})\n")
    w("## Method notes\n")
    w(
        "- EWRC as implemented in `rust/ffpm/src/ewrc.rs`: S(t) = Σ_{k=d}^{d+K} α^k e(t − k), F_c = F_p + S, e the raw "
        "FFPM residual against the F/T reading, d = 4 frames; consistent prediction F_c + (1 − β^p) S, printed "
        "F_c − Σ_{i=0}^{p} β^i S, p = 0 returns F_c in both."
    )
    w(
        "- The F/T reference is itself 80 ms late, 100 Hz low-passed and noisy; the residual e(t − 4) = F_r(t − 4) − F_p(t − 4) "
        "measures the FFPM's error four frames ago, so EWRC helps where that error persists (bias, slow drift) and adds "
        "noise where it does not."
    )
    w(
        "- Frame-rate numbers score the estimate after each frame (p = 0); control-rate numbers score every 200 Hz step."
    )
    return "\n".join(L) + "\n"


# ----------------------------------------------------------------------------------------------
# CLI


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        required=True,
        type=Path,
        help="dataset folder (val split: tuning, test split: scores)",
    )
    p.add_argument(
        "--model",
        required=True,
        type=Path,
        help="full model NAME.onnx (NAME.encoder/head.onnx beside it)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("docs/results/ewrc.md"),
        help="report (figures go to <stem>/)",
    )
    p.add_argument("--seed", type=int, default=0, help="base seed of the control-rate rollouts")
    p.add_argument("--seeds", type=int, default=3, help="rollout seeds per speed (default 3)")
    p.add_argument(
        "--speeds",
        type=_floats,
        default=[20.0, 150.0],
        help="control-rate speeds, mm/s (default 20,150)",
    )
    p.add_argument(
        "--alphas", type=_floats, default=list(ALPHA_GRID), help="α grid (comma separated)"
    )
    p.add_argument(
        "--horizons", type=_ints, default=list(HORIZON_GRID), help="K grid (comma separated)"
    )
    p.add_argument(
        "--threads", type=int, default=1, help="ONNX Runtime intra-op threads (default 1)"
    )
    p.add_argument(
        "--plot-episode",
        type=int,
        default=None,
        help="test episode of Fig. 6/7 (default: first 50 mm/s line)",
    )
    p.add_argument("--no-control", action="store_true", help="skip the control-rate rollouts")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def add_parser(
    subparsers: argparse._SubParsersAction, name: str = "ewrc-eval"
) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``ewrc-eval`` (or ``name``) to ``subparsers``; imports no torch."""
    p = subparsers.add_parser(
        name,
        help="evaluate EWRC (Eq. 14, 16–21) on the Rust FFPM path; writes docs/results/ewrc.md",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_arguments(p)
    return p


def add_report_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``ewrc`` to a ``report`` group's sub-parsers (``tactile-gym report ewrc``)."""
    return add_parser(subparsers, "ewrc")


def run(args: argparse.Namespace) -> int:
    build_report(
        args.data,
        args.model,
        args.out,
        seed=args.seed,
        n_seeds=args.seeds,
        speeds=args.speeds,
        threads=args.threads,
        alphas=args.alphas,
        horizons=args.horizons,
        plot_episode=args.plot_episode,
        control=not args.no_control,
        command=getattr(args, "command_line", None) or shlex.join(sys.argv),
        progress=not args.quiet,
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.ewrc_eval --data DIR --model PATH --out docs/results/ewrc.md``."""
    from tactile_gym.cli import module_main

    return module_main("tactile_gym.ffpm.ewrc_eval", _add_arguments, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
