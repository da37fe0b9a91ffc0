"""Force-tracking metrics on a sampled normal-force trace (numpy only).

Every metric compares the TRUE normal force with the desired force; samples are weighted
equally (the env samples at a fixed control rate). Errors are ``e = F - F_d``:

- ``rmse_n``, ``mae_n``, ``max_abs_err_n``: over the whole trace;
- ``contact_loss_s``: time with ``F < contact_threshold_n`` (samples x the median sample
  interval);
- ``within_band_share``: share of samples with ``|e| <= band_n`` (0.2 N: the paper's "force
  tracking error of approximately 0.2 N");
- ``rmse_nut_n`` / ``mae_nut_n`` and ``rmse_off_nut_n`` / ``mae_off_nut_n``: inside and outside
  the nut regions (``None`` when a trace has no samples there);
- ``nut_max_overshoot_n = max(F - F_d)`` and ``nut_deepest_drop_n = max(F_d - F)`` over the
  nut regions (``None`` without nut samples): the rise on impact and the drop after lift-off.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["force_metrics", "metrics_from_trace"]

#: The keys ``force_metrics`` always returns, in order.
METRIC_KEYS = (
    "rmse_n",
    "mae_n",
    "max_abs_err_n",
    "contact_loss_s",
    "within_band_share",
    "rmse_nut_n",
    "mae_nut_n",
    "rmse_off_nut_n",
    "mae_off_nut_n",
    "nut_max_overshoot_n",
    "nut_deepest_drop_n",
    "duration_s",
    "samples",
)


def _rmse(e: npt.NDArray[np.float64]) -> float | None:
    return float(np.sqrt(np.mean(e * e))) if e.size else None


def _mae(e: npt.NDArray[np.float64]) -> float | None:
    return float(np.mean(np.abs(e))) if e.size else None


def force_metrics(
    time_s: npt.ArrayLike,
    force_n: npt.ArrayLike,
    desired_n: float,
    in_nut_region: npt.ArrayLike | None = None,
    *,
    contact_threshold_n: float = 0.05,
    band_n: float = 0.2,
) -> dict[str, Any]:
    """Metrics of the normal force ``force_n`` (T,) sampled at ``time_s`` (T,) against
    ``desired_n``."""
    t = np.asarray(time_s, dtype=np.float64).reshape(-1)
    f = np.asarray(force_n, dtype=np.float64).reshape(-1)
    if t.shape != f.shape:
        raise ValueError(f"time_s has {t.size} samples but force_n has {f.size}")
    if f.size == 0:
        raise ValueError("an empty trace has no metrics")
    nut = (
        np.zeros(f.shape, dtype=bool)
        if in_nut_region is None
        else np.asarray(in_nut_region, dtype=bool).reshape(-1)
    )
    if nut.shape != f.shape:
        raise ValueError(f"in_nut_region has {nut.size} samples but force_n has {f.size}")
    e = f - desired_n
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    en, eo = e[nut], e[~nut]
    return {
        "rmse_n": _rmse(e),
        "mae_n": _mae(e),
        "max_abs_err_n": float(np.max(np.abs(e))),
        "contact_loss_s": float(np.count_nonzero(f < contact_threshold_n) * dt),
        "within_band_share": float(np.mean(np.abs(e) <= band_n)),
        "rmse_nut_n": _rmse(en),
        "mae_nut_n": _mae(en),
        "rmse_off_nut_n": _rmse(eo),
        "mae_off_nut_n": _mae(eo),
        "nut_max_overshoot_n": float(np.max(en)) if en.size else None,
        "nut_deepest_drop_n": float(np.max(-en)) if en.size else None,
        "duration_s": float(t[-1] - t[0]),
        "samples": int(f.size),
    }


def metrics_from_trace(trace: Mapping[str, Any], desired_n: float, **kwargs: Any) -> dict[str, Any]:
    """``force_metrics`` of a rollout trace (``time_s``, ``force_true`` (T, 3),
    ``in_nut_region``)."""
    ft = np.asarray(trace["force_true"], dtype=np.float64)
    fz = ft[:, 2] if ft.ndim == 2 else ft
    return force_metrics(trace["time_s"], fz, desired_n, trace.get("in_nut_region"), **kwargs)
