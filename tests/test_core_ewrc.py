"""The Rust EWRC exposed for tuning and scoring (``_core.ewrc_correct``, ``_core.ewrc_observe``)
computes what the package's numpy copy of EWRC computed (kept here, as the reference, now that
the package uses the Rust one); and it refuses bad shapes and settings, naming them."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from tactile_gym import _core
from tactile_gym.config import default_ewrc
from tactile_gym.errors import ConfigError


def ewrc_correct_np(
    fp: np.ndarray, fr: np.ndarray, alpha: float, delay: int, horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """F_c and S per frame: r[t] = fr[t] - fp[t - d] from t = d, S(t) = sum_j a^(d+j) r[t-j]."""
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


def ewrc_predict_np(
    ticked: np.ndarray, fp_held: np.ndarray, fr_arrived: np.ndarray, cfg: dict[str, Any]
) -> np.ndarray:
    """The control-rate observer: F_c at a frame plus gain(p) * S, p ticks after it."""
    idx = np.flatnonzero(ticked)
    fc, s = ewrc_correct_np(
        fp_held[idx], fr_arrived[idx], cfg["alpha"], cfg["delay_frames"], cfg["horizon"]
    )
    frame = np.cumsum(ticked) - 1
    p = np.minimum(np.arange(len(ticked)) - idx[frame], cfg["prediction_steps"])
    beta, steps = cfg["beta"], cfg["prediction_steps"]
    if cfg["printed_form"]:
        g = -np.array([sum(beta**i for i in range(k + 1)) for k in range(steps + 1)])
    else:
        g = 1.0 - beta ** np.arange(steps + 1, dtype=np.float64)
    g[0] = 0.0
    return fc[frame] + g[p][:, None] * s[frame]


SETTINGS = [
    {},
    {"alpha": 0.8, "horizon": 0},
    {"alpha": 0.45, "delay_frames": 2, "horizon": 6},
    {"beta": 0.9, "prediction_steps": 5, "printed_form": True},
]


@pytest.mark.parametrize("over", SETTINGS)
@pytest.mark.parametrize("n", [1, 3, 50])
def test_ewrc_correct_matches_numpy(over: dict[str, object], n: int) -> None:
    cfg = {**default_ewrc(), **over}
    rng = np.random.default_rng(n)
    fp, fr = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    fc, s = _core.ewrc_correct(fp, fr, json.dumps(over))
    fc_np, s_np = ewrc_correct_np(fp, fr, cfg["alpha"], cfg["delay_frames"], cfg["horizon"])
    np.testing.assert_allclose(fc, fc_np, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s, s_np, rtol=0, atol=1e-12)


@pytest.mark.parametrize("over", SETTINGS)
def test_ewrc_observe_matches_numpy(over: dict[str, object]) -> None:
    cfg = {**default_ewrc(), **over}
    rng = np.random.default_rng(7)
    rows = 203
    ticked = np.arange(rows) % 4 == 0
    ticked[rng.integers(1, rows, 10)] = True  # some frames off the 4-tick grid
    fp, fr = rng.normal(size=(rows, 3)), rng.normal(size=(rows, 3))
    got = _core.ewrc_observe(ticked, fp, fr, json.dumps(over))
    np.testing.assert_allclose(got, ewrc_predict_np(ticked, fp, fr, cfg), rtol=0, atol=1e-12)


def test_defaults_are_the_rust_ones() -> None:
    assert default_ewrc() == json.loads(_core.default_ewrc_json())
    rng = np.random.default_rng(1)
    fp, fr = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    a, b = _core.ewrc_correct(fp, fr), _core.ewrc_correct(fp, fr, json.dumps(default_ewrc()))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: _core.ewrc_correct(np.zeros((4, 2)), np.zeros((4, 3))), "fp"),
        (lambda: _core.ewrc_correct(np.zeros((4, 3)), np.zeros((5, 3))), "fr_arrived"),
        (lambda: _core.ewrc_correct(np.full((4, 3), np.nan), np.zeros((4, 3))), "fp"),
        (
            lambda: _core.ewrc_correct(np.zeros((4, 3)), np.zeros((4, 3)), '{"alpha": 2}'),
            "ewrc.alpha",
        ),
        (
            lambda: _core.ewrc_correct(np.zeros((4, 3)), np.zeros((4, 3)), '{"gain": 2}'),
            "ewrc.gain",
        ),
        (lambda: _core.ewrc_correct(np.zeros((4, 3)), np.zeros((4, 3)), "[1]"), "ewrc"),
        (
            lambda: _core.ewrc_observe(np.zeros(4, bool), np.zeros((4, 3)), np.zeros((4, 3))),
            "ticked",
        ),
        (
            lambda: _core.ewrc_observe(np.ones(4, bool), np.zeros((3, 3)), np.zeros((4, 3))),
            "fp_held",
        ),
    ],
)
def test_bad_input_names_the_argument(call: object, field: str) -> None:
    with pytest.raises(ConfigError, match=field) as err:
        call()  # type: ignore[operator]
    assert err.value.field == field  # type: ignore[attr-defined]
