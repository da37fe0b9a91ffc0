"""What every part of the EWRC study shares: the settings grids, the Rust estimator for one
env, and the Rust EWRC run offline over recorded series (``_core.ewrc_correct`` at frame rate,
``_core.ewrc_observe`` at control rate), which scores the grids from one model pass."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from tactile_gym import _core
from tactile_gym.config import default_ewrc
from tactile_gym.errors import config_error

AXES = ("x", "y", "z")


#: ``ffpm::EwrcConfig::default()`` (rust/ffpm/src/ewrc.rs), read from the bindings.
DEFAULT_EWRC: dict[str, Any] = default_ewrc()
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
# The Rust estimator and the Rust EWRC over recorded series


def ewrc_config(**overrides: Any) -> dict[str, Any]:
    """A full EwrcConfig dict: the Rust defaults with ``overrides``."""
    unknown = set(overrides) - set(DEFAULT_EWRC)
    if unknown:
        raise config_error("ewrc", f"unknown EWRC fields {sorted(unknown)}")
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


def _rows3(x: Any) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)


def ewrc_correct(
    fp: np.ndarray, fr_arrived: np.ndarray, cfg: Mapping[str, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The Rust EWRC (Eq. 14) over one episode at frame rate: ``(F_c, S)``, both [N, 3].

    ``fp[t]`` is F_p(t), ``fr_arrived[t]`` the reading that arrives at frame t, F_r(t − d);
    ``cfg``: a full or partial EwrcConfig (None: the Rust defaults)."""
    config_json = None if cfg is None else json.dumps(dict(cfg))
    fc, s = _core.ewrc_correct(_rows3(fp), _rows3(fr_arrived), config_json)
    return np.asarray(fc), np.asarray(s)


def ewrc_observe(
    ticked: np.ndarray, fp_held: np.ndarray, fr_arrived: np.ndarray, cfg: Mapping[str, Any]
) -> np.ndarray:
    """The Rust ``ForceObserver`` with EWRC at control rate, replayed on a raw-mode rollout.

    ``ticked[i]``: the camera ticked at control row i (row 0, the reset, must tick);
    ``fp_held[i]``: the raw estimate after row i (F_p of the newest frame); ``fr_arrived[i]``:
    the F/T force handed over at row i. Returns the EWRC estimate after every row."""
    return np.asarray(
        _core.ewrc_observe(
            np.ascontiguousarray(ticked, dtype=bool),
            _rows3(fp_held),
            _rows3(fr_arrived),
            json.dumps(dict(cfg)),
        )
    )
