"""Learned policies are v2 policy cards: ``train-policy`` trains on the observation only (frame
stacking in ``FrameStackObservation``'s order) and writes a card that ``load_controller``,
``tactile-gym run`` and the benchmark runner accept; its ONNX actor acts exactly like the SB3
policy + VecNormalize (stacked statistics folded in); v1 cards (nut timing) are refused."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from tactile_gym.errors import ConfigError
from tactile_gym.rl.policies import list_policies, load_controller

pytest.importorskip("stable_baselines3")
pytest.importorskip("onnx")

HP = """tactile_gym/NutTrack-v0:
  n_envs: 4
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]))"
"""


class _Counter(gym.Env[np.ndarray, np.ndarray]):
    """Observation (episode, step, 0): episodes of 4 steps, so stacks cross episode ends."""

    observation_space = gym.spaces.Box(-1e3, 1e3, (3,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self) -> None:
        self.episode, self.t = -1, 0

    def _obs(self) -> np.ndarray:
        return np.array([self.episode, self.t, 0.0], np.float32)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        self.episode, self.t = self.episode + 1, 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        return self._obs(), 0.0, self.t >= 4, False, {}


def test_frame_stack_is_frame_stack_observation_flattened() -> None:
    """Training's ``FrameStack`` gives what the card's loop (FrameStackObservation + flatten)
    gives, oldest frame first, reset padding and terminal observations included."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from tactile_gym.rl.vec import FrameStack

    venv = FrameStack(DummyVecEnv([_Counter]), 3)
    ref = gym.wrappers.FlattenObservation(gym.wrappers.FrameStackObservation(_Counter(), 3))
    assert venv.observation_space.shape == ref.observation_space.shape == (9,)
    got, (want, _) = venv.reset(), ref.reset()
    np.testing.assert_array_equal(got[0], want)
    for _ in range(10):
        got, _, dones, infos = venv.step(np.zeros((1, 1), np.float32))
        want, _, terminated, _, _ = ref.step(np.zeros(1, np.float32))
        if dones[0]:
            assert terminated
            np.testing.assert_array_equal(infos[0]["terminal_observation"], want)
            want, _ = ref.reset()
        np.testing.assert_array_equal(got[0], want)
    # Oldest first: the newest frame is the last 3 entries.
    assert got[0][-2] >= got[0][-5]


def test_stacked_statistics_fold() -> None:
    from tactile_gym.rl.export import _stacked

    np.testing.assert_array_equal(_stacked([1.0, 2.0], 6), [1, 2, 1, 2, 1, 2])
    np.testing.assert_array_equal(_stacked(np.arange(6.0), 6), np.arange(6.0))
    with pytest.raises(ValueError, match="4 entries for 6"):
        _stacked(np.zeros(4), 6)


