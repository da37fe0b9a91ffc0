"""Means with 95 % bootstrap confidence intervals, and paired differences on the same tracks.

Two controllers run on the same test tracks, so their difference is judged track by track
(a paired bootstrap of the mean difference), which is far tighter than comparing two
independent intervals. "Beats" means the paired interval lies wholly below zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["Estimate", "mean_ci", "paired_difference"]

#: Resamples per interval; seeded, so a report is reproducible to the digit.
N_RESAMPLES = 4000
CONFIDENCE = 0.95
_SEED = 20261217
#: Fewest values whose interval may support a claim ("beats"). Below it a percentile bootstrap
#: is far too narrow (at n = 1 the "interval" is the point itself), so no claim is made.
MIN_N_FOR_CLAIM = 5


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n`` values and its 95 % percentile-bootstrap interval."""

    mean: float
    low: float
    high: float
    n: int

    @property
    def excludes_zero(self) -> bool:
        """The interval lies on one side of zero, over enough values to say so."""
        return self.n >= MIN_N_FOR_CLAIM and (self.high < 0.0 or self.low > 0.0)

    def to_json(self) -> dict[str, float | int]:
        return {"mean": self.mean, "ci_low": self.low, "ci_high": self.high, "n": self.n}


def mean_ci(values: Sequence[float | None]) -> Estimate:
    """Mean and 95 % bootstrap CI of the finite values (``None``/NaN are left out)."""
    x = np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    m = float(x.mean())
    if x.size == 1 or float(np.ptp(x)) == 0.0:
        # No spread to resample (scipy warns on a degenerate sample): the interval is the point.
        return Estimate(m, m, m, int(x.size))
    res = stats.bootstrap(
        (x,),
        np.mean,
        confidence_level=CONFIDENCE,
        n_resamples=N_RESAMPLES,
        method="percentile",
        rng=np.random.default_rng(_SEED),
    )
    ci = res.confidence_interval
    return Estimate(m, float(ci.low), float(ci.high), int(x.size))


def paired_difference(a: Sequence[float | None], b: Sequence[float | None]) -> Estimate:
    """Mean of ``a[i] - b[i]`` over the tracks where both are finite, with its 95 % CI."""
    if len(a) != len(b):
        raise ValueError(f"paired samples differ in length: {len(a)} and {len(b)}")
    d = [None if x is None or y is None else float(x) - float(y) for x, y in zip(a, b, strict=True)]
    return mean_ci(d)
