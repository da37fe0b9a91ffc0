"""The visible skin's memory through the bindings: same seed and config give bit-identical
frames, the memory (the ``tactip-v2`` sensor build; the default is ``tactip-v1``) and the gel
drift change the frames and never the force."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from tactile_gym import _core
from tactile_gym.config import deep_merge, default_config, sensor_preset

#: The tactip sections of the v2 build (memory and drift on); the default has them off.
V2 = sensor_preset("tactip-v2")["tactip"]
OFF: dict = {}


def _record(seed: int, tactip: dict | None = None) -> dict[str, np.ndarray]:
    over = {
        "trajectory": {"speed_mm_s": 150.0},
        "camera": {"width_px": 32, "height_px": 32},
        "plate": {"surface_seed": 3},
        "tactip": tactip or {},
    }
    cfg = deep_merge(default_config(), over)
    d = _core.record_episode(json.dumps(cfg), seed)
    return {k: np.asarray(v) for k, v in d.items()}


def test_same_seed_and_config_give_bit_identical_frames() -> None:
    a, b = _record(5), _record(5)
    assert a["frames"].tobytes() == b["frames"].tobytes()
    assert a["force_true"].tobytes() == b["force_true"].tobytes()


def test_memory_changes_the_frames_and_never_the_force() -> None:
    on, off = _record(5, V2), _record(5, OFF)
    assert on["force_true"].tobytes() == off["force_true"].tobytes()
    assert on["ft_measured"].tobytes() == off["ft_measured"].tobytes()
    changed = np.abs(on["frames"].astype(int) - off["frames"].astype(int)).mean()
    assert changed > 0.05, f"mean pixel change {changed}"


def test_drift_alone_changes_the_frames_and_not_the_force() -> None:
    # Only the drift on, same seed (so the same camera noise): the gel temperature moves the pins.
    drift_only = deep_merge(OFF, {"drift": {"temperature_std_k": 3.0, "gain_per_k": 0.05}})
    base = _record(5, OFF)
    warm = _record(5, drift_only)
    assert base["force_true"].tobytes() == warm["force_true"].tobytes()
    assert base["frames"].tobytes() != warm["frames"].tobytes()


def test_the_default_skin_has_no_memory() -> None:
    memory = default_config()["tactip"]["skin_memory"]
    assert memory["branches"] == [] and memory["pin_natural_hz"] == 0.0
    assert default_config()["tactip"]["drift"]["temperature_std_k"] == 0.0


def test_the_key_table_in_the_docs_quotes_the_v2_build() -> None:
    doc = (Path(__file__).parents[1] / "docs" / "skin_memory.md").read_text()
    tactip = deep_merge(default_config(), sensor_preset("tactip-v2"))["tactip"]
    checked = 0
    v3_quoted: list[str] = []
    for key, default in re.findall(r"^\| `tactip\.([\w.]+)` \| ([^|]+) \|", doc, re.M):
        value = tactip
        for part in key.split("."):
            value = value[part]
        if key.endswith("branches"):
            pairs = re.findall(r"([\d.]+), (?:time_s )?([\d.]+)", default)
            assert [(b["share"], b["time_s"]) for b in value] == [
                (float(a), float(b)) for a, b in pairs
            ]
        else:
            assert float(re.findall(r"[\d.]+", default)[0]) == value, key
        # Where v3 differs from v2 the cell quotes it too.
        v3 = re.search(r"`tactip-v3`: ([\d.]+)", default)
        if v3 is not None:
            assert float(v3.group(1)) == sensor_preset("tactip-v3")["tactip"][key], key
            v3_quoted.append(key)
        checked += 1
    assert checked == 12
    assert v3_quoted == ["skin_lag_s"]  # the one key v3 changes


def test_frame_memory_check_sees_a_force_that_only_a_stack_shows() -> None:
    # Synthetic frames that show the force through a first-order lag: f(t) = v(t) + (v(t) −
    # v(t−1)) / 0.3 needs the previous frame, so the stack recovers it and one frame does not.
    from tactile_gym.ffpm.frame_memory import Recording, score_speeds

    rng = np.random.default_rng(0)
    basis = rng.normal(size=64)
    recs = []
    for speed in (20.0, 150.0):
        frames, fz = [], []
        for _ in range(5):
            f = rng.normal(size=300)
            v = np.zeros_like(f)
            for t in range(1, len(f)):
                v[t] = v[t - 1] + 0.3 * (f[t] - v[t - 1])
            frames.append(np.outer(v, basis) + 0.01 * rng.normal(size=(len(v), 64)))
            fz.append(f)
        recs.append(Recording(speed, frames, fz))
    scores = score_speeds(recs, components=2)
    one = [s.r2 for s in scores if s.stack == 1]
    stack = [s.r2 for s in scores if s.stack == 4]
    assert all(b > a + 0.3 for a, b in zip(one, stack, strict=True)), (one, stack)
    assert all(b > 0.9 for b in stack), stack


def test_frame_memory_segments_by_distance() -> None:
    from tactile_gym.ffpm.frame_memory import record_speed

    cfg = deep_merge(default_config(), {"camera": {"width_px": 32, "height_px": 32}})
    by_time = record_speed(cfg, 150.0, 1, 0, 0)
    by_distance = record_speed(cfg, 150.0, 1, 0, 0, segment_mm=12.0)
    again = record_speed(cfg, 150.0, 1, 0, 0, segment_mm=12.0)
    assert by_distance.fz[0].tobytes() == again.fz[0].tobytes()
    # 12 mm at 150 mm/s is a new target every 0.08 s instead of 0.6 s: a busier force.
    rough = [float(np.abs(np.diff(r.fz[0])).mean()) for r in (by_time, by_distance)]
    assert rough[1] > 1.15 * rough[0], rough


def test_frame_memory_scores_ssim_over_equal_sliding_distance() -> None:
    # With window_mm, each speed's SSIM window spans the same sliding (75 mm: 188 frames at 20
    # mm/s, 25 at 150 mm/s at 50 fps); without it, no such score. At 150 mm/s 75 mm is the
    # fixed window's 0.5 s, so the two scores agree there and only there.
    from tactile_gym.ffpm.fig1c_check import distance_window
    from tactile_gym.ffpm.frame_memory import Recording, score_speeds
    from tactile_gym.ffpm.report import SSIM_WINDOW

    rng = np.random.default_rng(1)
    basis = rng.normal(size=16)
    recs = []
    for speed in (20.0, 150.0):
        t = np.arange(400) * speed / 2000.0
        fz = [np.sin(t) + 0.1 * rng.normal(size=400) for _ in range(4)]
        frames = [np.outer(f, basis) + 0.3 * rng.normal(size=(400, 16)) for f in fz]
        recs.append(Recording(speed, frames, fz))
    plain = score_speeds(recs, components=2)
    assert all(s.ssim_fz_distance is None for s in plain)
    scores = score_speeds(recs, components=2, window_mm=75.0, fps=50.0)
    assert [distance_window(75.0, v, 50.0) for v in (20.0, 150.0)] == [188, SSIM_WINDOW]
    for s, p in zip(scores, plain, strict=True):
        assert (s.r2, s.mae_n, s.ssim_fz) == (p.r2, p.mae_n, p.ssim_fz)
        assert s.ssim_fz_distance is not None and -1.0 <= s.ssim_fz_distance <= 1.0
        same_window = s.speed_mm_s == 150.0
        assert (s.ssim_fz_distance == s.ssim_fz) == same_window, (s.speed_mm_s, s)


def test_frame_memory_refuses_a_window_that_is_not_positive() -> None:
    from tactile_gym.ffpm.frame_memory import main

    for bad in ("0", "-5", "nan"):
        with pytest.raises(SystemExit):
            main(["--window-mm", bad])


@pytest.mark.parametrize(
    "args",
    [["--config", "{not json"], ["--config", "[1]"], ["--episodes", "0"], ["--speed-mm-s", "20,x"]],
)
def test_frame_memory_refuses_bad_options_before_recording(args: list[str]) -> None:
    from tactile_gym.ffpm.frame_memory import main

    with pytest.raises(SystemExit) as err:
        main(args)
    assert err.value.code == 2


def test_frame_memory_names_a_bad_config_value_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A value only the env's config check can refuse: one `error:` line naming the field, exit
    # status 2, no traceback, and no JSON written.
    from tactile_gym.ffpm.frame_memory import main

    out = tmp_path / "scores.json"
    assert main(["--resolution", "3", "--episodes", "1", "--json", str(out)]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("python -m tactile_gym.ffpm.frame_memory: error: ")
    assert "width_px" in line, line
    assert not out.exists()
