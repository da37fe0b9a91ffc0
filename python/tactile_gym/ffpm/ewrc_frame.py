"""The frame-rate part of the EWRC study (Eq. 14): per-frame scores of raw FFPM and EWRC on a
split, α × K tuning on val, and the least-squares ceiling of delayed-residual corrections."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .dataset import load_dataset
from .ewrc_common import (
    ALPHA_GRID,
    DEFAULT_EWRC,
    HORIZON_GRID,
    TARGET_CUT_PCT,
    ewrc_config,
    ewrc_correct,
    study_estimator,
)
from .metrics import group_label

# ----------------------------------------------------------------------------------------------
# Frame rate


def load_episodes(data_dir: str | os.PathLike[str], split: str) -> list[dict[str, Any]]:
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
    for p, ep in zip(preds, episodes, strict=True):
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
        for r, c in zip(raw["per_axis_mae_n"], cor["per_axis_mae_n"], strict=True)
    ]
    dmax = [
        c - r for r, c in zip(raw["per_axis_max_abs_n"], cor["per_axis_max_abs_n"], strict=True)
    ]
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
    eps = list(episodes) if episodes is not None else load_episodes(data_dir, split)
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
    """Grid over (α, K) of the overall frame MAE of F_c (offline Rust EWRC) on these
    episodes."""
    grid = []
    true = np.concatenate([ep["force_true"][skip:] for ep in episodes])
    raw_mae = float(np.abs(np.concatenate([p[skip:] for p in raw_preds]) - true).mean())
    for k in horizons:
        for a in alphas:
            cfg = ewrc_config(alpha=a, delay_frames=delay, horizon=k)
            fc = np.concatenate(
                [
                    ewrc_correct(p, ep["ft"], cfg)[0][skip:]
                    for p, ep in zip(raw_preds, episodes, strict=True)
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
    """[N, 3, K + 1]: column j holds the residual formed at frame t − j, r[t] = past[t] − F_p(t −
    d)."""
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
        for fp, ep in zip(raw, eps, strict=True):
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
        for fp, ep in zip(test_raw, test, strict=True)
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
    # Tuning on validation (Rust raw pass, offline Rust EWRC grid, streaming check of the pick).
    val = load_episodes(data_dir, "val")
    raw_est = study_estimator(model_path, "raw", threads=threads)
    val_raw = run_sequences(raw_est, val)
    tuning = tune_frame_rate(val_raw, val, skip, alphas, horizons, DEFAULT_EWRC["delay_frames"])
    best = tuning["best"]
    tuned_cfg = ewrc_config(alpha=best["alpha"], horizon=best["horizon"])
    val_rust = run_sequences(study_estimator(model_path, "ewrc", tuned_cfg, threads=threads), val)
    rep = [ewrc_correct(p, ep["ft"], tuned_cfg)[0] for p, ep in zip(val_raw, val, strict=True)]
    tuning["replica_max_abs_diff_n"] = float(
        max(np.max(np.abs(a - b)) for a, b in zip(rep, val_rust, strict=True))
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
    test = load_episodes(data_dir, "test")
    test_raw = run_sequences(raw_est, test)
    frame_default = evaluate_frame_rate(
        data_dir, model_path, "test", None, threads=threads, raw_preds=test_raw, episodes=test
    )
    frame_tuned = evaluate_frame_rate(
        data_dir, model_path, "test", tuned_cfg, threads=threads, raw_preds=test_raw, episodes=test
    )
    say(
        f"test: raw {frame_default['raw']['mae_n']:.4f}, default "
        f"{frame_default['ewrc']['mae_n']:.4f}, tuned {frame_tuned['ewrc']['mae_n']:.4f} N"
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
