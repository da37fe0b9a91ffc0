"""Metrics on synthetic traces with answers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tactile_gym.metrics import METRIC_KEYS, force_metrics, metrics_from_trace


def test_known_answers() -> None:
    # 10 samples at 0.1 s, desired 2 N. Errors: 0,0,+1,+3,-1,-2,0,0,-2(contact lost),0.1
    t = np.arange(10) * 0.1
    f = np.array([2.0, 2.0, 3.0, 5.0, 1.0, 0.0, 2.0, 2.0, 0.0, 2.1])
    nut = np.array([0, 0, 1, 1, 1, 1, 0, 0, 0, 0], bool)
    m = force_metrics(t, f, 2.0, nut)
    e = f - 2.0
    assert list(m) == list(METRIC_KEYS)
    assert m["rmse_n"] == pytest.approx(math.sqrt(np.sum(e**2) / 10))  # sqrt(19.01 / 10)
    assert m["rmse_n"] == pytest.approx(math.sqrt(1.901))
    assert m["mae_n"] == pytest.approx(9.1 / 10)
    assert m["max_abs_err_n"] == pytest.approx(3.0)
    assert m["contact_loss_s"] == pytest.approx(0.2)  # two samples at 0 N, 0.1 s each
    assert m["within_band_share"] == pytest.approx(0.5)  # the 0 errors and the +0.1
    assert m["rmse_nut_n"] == pytest.approx(math.sqrt((1 + 9 + 1 + 4) / 4))
    assert m["mae_nut_n"] == pytest.approx(7 / 4)
    assert m["rmse_off_nut_n"] == pytest.approx(math.sqrt((4 + 0.01) / 6))
    assert m["mae_off_nut_n"] == pytest.approx(2.1 / 6)
    assert m["nut_max_overshoot_n"] == pytest.approx(3.0)
    assert m["nut_deepest_drop_n"] == pytest.approx(2.0)
    assert m["duration_s"] == pytest.approx(0.9) and m["samples"] == 10


def test_perfect_tracking_and_no_nuts() -> None:
    m = force_metrics(np.linspace(0, 1, 5), np.full(5, 2.0), 2.0)
    assert m["rmse_n"] == 0.0 and m["max_abs_err_n"] == 0.0 and m["within_band_share"] == 1.0
    assert m["rmse_nut_n"] is None and m["nut_max_overshoot_n"] is None
    assert m["rmse_off_nut_n"] == 0.0


def test_trace_input_and_errors() -> None:
    trace = {
        "time_s": [0.0, 0.1],
        "force_true": [[0.0, 0.0, 2.5], [0.0, 0.0, 1.5]],
        "in_nut_region": [True, False],
    }
    m = metrics_from_trace(trace, 2.0)
    assert m["mae_n"] == pytest.approx(0.5) and m["nut_max_overshoot_n"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="samples"):
        force_metrics([0.0, 1.0], [1.0], 2.0)
    with pytest.raises(ValueError, match="empty"):
        force_metrics([], [], 2.0)
