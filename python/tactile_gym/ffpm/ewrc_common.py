"""What every part of the EWRC study shares: the settings grids, the Rust estimator for one
env, and the numpy copy of EWRC the grids are scored with (checked against Rust)."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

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
