"""The ``ffpm`` / ``ffpm_ewrc`` observation modes: the Rust FFPM path in the env, its errors,
and its agreement with Python onnxruntime on the same frames."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tactile_gym  # noqa: F401
from tactile_gym import ModelError, _core
from tactile_gym.config import default_ewrc
from tactile_gym.envs import TactileForceEnv
from tactile_gym.ffpm_runtime import make_ffpm_estimator, onnxruntime_library
from tactile_gym.vector import TactileForceVectorEnv

FIXTURES = Path(__file__).parent / "fixtures" / "ffpm"
TINY = FIXTURES / "ffpm_t4.onnx"


@pytest.mark.parametrize("mode", ["ffpm", "ffpm_ewrc"])
def test_ffpm_modes_pass_check_env(mode: str) -> None:
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode=mode, ffpm_model=str(TINY), speed_pct=15)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    for _ in range(8):
        obs, _, _, _, info = env.step(np.zeros(1, np.float32))
    # The observation carries the estimate (clipped to the space), the info the same numbers.
    assert np.allclose(obs[:3], np.clip(info["force_estimate"], -50, 50), atol=1e-5)
    assert not np.allclose(info["force_estimate"], info["force_true"]), (
        "the estimate is not the truth"
    )


def test_vector_rows_equal_single_envs_in_ffpm_ewrc() -> None:
    n = 3
    vec = TactileForceVectorEnv(n, obs_mode="ffpm_ewrc", ffpm_model=str(TINY))
    singles = [TactileForceEnv(obs_mode="ffpm_ewrc", ffpm_model=str(TINY)) for _ in range(n)]
    vo, _ = vec.reset(seed=[10, 11, 12])
    so = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vo, np.stack(so))
    for k in range(12):
        a = np.full((n, 1), 0.1 * np.sin(k), np.float32)
        vo, *_ = vec.step(a)
        so = [e.step(a[i])[0] for i, e in enumerate(singles)]
        np.testing.assert_array_equal(vo, np.stack(so), err_msg=f"step {k}")


def test_the_ffpm_lanes_give_the_vector_env_the_same_bits() -> None:
    """``threads`` splits the batched FFPM call over that many lanes (one ONNX Runtime thread
    each): the shipped model's estimates, so the observations, are the same at any count."""
    runs = []
    for threads in (1, 3):
        env = TactileForceVectorEnv(
            7, obs_mode="ffpm_ewrc", action_mode="residual", threads=threads
        )
        obs, _ = env.reset(seed=4)
        rng = np.random.default_rng(0)
        rows = [obs]
        for _ in range(24):  # six camera frames: batches of 7 split 3 / 3 / 1
            rows.append(env.step(rng.uniform(-1, 1, (7, 1)).astype(np.float32))[0])
        env.close()
        runs.append(np.stack(rows))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.ptp(runs[0][:, :, :3]) > 0, "the estimate moved, so the comparison compared it"


def test_missing_and_corrupt_models_raise_model_error(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="nope.onnx"):
        TactileForceEnv(obs_mode="ffpm", ffpm_model=str(tmp_path / "nope.onnx"))
    with pytest.raises(ModelError, match="corrupt.onnx"):
        TactileForceEnv(obs_mode="ffpm", ffpm_model=str(FIXTURES / "corrupt.onnx"))
    with pytest.raises(ModelError, match="empty.onnx"):
        TactileForceEnv(obs_mode="ffpm", ffpm_model=str(FIXTURES / "empty.onnx"))


@pytest.mark.parametrize("bad", ["bad_rank", "bad_channels", "bad_float_input", "bad_output"])
def test_misshaped_models_are_refused_at_load(tmp_path: Path, bad: str) -> None:
    # The bad full model, with working streaming parts beside it: the full file is checked too.
    shutil.copy(FIXTURES / f"{bad}.onnx", tmp_path / "m.onnx")
    shutil.copy(FIXTURES / "ffpm_t4.encoder.onnx", tmp_path / "m.encoder.onnx")
    shutil.copy(FIXTURES / "ffpm_t4.head.onnx", tmp_path / "m.head.onnx")
    with pytest.raises(ModelError, match="expected") as e:
        TactileForceEnv(obs_mode="ffpm", ffpm_model=str(tmp_path / "m.onnx"))
    assert "m.onnx" in str(e.value)


def test_resolution_mismatch_is_refused() -> None:
    with pytest.raises(ModelError, match="camera"):
        TactileForceEnv(
            obs_mode="ffpm",
            ffpm_model=str(TINY),
            config={"camera": {"width_px": 32, "height_px": 32}},
        )


def test_missing_onnxruntime_library_is_a_model_error() -> None:
    code = (
        "import tactile_gym\n"
        "from tactile_gym.envs import TactileForceEnv\n"
        "try:\n"
        f"    TactileForceEnv(obs_mode='ffpm', ffpm_model={str(TINY)!r})\n"
        "except tactile_gym.ModelError as e:\n"
        "    print('ModelError:', e)\n"
    )
    env = {**os.environ, "TACTILE_GYM_ORT_LIB": "/nonexistent/libonnxruntime.so"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert (
        out.stdout.startswith("ModelError:") and "/nonexistent/libonnxruntime.so" in out.stdout
    ), out.stdout


def test_rust_path_matches_python_onnxruntime() -> None:
    ort = pytest.importorskip("onnxruntime")
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(12, 3, 64, 64), dtype=np.uint8)
    est = make_ffpm_estimator("ffpm", 1, TINY)
    rust = est.run_sequence(frames, np.zeros((12, 3)))
    sess = ort.InferenceSession(str(TINY), providers=["CPUExecutionProvider"])
    for t in range(12):
        # The env's start-up padding: the oldest frame repeats at the front.
        idx = [max(0, t - 3 + k) for k in range(4)]
        stack = frames[idx][None]
        want = sess.run(["force_n"], {"frames": stack})[0][0, -1]
        np.testing.assert_allclose(rust[t], want, atol=1e-5, err_msg=f"frame {t}")


