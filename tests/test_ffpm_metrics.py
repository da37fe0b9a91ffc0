"""Metrics on hand-made arrays with answers worked out by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tactile_gym.ffpm.metrics import (
    force_metrics,
    json_safe,
    mae,
    mape,
    mape_magnitude,
    mse,
    per_speed_metrics,
    r2,
)

TRUE = np.array([[0.05, 1.0, -2.0], [0.0, 0.5, 4.0]])
PRED = np.array([[0.5, 1.1, -2.2], [1.0, 0.4, 4.0]])


def test_mae_mse():
    # |errors| = 0.45, 0.1, 0.2, 1.0, 0.1, 0.0
    assert mae(PRED, TRUE) == pytest.approx(1.85 / 6)
    assert mse(PRED, TRUE) == pytest.approx((0.2025 + 0.01 + 0.04 + 1.0 + 0.01 + 0.0) / 6)


def test_mape_excludes_and_counts_near_zero_pairs():
    # Pairs with |true| >= 0.1: 1.0 (10 %), -2.0 (10 %), 0.5 (20 %), 4.0 (0 %); 0.05 and 0.0
    # excluded.
    value, used, excluded = mape(PRED, TRUE)
    assert value == pytest.approx(10.0) and used == 4 and excluded == 2
    # The threshold is inclusive.
    assert mape(np.array([[0.2]]), np.array([[0.1]]))[1:] == (1, 0)
    value, used, excluded = mape(np.zeros((2, 3)), np.full((2, 3), 0.01))
    assert math.isnan(value) and used == 0 and excluded == 6


def test_mape_of_the_magnitude():
    true = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.05]])  # |F| = 5 and 0.05 (excluded)
    pred = np.array([[0.0, 0.0, 6.0], [1.0, 1.0, 1.0]])  # |F| = 6: 20 % off
    value, used, excluded = mape_magnitude(pred, true)
    assert value == pytest.approx(20.0) and used == 1 and excluded == 1


def test_r2_is_pooled_over_all_pairs():
    true = np.array([[0.0, 2.0, 4.0], [6.0, 8.0, 10.0]])  # grand mean 5, SS_tot = 70
    pred = true + np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # SS_res = 2
    assert r2(pred, true) == pytest.approx(1.0 - 2.0 / 70.0)
    assert r2(true, true) == 1.0
    assert r2(np.full_like(true, 5.0), true) == pytest.approx(0.0)
    assert math.isnan(r2(true, np.ones_like(true)))


def test_force_metrics_overall_and_per_axis():
    m = force_metrics(PRED, TRUE)
    assert m["n_samples"] == 2
    assert m["mae_n"] == pytest.approx(1.85 / 6) and m["mape_pct"] == pytest.approx(10.0)
    assert (m["mape_pairs_used"], m["mape_pairs_excluded"]) == (4, 2)
    x, y, z = (m["per_axis"][a] for a in "xyz")
    assert (
        x["mae_n"] == pytest.approx((0.45 + 1.0) / 2)
        and x["mape_pairs_used"] == 0
        and math.isnan(x["mape_pct"])
    )
    assert y["mape_pct"] == pytest.approx(15.0) and y["mape_pairs_used"] == 2
    assert z["mae_n"] == pytest.approx(0.1) and z["mape_pct"] == pytest.approx(5.0)
    # y: true 1.0, 0.5 (mean 0.75, SS_tot 0.125); errors 0.1, -0.1 (SS_res 0.02).
    assert y["r2"] == pytest.approx(1.0 - 0.02 / 0.125)
    with pytest.raises(ValueError):
        force_metrics(PRED[:, :2], TRUE[:, :2])


def test_per_speed_breakdown():
    true = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [1.0, 1.0, 1.0]])
    pred = true + np.array([[0.1, 0.1, 0.1], [0.4, 0.4, 0.4], [0.3, 0.3, 0.3]])
    out = per_speed_metrics(pred, true, [150.0, 20.0, 150.0])
    assert list(out) == ["20", "150"]  # numeric order
    assert out["20"]["n_samples"] == 1 and out["20"]["mae_n"] == pytest.approx(0.4)
    assert out["150"]["n_samples"] == 2 and out["150"]["mae_n"] == pytest.approx(0.2)
    assert out["150"]["mape_pct"] == pytest.approx(20.0)
    assert list(per_speed_metrics(pred, true, [np.nan, 20.0, 20.0])) == ["20", "unknown"]


def test_json_safe_makes_strict_json():
    m = force_metrics(np.zeros((2, 3)), np.zeros((2, 3)))
    text = json.dumps(json_safe(m), allow_nan=False)
    back = json.loads(text)
    assert back["mape_pct"] is None and back["r2"] is None and back["mae_n"] == 0.0
