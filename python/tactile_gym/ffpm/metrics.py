"""Force-estimation metrics of Table I (MAE, MSE, MAPE, R²), overall, per axis and per group.

numpy only. Inputs are ``pred`` and ``true`` of shape [N, 3] in newtons (x, y, z).

Definitions (a "pair" is one (sample, axis) entry; overall metrics pool all 3N pairs):

- ``mae_n``  = mean |pred − true| over pairs, N.
- ``mse_n2`` = mean (pred − true)² over pairs, N².
- ``r2``     = 1 − Σ(pred − true)² / Σ(true − mean(true))², both sums over pairs and the mean
  the grand mean of all pairs (the pooled, "flattened" R²; not sklearn's average of the
  per-axis R²). NaN when every true value is equal.
- ``mape_pct`` = mean of |pred − true| / |true| · 100 over the pairs with |true| ≥
  ``threshold_n`` (0.1 N): a near-zero force makes the ratio meaningless, so those pairs are
  excluded, and both counts are reported (``mape_pairs_used``, ``mape_pairs_excluded``).
  NaN when no pair qualifies.
- ``mape_magnitude_pct`` = mean of | |pred| − |true| | / |true| · 100 over the samples whose
  force magnitude |true| ≥ ``threshold_n`` (counts in ``mape_magnitude_used`` /
  ``mape_magnitude_excluded``).

Per axis (``per_axis["x"|"y"|"z"]``) the same metrics use that axis's N pairs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

AXES = ("x", "y", "z")
MAPE_THRESHOLD_N = 0.1


def _as_pair(pred: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pred, dtype=np.float64)
    t = np.asarray(true, dtype=np.float64)
    if p.shape != t.shape:
        raise ValueError(f"pred {p.shape} and true {t.shape} differ in shape")
    if p.ndim == 1:
        p, t = p[:, None], t[:, None]
    if p.ndim != 2:
        raise ValueError(f"expected [N, axes]; got {p.shape}")
    return p, t


def mae(pred: np.ndarray, true: np.ndarray) -> float:
    p, t = _as_pair(pred, true)
    return float(np.mean(np.abs(p - t))) if p.size else float("nan")


def mse(pred: np.ndarray, true: np.ndarray) -> float:
    p, t = _as_pair(pred, true)
    return float(np.mean((p - t) ** 2)) if p.size else float("nan")


def r2(pred: np.ndarray, true: np.ndarray) -> float:
    """Pooled R² over all (sample, axis) pairs, against the grand mean."""
    p, t = _as_pair(pred, true)
    if not p.size:
        return float("nan")
    ss_tot = float(np.sum((t - t.mean()) ** 2))
    if ss_tot == 0.0:
        return float("nan")
    return 1.0 - float(np.sum((p - t) ** 2)) / ss_tot


def mape(
    pred: np.ndarray, true: np.ndarray, threshold_n: float = MAPE_THRESHOLD_N
) -> tuple[float, int, int]:
    """(MAPE %, pairs used, pairs excluded) over pairs with |true| ≥ ``threshold_n``."""
    p, t = _as_pair(pred, true)
    keep = np.abs(t) >= threshold_n
    used = int(keep.sum())
    excluded = int(keep.size - used)
    if used == 0:
        return float("nan"), 0, excluded
    return float(np.mean(np.abs(p[keep] - t[keep]) / np.abs(t[keep])) * 100.0), used, excluded


def mape_magnitude(
    pred: np.ndarray, true: np.ndarray, threshold_n: float = MAPE_THRESHOLD_N
) -> tuple[float, int, int]:
    """(MAPE % of |F|, samples used, samples excluded) over samples with |F_true| ≥ threshold."""
    p, t = _as_pair(pred, true)
    mp, mt = np.linalg.norm(p, axis=1), np.linalg.norm(t, axis=1)
    keep = mt >= threshold_n
    used = int(keep.sum())
    if used == 0:
        return float("nan"), 0, int(keep.size)
    return (
        float(np.mean(np.abs(mp[keep] - mt[keep]) / mt[keep]) * 100.0),
        used,
        int(keep.size - used),
    )


def force_metrics(
    pred: np.ndarray, true: np.ndarray, threshold_n: float = MAPE_THRESHOLD_N
) -> dict[str, Any]:
    """All metrics of the module docstring, overall and per axis, for [N, 3] arrays in N."""
    p, t = _as_pair(pred, true)
    if p.shape[1] != 3:
        raise ValueError(f"expected [N, 3] forces; got {p.shape}")
    m, used, excluded = mape(p, t, threshold_n)
    mm, mused, mexcl = mape_magnitude(p, t, threshold_n)
    per_axis = {}
    for j, name in enumerate(AXES):
        am, aused, aexcl = mape(p[:, j], t[:, j], threshold_n)
        per_axis[name] = {
            "mae_n": mae(p[:, j], t[:, j]),
            "mse_n2": mse(p[:, j], t[:, j]),
            "r2": r2(p[:, j], t[:, j]),
            "mape_pct": am,
            "mape_pairs_used": aused,
            "mape_pairs_excluded": aexcl,
        }
    return {
        "n_samples": int(p.shape[0]),
        "mae_n": mae(p, t),
        "mse_n2": mse(p, t),
        "r2": r2(p, t),
        "mape_pct": m,
        "mape_pairs_used": used,
        "mape_pairs_excluded": excluded,
        "mape_threshold_n": float(threshold_n),
        "mape_magnitude_pct": mm,
        "mape_magnitude_used": mused,
        "mape_magnitude_excluded": mexcl,
        "per_axis": per_axis,
    }


def group_label(value: Any) -> str:
    """A stable string key for a group value: speeds as ``"%g"``, unknown (None/NaN/"") as
    "unknown"."""
    if value is None:
        return "unknown"
    if isinstance(value, (float, np.floating)):
        return "unknown" if not np.isfinite(value) else f"{float(value):g}"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    s = str(value)
    return s if s else "unknown"


def grouped_metrics(
    pred: np.ndarray,
    true: np.ndarray,
    groups: Sequence[Any] | np.ndarray,
    threshold_n: float = MAPE_THRESHOLD_N,
) -> dict[str, dict[str, Any]]:
    """``force_metrics`` per group (one label per sample), keyed by :func:`group_label`,
    without the nested per-axis block. Keys are sorted numerically where they are numbers."""
    p, t = _as_pair(pred, true)
    labels = np.array([group_label(g) for g in groups], dtype=object)
    if labels.shape[0] != p.shape[0]:
        raise ValueError(f"{labels.shape[0]} group labels for {p.shape[0]} samples")

    def sort_key(s: str) -> tuple[int, float, str]:
        try:
            return (0, float(s), s)
        except ValueError:
            return (1, 0.0, s)

    out = {}
    for label in sorted(set(labels.tolist()), key=sort_key):
        sel = labels == label
        m = force_metrics(p[sel], t[sel], threshold_n)
        m.pop("per_axis")
        out[label] = m
    return out


def per_speed_metrics(
    pred: np.ndarray,
    true: np.ndarray,
    speed_mm_s: Sequence[float] | np.ndarray,
    threshold_n: float = MAPE_THRESHOLD_N,
) -> dict[str, dict[str, Any]]:
    """Metrics per sliding speed (mm/s), keyed like ``"20"``, ``"150"`` (``"unknown"``: NaN)."""
    return grouped_metrics(pred, true, np.asarray(speed_mm_s, dtype=np.float64), threshold_n)


def json_safe(obj: Any) -> Any:
    """Replaces NaN/inf with None (strict JSON has neither) and numpy scalars with Python ones."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return obj