@pytest.fixture(scope="module")
def tiny_card(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A tiny residual PPO on oracle, frame stack 3, one evaluation on 4 validation tracks."""
    from tactile_gym.rl.train import train

    tmp = tmp_path_factory.mktemp("tiny")
    hp = tmp / "ppo.yml"
    hp.write_text(HP)
    out = tmp / "policies" / "tiny-fs3"
    rec = train(
        "ppo",
        "NutTrack-v0",
        "oracle",
        "residual",
        256,
        0,
        out,
        hyperparams=hp,
        eval_freq=256,
        tensorboard_log=None,
        progress=False,
        run_dir=tmp / "run",
        frame_stack=3,
        validation_tracks=4,
        residual_velocity_m_s=0.05,
    )
    return out.with_suffix(".json"), rec


def test_train_policy_writes_a_v2_card(tiny_card: tuple[Path, dict[str, Any]]) -> None:
    from tactile_gym.benchmarks.entrants import load_card

    card_path, rec = tiny_card
    meta = json.loads(card_path.read_text())
    assert meta == json.loads(json.dumps(rec, default=str))
    pol = meta["policy"]
    assert meta["format_version"] == 2 and pol["frame_stack"] == 3
    assert pol["env_kwargs"] == {
        "obs_mode": "oracle",
        "action_mode": "residual",
        "config": {"task": {"residual_velocity_m_s": 0.05}},
    }
    text = json.dumps(meta)
    assert "nut_timing" not in text and "timing_clip" not in text and "nut_regions" not in text
    card = load_card(card_path)
    assert card.frame_stack == 3 and card.onnx_path.is_file()
    ev = meta["training"]["evaluations"]
    assert "validation tracks" in ev["ranked_on"] and "never the test split" in ev["ranked_on"]
    (entry,) = ev["history"]
    assert len(entry["per_track"]) == 4
    assert all(r["track_id"].startswith("validation-") for r in entry["per_track"])
    assert meta["training"]["export"]["max_abs_diff"] <= 1e-5


def test_onnx_actor_matches_sb3_on_stacked_observations(
    tiny_card: tuple[Path, dict[str, Any]],
) -> None:
    """The card's actor on FrameStackObservation's flattened observation is SB3's policy on
    VecNormalize's normalisation of the stack (statistics of the stacked shape folded in)."""
    from stable_baselines3 import PPO

    from tactile_gym.rl import checkpoint as C

    card_path, _ = tiny_card
    stem = card_path.with_suffix("")
    model = PPO.load(str(stem.with_suffix(".zip")), device="cpu")
    stats = C.read_norm_stats(C.stats_path(stem))
    assert stats.obs_rms.mean.shape == (24,) and not np.allclose(stats.obs_rms.mean, 0.0)
    ctrl = load_controller(card_path)
    env = ctrl.make_env(speed_pct=10.0)
    obs, _ = env.reset(seed=4)
    rows = []
    for _ in range(60):
        flat = np.asarray(obs, np.float32).reshape(1, -1)
        rows.append(flat[0])
        obs, _, term, trunc, _ = env.step(ctrl(obs))
        assert not (term or trunc)
    env.close()
    x = np.stack(rows)
    expected, _ = model.predict(stats.normalize_obs(x), deterministic=True)
    got = np.stack([ctrl(r.reshape(3, 8)) for r in x])
    np.testing.assert_allclose(got, np.clip(expected, -1, 1), atol=1e-5, rtol=0)


def test_card_runs_in_load_controller_runner_and_cli(
    tiny_card: tuple[Path, dict[str, Any]], monkeypatch: pytest.MonkeyPatch
) -> None:
    from tactile_gym.benchmarks import load_suite
    from tactile_gym.benchmarks.entrants import resolve_entrant
    from tactile_gym.benchmarks.runner import run_episode
    from tactile_gym.rl.evaluate import policy_trace

    card_path, _ = tiny_card
    monkeypatch.setenv("TACTILE_GYM_POLICY_DIR", str(card_path.parent))
    assert list_policies()["tiny-fs3"] == card_path.resolve()
    ctrl = load_controller("tiny-fs3")
    assert (ctrl.obs_mode, ctrl.action_mode, ctrl.frame_stack) == ("oracle", "residual", 3)
    track = load_suite().tracks("validation", count=4)[3]
    res = run_episode(resolve_entrant("tiny-fs3", "ft"), track)
    assert res.obs_mode == "oracle" and np.isfinite(res.scores["rmse_track_n"])
    trace = policy_trace(ctrl, seed=1, speed_pct=15.0)
    assert trace["steps"] > 50 and trace["engine"] == "onnx"
    with pytest.raises(ConfigError, match="runs on obs 'oracle'"):
        policy_trace(ctrl, seed=1, obs_mode="ft", speed_pct=15.0)
    cli = [sys.executable, "-m", "tactile_gym", "run", "--speed-pct", "15", "--json"]
    proc = subprocess.run(
        [*cli, "--controller", "tiny-fs3"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    assert record["obs"] == "oracle" and record["speed_mm_s"] == 150.0
    proc = subprocess.run(
        [*cli, "--controller", str(card_path), "--obs", "ft"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and "runs on obs 'oracle'" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def _v1_card(folder: Path, name: str = "old-ppo") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    card = folder / f"{name}.json"
    policy = {"algo": "ppo", "action_mode": "residual", "obs_mode": "ft", "obs_dim": 11}
    card.write_text(json.dumps({"policy": {**policy, "features": "state8+speed+nut_timing"}}))
    card.with_suffix(".onnx").write_bytes(b"not used")
    return card


def test_v1_card_is_refused_naming_what_is_missing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    card = _v1_card(tmp_path / "pol")
    for spec in (card, card.with_suffix(".onnx")):
        with pytest.raises(ConfigError) as err:
            load_controller(spec)
        msg = str(err.value)
        assert "v1 card" in msg and "env_id, env_kwargs, frame_stack" in msg
        assert "tactile-gym train-baseline" in msg and str(card) in msg
        assert err.value.field == "controller"
    monkeypatch.setenv("TACTILE_GYM_POLICY_DIR", str(card.parent))
    assert "old-ppo" not in list_policies()


def test_unknown_policy_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="not a shipped policy"):
        load_controller("no-such-policy")
    with pytest.raises(ConfigError, match="no policy card at"):
        load_controller("/nonexistent/dir/x.onnx")


def test_timing_clip_in_hyperparams_is_refused(tmp_path: Path) -> None:
    from tactile_gym.rl.train import train

    hp = tmp_path / "ppo.yml"
    hp.write_text(HP + "  timing_clip_s: 1.0\n")
    with pytest.raises(ConfigError, match="timing_clip_s is gone"):
        train("ppo", out=tmp_path / "x", hyperparams=hp, tensorboard_log=None, progress=False)


def test_v1_card_in_the_cli_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tactile_gym.cli import main

    card = _v1_card(tmp_path / "pol")
    assert main(["run", "--controller", str(card)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "v1 card" in err and "train-baseline" in err


def test_train_policy_cli_writes_a_card(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from tactile_gym.commands.train_policy import main

    monkeypatch.chdir(tmp_path)  # its checkpoints go to ./runs/NAME

    hp = tmp_path / "sac.yml"
    hp.write_text(
        "tactile_gym/NutTrack-v0:\n  n_envs: 2\n  policy: 'MlpPolicy'\n"
        "  normalize: \"{'norm_obs': True, 'norm_reward': False}\"\n  learning_starts: 32\n"
        '  batch_size: 32\n  policy_kwargs: "dict(net_arch=[16])"\n'
    )
    out = tmp_path / "pol" / "tiny-sac"
    args = ["--algo", "sac", "--obs", "ft", "--timesteps", "64", "--hyperparams", str(hp)]
    args += ["--frame-stack", "2", "--eval-freq", "10000000", "--out", str(out)]
    args += ["--tensorboard-log", str(tmp_path / "tb"), "--no-progress"]
    args += ["--suite-split", "nut_track_v1:train"]
    assert main(args) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "frame stack 2" in printed and "checkpoints in runs/tiny-sac/" in printed
    train_section = json.loads(out.with_suffix(".json").read_text())["training"]["train"]
    assert train_section["run_dir"] == "runs/tiny-sac"
    first = (tmp_path / "runs" / "tiny-sac" / "last_model.zip").read_bytes()
    # the same name again: a new folder, the first run's checkpoint kept as it was
    assert main(args) == 0, capsys.readouterr().err
    assert "checkpoints in runs/tiny-sac-2/" in capsys.readouterr().out
    assert json.loads(out.with_suffix(".json").read_text())["training"]["train"]["run_dir"] == (
        "runs/tiny-sac-2"
    )
    assert (tmp_path / "runs" / "tiny-sac" / "last_model.zip").read_bytes() == first
    assert (tmp_path / "runs" / "tiny-sac-2" / "last_model.zip").is_file()
    train_section = json.loads(out.with_suffix(".json").read_text())["training"]["train"]
    assert train_section["trained_on"] == "the tracks of the benchmark split nut_track_v1:train"
    assert train_section["env_kwargs"]["suite_split"] == "nut_track_v1:train"
    ctrl = load_controller(out.with_suffix(".json"))
    assert (ctrl.algo, ctrl.obs_mode, ctrl.action_mode, ctrl.frame_stack) == (
        "sac",
        "ft",
        "velocity",
        2,
    )