def test_onnxruntime_library_is_found_and_runs_the_model() -> None:
    lib = Path(onnxruntime_library())
    assert lib.is_file() and lib.name.startswith("libonnxruntime"), lib
    est = make_ffpm_estimator("ffpm", 2, TINY)
    assert isinstance(est, _core.FfpmEstimator)
    assert (est.num_envs, est.correction, est.model_path) == (2, "raw", str(TINY))
    assert est.frame_len == 3 * 64 * 64
    forces = est.run_sequence(np.zeros((4, 3, 64, 64), np.uint8), np.zeros((4, 3)))
    assert forces.shape == (4, 3) and np.isfinite(forces).all()


def _estimates(env: gym.Env, steps: int = 40) -> np.ndarray:
    env.reset(seed=5)
    return np.array([env.step(np.zeros(1, np.float32))[4]["force_estimate"] for _ in range(steps)])


def test_ewrc_settings_reach_the_estimator() -> None:
    """``ewrc=`` sets the Rust EwrcConfig: its defaults (from Rust) spelt out change nothing,
    other values do."""

    def make(**kw: Any) -> gym.Env:
        return gym.make(
            "tactile_gym/NutTrack-v0",
            obs_mode="ffpm_ewrc",
            ffpm_model=str(TINY),
            speed_pct=15,
            **kw,
        )

    default = _estimates(make())
    rust_defaults = default_ewrc()
    assert {"alpha", "beta", "horizon"} <= set(rust_defaults)
    np.testing.assert_array_equal(_estimates(make(ewrc=rust_defaults)), default)
    # Each setting reaches the estimator: moving any numeric one changes the estimates.
    for key in ("alpha", "beta"):
        moved = {key: 0.95 if rust_defaults[key] < 0.9 else 0.5}
        assert np.abs(_estimates(make(ewrc=moved)) - default).max() > 1e-6, key
    tuned = _estimates(make(ewrc={"alpha": 0.9, "horizon": 6}))
    assert np.abs(tuned - default).max() > 1e-4
    np.testing.assert_array_equal(
        _estimates(make(ewrc={"alpha": np.float64(0.9), "horizon": np.int64(6)})), tuned
    )
    vec = TactileForceVectorEnv(
        2,
        obs_mode="ffpm_ewrc",
        ffpm_model=str(TINY),
        speed_pct=15,
        ewrc={"alpha": 0.9, "horizon": 6},
    )
    vec.reset(seed=[5, 6])
    row = np.array(
        [vec.step(np.zeros((2, 1), np.float32))[4]["force_estimate"][0] for _ in range(40)]
    )
    np.testing.assert_array_equal(row, tuned)


@pytest.mark.parametrize(
    ("kwargs", "names"),
    [
        ({"ewrc": {"alpha": 1.5}}, "alpha"),
        ({"ewrc": {"alpha": 0.7, "gain": 2}}, "gain"),
        ({"ewrc": "alpha=0.7"}, "ewrc"),
        ({"ewrc": {"alpha": 0.7, "gain": 2}, "obs_mode": "ft"}, "gain"),
        ({"ewrc": {"Alpha": 0.7}, "obs_mode": "oracle"}, "Alpha"),
        ({"ewrc": {"alpha": float("nan")}}, "finite"),
        ({"ewrc": {"alpha": 0.7, "horizon": object()}}, "finite"),
    ],
)
def test_bad_ewrc_settings_raise_config_error(kwargs: dict, names: str) -> None:
    kwargs = {"obs_mode": "ffpm_ewrc", **kwargs}
    with pytest.raises(tactile_gym.ConfigError, match=names):
        TactileForceEnv(ffpm_model=str(TINY), **kwargs)


@pytest.mark.parametrize("mode", ["ft", "ffpm_ewrc"])
def test_unknown_ewrc_key_is_refused_listing_the_rust_fields(mode: str) -> None:
    with pytest.raises(tactile_gym.ConfigError, match="gain") as err:
        TactileForceEnv(obs_mode=mode, ffpm_model=str(TINY), ewrc={"gain": 2})
    assert err.value.field == "ewrc"  # type: ignore[attr-defined]
    for key in default_ewrc():
        assert key in str(err.value), key


def test_ewrc_settings_are_ignored_by_modes_without_ewrc() -> None:
    """Like ``ffpm_model``: one set of env kwargs can serve every mode (as
    ``compare --env-kwargs`` does)."""
    plain, with_ewrc = (
        TactileForceEnv(obs_mode="ft"),
        TactileForceEnv(obs_mode="ft", ewrc={"alpha": 0.75}),
    )
    assert with_ewrc.params.ewrc_json is None
    np.testing.assert_array_equal(plain.reset(seed=2)[0], with_ewrc.reset(seed=2)[0])
