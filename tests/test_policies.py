"""Learned policies: the exported ONNX actor acts exactly like the SB3 policy (+ VecNormalize) on
real observations, ``load_controller`` / ``list_policies`` find policies, and every shipped
policy is complete and small."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from tactile_gym.rl.policies import OBS_DIM, list_policies, load_controller, policy_features

pytest.importorskip("stable_baselines3")
pytest.importorskip("onnx")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "models" / "policies"


def _real_features(n_steps: int = 150) -> np.ndarray:
    """Actor inputs from noisy proportional runs on the F/T observation at the four benchmark
    speeds."""
    import gymnasium as gym

    rows = []
    for k, speed in enumerate((2.0, 5.0, 10.0, 15.0)):
        env = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft", speed_pct=speed)
        obs, _ = env.reset(seed=k)
        rng = np.random.default_rng(k)
        for _ in range(n_steps):
            rows.append(
                policy_features(obs, speed * 10.0, [r[0] for r in env.unwrapped.nut_regions()], 0.3)
            )
            a = np.clip(0.5 * obs[3] + rng.normal(0.0, 0.2), -1.0, 1.0)
            obs, _, term, trunc, _ = env.step(np.array([a], np.float32))
            if term or trunc:
                break
        env.close()
    return np.stack(rows).astype(np.float32)


@pytest.fixture(scope="module")
def real_obs() -> np.ndarray:
    return _real_features()


@pytest.mark.parametrize(("algo", "mode"), [("ppo", "velocity"), ("sac", "residual")])
def test_onnx_actor_matches_sb3(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, real_obs: np.ndarray, algo: str, mode: str
) -> None:
    import onnxruntime as ort
    from stable_baselines3 import PPO, SAC

    from tactile_gym.rl.train import train

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "policies" / f"tiny-{algo}"
    rec = train(
        algo,
        "NutTrack-v0",
        "ft",
        mode,
        1000,
        0,
        out,
        n_envs=4,
        eval_freq=10**9,
        tensorboard_log=None,
        progress=False,
        run_dir=tmp_path / "run",
    )
    assert rec["policy"]["obs_dim"] == OBS_DIM and rec["policy"]["onnx_max_abs_diff"] <= 1e-5
    model = {"ppo": PPO, "sac": SAC}[algo].load(str(out.with_suffix(".zip")), device="cpu")
    with (out.parent / f"tiny-{algo}_vecnormalize.pkl").open("rb") as f:
        vecnorm = pickle.load(f)
    # The statistics moved away from the identity during training: folding them in matters.
    assert not np.allclose(vecnorm.obs_rms.mean, 0.0)
    # The pickle-free copies beside it hold the same statistics and weights.
    import torch

    from tactile_gym.rl import checkpoint as C

    stats = C.read_norm_stats(C.stats_path(out))
    assert np.array_equal(stats.obs_rms.mean, vecnorm.obs_rms.mean)
    assert np.array_equal(stats.normalize_obs(real_obs), vecnorm.normalize_obs(real_obs))
    params = torch.load(C.params_path(out), weights_only=True)["params"]["policy"]
    for k, v in model.policy.state_dict().items():
        assert torch.equal(v, params[k])
    expected, _ = model.predict(vecnorm.normalize_obs(real_obs), deterministic=True)
    sess = ort.InferenceSession(str(out.with_suffix(".onnx")), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["obs"] and [
        o.name for o in sess.get_outputs()
    ] == ["action"]
    (got,) = sess.run(["action"], {"obs": real_obs})
    assert got.dtype == np.float32 and got.shape == (len(real_obs), 1)
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)
    assert np.all(np.abs(got) <= 1.0)
    # The controller API gives the same actions, on the env's 8-entry observation plus the speed.
    ctrl = load_controller(out.with_suffix(".onnx"))
    assert ctrl.action_mode == mode and ctrl.trained_obs_mode == "ft"
    ctrl.reset(
        speed_mm_s=real_obs[0, 8] * 100.0
    )  # the nut layout: the benchmark track's, from the JSON
    np.testing.assert_allclose(ctrl(real_obs[0, :8]), expected[0], atol=1e-5, rtol=0)
    batch = ctrl.act(real_obs)
    np.testing.assert_allclose(batch, expected, atol=1e-5, rtol=0)
    # Found by name through $TACTILE_GYM_POLICY_DIR.
    monkeypatch.setenv("TACTILE_GYM_POLICY_DIR", str(out.parent))
    assert list_policies()[f"tiny-{algo}"] == out.with_suffix(".onnx").resolve()
    assert load_controller(f"tiny-{algo}").path == out.with_suffix(".onnx").resolve()


def test_speed_estimate_without_reset(tmp_path: Path) -> None:
    """Without reset(speed_mm_s=...), the controller infers the speed from the progress rate."""
    from tactile_gym.rl.policies import PolicyController

    class Echo:
        def run(self, _names: list[str], feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
            return [feeds["obs"][:, 8:9].copy()]

    ctrl = PolicyController(
        "echo",
        tmp_path / "echo.onnx",
        {"policy": {"track_length_m": 0.3, "control_dt": 0.005}},
        Echo(),
    )
    obs = np.zeros(8, np.float32)
    assert ctrl(obs)[0] == pytest.approx(0.5)  # the default 50 mm/s before any motion
    step = 0.1 * 0.005 / 0.3  # 100 mm/s
    for k in range(1, 4):
        obs[6] = k * step
        v = ctrl(obs)[0]
    assert v * 100.0 == pytest.approx(100.0, rel=1e-4)
    obs[6] = 0.0  # a new episode: progress went back
    assert ctrl(obs)[0] == pytest.approx(0.5)


def test_unknown_policy_is_a_config_error() -> None:
    from tactile_gym.errors import ConfigError

    with pytest.raises(ConfigError, match="not a shipped policy"):
        load_controller("no-such-policy")
    with pytest.raises(ConfigError, match="no exported actor"):
        load_controller("/nonexistent/dir/x.onnx")


SHIPPED_NAMES = sorted(p.stem for p in SHIPPED.glob("*.onnx")) if SHIPPED.is_dir() else []


@pytest.mark.skipif(not SHIPPED_NAMES, reason="no shipped policies")
@pytest.mark.parametrize("name", SHIPPED_NAMES)
def test_shipped_policy(name: str) -> None:
    from tactile_gym.rl.evaluate import run_episode, score_trace

    onnx_path = SHIPPED / f"{name}.onnx"
    assert onnx_path.stat().st_size < 5 * 2**20
    meta = json.loads(onnx_path.with_suffix(".json").read_text())
    p = meta["policy"]
    assert name == p["algo"] + ("-residual" if p["action_mode"] == "residual" else "")
    # One training obs mode, or several joined by "+" (envs split over them: ft+oracle+ffpm_ewrc).
    assert set(p["obs_mode"].split("+")) <= {"ft", "oracle", "ffpm_ewrc"}
    assert p["obs_dim"] == OBS_DIM and p["onnx_max_abs_diff"] <= 1e-5
    for key in ("args", "hyperparams", "git_commit", "versions", "machine", "train"):
        assert key in meta
    ctrl = load_controller(name)
    trace = run_episode(ctrl, speed_pct=15.0, obs_mode="ft", seed=0)
    s = score_trace(trace)
    assert np.isfinite(s["rmse_n"]) and trace["steps"] > 50


def test_nut_timing() -> None:
    from tactile_gym.rl.policies import TIMING_CLIP_S, nut_timing

    # 300 mm track at 100 mm/s: 0.01 of progress is 30 ms.
    t = nut_timing([0.20, 0.25, 0.30, 0.99], 100.0, [0.26, 0.59], 0.3)
    np.testing.assert_allclose(t[0], [min(0.06 * 3.0, TIMING_CLIP_S), TIMING_CLIP_S])
    np.testing.assert_allclose(t[1], [0.03, TIMING_CLIP_S])
    np.testing.assert_allclose(t[2], [0.87, 0.12])
    np.testing.assert_allclose(t[3], [TIMING_CLIP_S, TIMING_CLIP_S])
    assert nut_timing([0.5], 100.0, [], 0.3).tolist() == [[TIMING_CLIP_S, TIMING_CLIP_S]]
    # Per-row starts with NaN padding.
    rows = nut_timing(
        [0.1, 0.1], [100.0, 100.0], np.array([[0.2, np.nan], [np.nan, np.nan]]), [0.3, 0.3]
    )
    np.testing.assert_allclose(rows, [[0.3, TIMING_CLIP_S], [TIMING_CLIP_S, TIMING_CLIP_S]])
    # A policy may record a longer clip (slow speeds spend seconds on a nut).
    np.testing.assert_allclose(
        nut_timing([0.30], 20.0, [0.26, 0.59], 0.3, clip_s=5.0), [[4.35, 0.6]]
    )
