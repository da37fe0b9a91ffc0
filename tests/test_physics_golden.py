"""The F/T and oracle side of the physics is frozen: sensor (camera-side) work must leave it
alone. Replays the golden episodes of ``tests/fixtures/physics/make_physics_golden.py`` (recorded
at commit 2a5a851) and compares every step within 1e-9 N (1e-12 m for the motion)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "fixtures" / "physics"))
import make_physics_golden as golden  # noqa: E402

TOLERANCE = {"force_true": 1e-9, "force_measured": 1e-9, "position_m": 1e-12, "command_m_s": 1e-12}


@pytest.fixture(scope="module")
def replay() -> dict[str, np.ndarray]:
    return golden.traces()


def test_golden_covers_contact_and_nuts() -> None:
    saved = np.load(golden.GOLDEN)
    for band in golden.BANDS:
        fz = saved[f"{band}/pid-va/oracle/force_true"][:, 2]
        assert np.median(fz) > 0.5, "the golden episodes must hold contact"
    assert len(saved.files) == len(golden.BANDS) * 3 * len(golden.KEYS)


def test_ft_and_oracle_physics_unchanged(replay: dict[str, np.ndarray]) -> None:
    saved = np.load(golden.GOLDEN)
    assert sorted(replay) == sorted(saved.files)
    for key in saved.files:
        want, got = saved[key], replay[key]
        assert got.shape == want.shape, key
        worst = float(np.max(np.abs(got - want))) if want.size else 0.0
        assert worst <= TOLERANCE[key.rsplit("/", 1)[1]], f"{key}: off by {worst:.3g}"


def test_default_sensor_renders_the_v1_frames() -> None:
    """The default sensor (``tactip-v1``) draws the (noiseless) frames of the sensor the shipped
    FFPM was trained on (``make_image_golden.py``, run on e2325fa's build): equal but for
    rounding, at most 1 grey level on at most 1e-5 of the bytes (1efc01b's render reorders a
    sum; 1 byte of 565,248 differed when this test was added)."""
    import make_image_golden as image_golden

    saved = np.load(image_golden.GOLDEN)
    replay = image_golden.frames()
    assert sorted(replay) == sorted(saved.files)
    for name in saved.files:
        diff = np.abs(replay[name].astype(int) - saved[name].astype(int))
        assert diff.max() <= 1 and (diff > 0).mean() <= 1e-5, f"{name}: {diff.max()}, {diff.mean()}"


@pytest.mark.parametrize("build", ["tactip-v2", "tactip-v3"])
def test_the_memory_sensors_change_the_frames_and_not_the_force(build: str) -> None:
    from tactile_gym.benchmarks.suite import load_suite
    from tactile_gym.config import deep_merge, sensor_preset
    from tactile_gym.controllers import run_controller

    track = next(t for t in load_suite().tracks("test") if "NutTrack" in t.env_id)
    v1 = dict(track.env_kwargs)
    v2 = {**v1, "config": deep_merge(v1.get("config", {}), sensor_preset(build))}
    a, b = (
        run_controller(track.env_id, "pid-va", seed=track.episode_seed, obs_mode="ft", **kw)
        for kw in (v1, v2)
    )
    for key in golden.KEYS:
        assert np.asarray(a[key]).tobytes() == np.asarray(b[key]).tobytes(), key
