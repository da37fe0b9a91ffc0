"""Shared helpers: short tracks so that episodes end (and autoresets happen) within a few steps."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import tactile_gym

ENV_IDS = tactile_gym.ENV_IDS
OBS_MODES = ("oracle", "ft", "image")

#: Per id: a track of ~40-60 control steps at 100 mm/s.
SHORT = {
    "tactile_gym/NutTrack-v0": {"trajectory": {"line_length_m": 0.02}},
    "tactile_gym/CircleSlide-v0": {"trajectory": {"circle_radius_m": 0.005}},
}
FAST = {"speed_pct": 10.0}


def short_kwargs(env_id: str, **extra: Any) -> dict[str, Any]:
    return {**FAST, "config": SHORT[env_id], **extra}


def same(a: Any, b: Any) -> bool:
    """Exact (bitwise for floats) equality of nested observations / infos."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (np.ndarray, np.generic)) or isinstance(b, (np.ndarray, np.generic)):
        x, y = np.asarray(a), np.asarray(b)
        return x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()
    if isinstance(a, float) and isinstance(b, float):
        return np.float64(a).tobytes() == np.float64(b).tobytes()
    return bool(a == b)


@pytest.fixture(params=ENV_IDS)
def env_id(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(params=OBS_MODES)
def obs_mode(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def race(call: Callable[[], object], seconds: float = 20.0) -> list[BaseException]:
    """Runs ``call`` in two threads at once until one of them fails (or time runs out); the
    errors raised (for the thread-safety tests: one env used from two threads)."""
    errors: list[BaseException] = []
    stop = threading.Event()
    deadline = time.monotonic() + seconds

    def run() -> None:
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                call()
            except BaseException as exc:  # noqa: BLE001 - every error is collected and checked
                errors.append(exc)
                stop.set()

    threads = [threading.Thread(target=run) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return errors
