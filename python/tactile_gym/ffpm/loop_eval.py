"""Closed-loop accuracy of the force model (``tactile-gym ffpm-loop``): how well the shipped FFPM,
and FFPM + EWRC, estimate the contact force while controllers other than the recorder's drive.

Each controller of :mod:`tactile_gym.ffpm.loop_controllers` runs on the TRUE force (a policy on
its own observation) for a few episodes at each speed; the camera renders every frame, and the
estimates are computed alongside from that one run, exactly as the env computes them:

- **FFPM** F_p: the Rust streaming estimator (``_core.FfpmEstimator``, correction ``raw``)
  through ``run_sequence`` over the episode's frames and the F/T readings arriving with them
  (the env's estimator, reset first, fed frame by frame), held between frames;
- **FFPM + EWRC**: the Rust observer replayed over the raw estimates, the control-rate ticks and
  the F/T readings (``_core.ewrc_observe``, the env's ``ffpm_ewrc`` path; default EWRC unless
  ``--ewrc`` gives settings).

Both are checked against the env's own estimate where the controller observes ``ffpm`` /
``ffpm_ewrc`` (``replica_max_abs_diff_n``). Scored on every control row after the reset: MAE
per axis; the bias of the F_z estimate (mean of estimate − true) out of contact (true
F_z < 0.05 N) and at light load (0.05 ≤ F_z < 1 N) with the mean estimate there; the F_z MAE
above 5 N. Targets (issue 17): MAE ≤ 0.15 N per axis, |F_z| estimate out of contact < 0.1 N.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import record_drivers as rd
from .ewrc_common import ewrc_config, ewrc_observe, study_estimator

__all__ = [
    "LOAD_BANDS",
    "TARGET_MAE_N",
    "TARGET_OUT_OF_CONTACT_N",
    "cell_scores",
    "estimates",
    "pooled",
    "replica_diff",
    "run_cells",
]

TARGET_MAE_N = 0.15
TARGET_OUT_OF_CONTACT_N = 0.1
#: Load bands of the true F_z scored apart, N: [lo, hi).
LOAD_BANDS = {"out_of_contact": (-np.inf, 0.05), "light": (0.05, 1.0), "above_5n": (5.0, np.inf)}
ESTIMATORS = ("ffpm", "ffpm_ewrc")


def estimates(
    roll: rd.Rollout, raw_estimator: Any, ewrc: Mapping[str, Any] | None = None
) -> dict[str, np.ndarray]:
    """The FFPM and FFPM + EWRC estimates after every control row of ``roll`` ([rows, 3]),
    computed as the env computes them (module docstring)."""
    tick = roll.rows["camera_ticked"]
    if not tick[0]:
        raise ValueError("a rollout's row 0 (the reset) must carry a camera frame")
    measured = np.ascontiguousarray(roll.rows["wrench_measured"][:, :3], np.float64)
    fp = np.asarray(raw_estimator.run_sequence(roll.frames, measured[tick]))
    held = fp[np.cumsum(tick) - 1]
    return {
        "ffpm": held,
        "ffpm_ewrc": ewrc_observe(tick, held, measured, ewrc_config(**(ewrc or {}))),
    }


def replica_diff(roll: rd.Rollout, est: Mapping[str, np.ndarray], obs_mode: str) -> float | None:
    """max |env estimate − replayed estimate| over the rollout where the controller observed
    ``ffpm`` or ``ffpm_ewrc`` (the env's own estimate is in ``force_estimate``), else None."""
    if obs_mode not in ESTIMATORS:
        return None
    return float(np.abs(roll.rows["force_estimate"] - est[obs_mode]).max())


def _band_stats(err: np.ndarray, est_z: np.ndarray, mask: np.ndarray) -> dict[str, Any]:
    n = int(mask.sum())
    if n == 0:
        return {"n_steps": 0, "bias_z_n": None, "mae_z_n": None, "mean_estimate_z_n": None}
    return {
        "n_steps": n,
        "bias_z_n": float(err[mask, 2].mean()),
        "mae_z_n": float(np.abs(err[mask, 2]).mean()),
        "mean_estimate_z_n": float(est_z[mask].mean()),
    }


def cell_scores(
    rolls: Sequence[rd.Rollout], ests: Sequence[Mapping[str, np.ndarray]]
) -> dict[str, Any]:
    """The scores of one (controller, speed) cell over its episodes (module docstring)."""
    true = np.concatenate([r.rows["force_true"][1:] for r in rolls])
    out: dict[str, Any] = {
        "episodes": len(rolls),
        "n_steps": int(true.shape[0]),
        "terminated": int(sum(r.terminated for r in rolls)),
        "true_z_range_n": [float(true[:, 2].min()), float(true[:, 2].max())],
    }
    for name in ESTIMATORS:
        est = np.concatenate([e[name][1:] for e in ests])
        err = est - true
        out[name] = {
            "per_axis_mae_n": np.abs(err).mean(axis=0).tolist(),
            "per_axis_max_abs_n": np.abs(err).max(axis=0).tolist(),
            "bias_n": err.mean(axis=0).tolist(),
            **{
                band: _band_stats(err, est[:, 2], (true[:, 2] >= lo) & (true[:, 2] < hi))
                for band, (lo, hi) in LOAD_BANDS.items()
            },
        }
    return out


def targets_met(cell: Mapping[str, Any], name: str) -> dict[str, bool | None]:
    """Whether estimator ``name`` meets issue 17's in-loop targets in ``cell``."""
    s = cell[name]
    ooc = s["out_of_contact"]["mean_estimate_z_n"]
    return {
        "mae": all(m <= TARGET_MAE_N for m in s["per_axis_mae_n"]),
        "out_of_contact": None if ooc is None else abs(ooc) < TARGET_OUT_OF_CONTACT_N,
    }


def run_cells(
    controllers: Sequence[str],
    speeds_pct: Sequence[float],
    *,
    tracks: Sequence[str] = ("line",),
    episodes: int = 2,
    seed: int = 0,
    model_path: str | os.PathLike[str] | None = None,
    ewrc: Mapping[str, Any] | None = None,
    max_steps: int | None = None,
    sensor: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every (controller, track, speed) cell: ``episodes`` rollouts reset with ``seed + i`` (the
    same for every controller) on sensor build ``sensor`` (default the env's), scored; one dict
    per cell, controller-major."""
    from tqdm.auto import tqdm

    from . import loop_controllers as lc

    specs = [lc.parse_controller(c) for c in controllers]
    raw = study_estimator(model_path or _default_model(), "raw")
    ewrc_config(**(ewrc or {}))  # unknown EWRC fields refused before any episode runs
    if sensor is not None:
        from tactile_gym.config import sensor_preset

        sensor_preset(sensor)  # so is an unknown sensor build
    jobs = [(c, t, float(v)) for c in specs for t in tracks for v in speeds_pct]
    cells = []
    for c, track, v in tqdm(jobs, desc="ffpm-loop cells", unit="cell", disable=not progress):
        rolls = [
            lc.rollout(c, track, v, seed + i, max_steps=max_steps, sensor=sensor)
            for i in range(episodes)
        ]
        ests = [estimates(r, raw, ewrc) for r in rolls]
        cell = {"controller": c.spec, "obs_mode": _observed(c), "track": track, "speed_pct": v}
        cell.update(cell_scores(rolls, ests))
        diffs = [replica_diff(r, e, cell["obs_mode"]) for r, e in zip(rolls, ests, strict=True)]
        cell["replica_max_abs_diff_n"] = None if diffs[0] is None else max(d or 0.0 for d in diffs)
        cell["targets"] = {n: targets_met(cell, n) for n in ESTIMATORS}
        cells.append(cell)
    return cells


def pooled(cells: Sequence[Mapping[str, Any]], name: str) -> dict[str, Any]:
    """Estimator ``name``'s scores over several cells, each weighted by its steps (MAE, bias)
    or its band's steps (band statistics)."""
    w = np.array([c["n_steps"] for c in cells], float)
    out: dict[str, Any] = {
        "n_steps": int(w.sum()),
        "per_axis_mae_n": (
            np.array([c[name]["per_axis_mae_n"] for c in cells]).T @ w / w.sum()
        ).tolist(),
        "per_axis_max_abs_n": np.max([c[name]["per_axis_max_abs_n"] for c in cells], 0).tolist(),
    }
    for band in LOAD_BANDS:
        stats = [c[name][band] for c in cells if c[name][band]["n_steps"]]
        n = np.array([s["n_steps"] for s in stats], float)
        out[band] = {"n_steps": int(n.sum())}
        for key in ("bias_z_n", "mae_z_n", "mean_estimate_z_n"):
            vals = np.array([s[key] for s in stats], float)
            out[band][key] = float(vals @ n / n.sum()) if n.sum() else None
    return out


def _observed(c: Any) -> str:
    """What the controller reads: a law's obs mode, a card's own, "true force" for the rest."""
    if c.kind == "law":
        return str(c.obs_mode)
    if c.kind == "policy":
        from tactile_gym.benchmarks.entrants import load_card

        return str(load_card(rd.shipped_policy_cards()[c.name]).env_kwargs["obs_mode"])
    return "oracle"


def _default_model() -> Path:
    from tactile_gym.ffpm_runtime import default_model_path

    return Path(default_model_path())


def save_json(path: str | os.PathLike[str], result: Mapping[str, Any]) -> None:
    """Writes ``result`` beside ``path`` and renames it into place (an old file is never half
    overwritten)."""
    from .metrics import json_safe

    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(json_safe(dict(result)), indent=1, allow_nan=False) + "\n")
    tmp.replace(p)
