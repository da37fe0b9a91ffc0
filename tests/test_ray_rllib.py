"""``train-policy --engine rllib``: a short RLlib PPO run with 2 env runners on a local Ray,
each runner stepping the native Rust vector env (the env creator imports tactile_gym in the
workers: the user never does), writes a policy card + ONNX actor that the benchmark runs, and
RLlib's checkpoint for resuming; bad options are one line and exit status 2."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.rllib") is None:
    pytest.skip("needs the [ray] extra (ray[rllib])", allow_module_level=True)

from tactile_gym.benchmarks import load_suite, select_tracks  # noqa: E402
from tactile_gym.benchmarks.entrants import card_entrant, load_card  # noqa: E402
from tactile_gym.benchmarks.runner import run_episodes  # noqa: E402

pytestmark = pytest.mark.ray

_HYPERPARAMS = """\
tactile_gym/NutTrack-v0:
  n_steps: 128
  batch_size: 128
  n_epochs: 1
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: lin_3e-4
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=dict(pi=[32, 32], vf=[32, 32]))"
  env_kwargs:
    config: {task: {safety_penalty: 200.0}}
train-policy:
  tactile_gym/NutTrack-v0:
    speed_strata_mm_s: [[40, 80], [80, 150]]
"""


def _train_policy(cwd: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tactile_gym", "train-policy", "--engine", "rllib", *extra],
        capture_output=True, text=True, timeout=280, cwd=cwd,
    )  # fmt: skip


def _assert_actor_is_rllibs_deterministic_policy(checkpoint: Path, onnx_path: Path) -> Any:
    """The ONNX actor against RLlib's own pieces from the checkpoint: its MeanStdFilter
    (without updating), its RLModule and its action distribution's deterministic action."""
    import pickle
    import warnings

    import gymnasium as gym
    import numpy as np
    import onnxruntime as ort
    import torch
    import tree

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # RLlib's own deprecation notices
        from ray.rllib.core.rl_module.rl_module import RLModule
        from ray.rllib.utils.filter import MeanStdFilter, RunningStat

        module = RLModule.from_checkpoint(
            str(checkpoint.resolve() / "learner_group/learner/rl_module/default_policy")
        )
    state_file = checkpoint / "env_runner/env_to_module_connector/BatchedMeanStdFilter/state.pkl"
    state = next(iter(pickle.loads(state_file.read_bytes()).values()))  # a file we wrote
    f = MeanStdFilter(state["shape"], clip=state["clip_by_value"])
    f.running_stats = tree.unflatten_as(
        f.shape, [RunningStat.from_state(s) for s in state["running_stats"]]
    )
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft", action_mode="residual")
    obs, _ = env.reset(seed=3)
    rows = []
    for _ in range(100):
        rows.append(obs)
        obs, *_ = env.step(env.action_space.sample())
    raw = np.stack(rows).astype(np.float32)
    filtered = np.stack([f(x, update=False) for x in raw]).astype(np.float32)
    with torch.no_grad():
        logits = module._forward_inference({"obs": torch.as_tensor(filtered)})
        dist = module.get_inference_action_dist_cls().from_logits(logits["action_dist_inputs"])
        expected = np.clip(dist.to_deterministic().sample().numpy(), -1.0, 1.0)
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    got = session.run(["action"], {"obs": raw})[0]
    np.testing.assert_allclose(got, expected, atol=1e-5)
    assert float(np.ptp(expected)) > 0, "the actions vary, so the comparison compared something"
    return module


@pytest.mark.timeout(300)
def test_rllib_ppo_on_two_env_runners_writes_a_card_the_benchmark_runs(tmp_path: Path) -> None:
    (tmp_path / "hp.yml").write_text(_HYPERPARAMS)
    proc = _train_policy(
        tmp_path, "--algo", "ppo", "--obs", "ft", "--action-mode", "residual",
        "--timesteps", "1024", "--hyperparams", "hp.yml", "--num-env-runners", "2",
        "--num-envs-per-runner", "2", "--out", "pol", "--no-progress",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    card = json.loads((tmp_path / "pol.json").read_text())
    train = card["training"]["train"]
    assert train["engine"] == "rllib" and train["num_env_runners"] == 2
    assert train["timesteps"] >= 1024 and train["iterations"] >= 2
    assert train["env_config"]["randomization"]["speed_mm_s"] == [40.0, 150.0]
    exported = card["training"]["export"]
    assert exported["max_abs_diff"] <= 1e-5
    # normalize.norm_obs: the (batched) MeanStdFilter ran, its statistics are in the actor.
    obs_filter = exported["obs_filter"]
    assert len(obs_filter["mean"]) == 8 and obs_filter["clip"] == 10.0
    assert all(s > 0 for s in obs_filter["std"]) and any(m != 0 for m in obs_filter["mean"])
    checkpoint = tmp_path / "runs" / "pol" / "rllib_checkpoint"
    assert checkpoint.is_dir() and exported["rllib_checkpoint"] == "runs/pol/rllib_checkpoint"
    assert "RLlib checkpoint in runs/pol/rllib_checkpoint/" in proc.stdout
    module = _assert_actor_is_rllibs_deterministic_policy(checkpoint, tmp_path / "pol.onnx")
    # As SB3's MlpPolicy: its own value network, and the log-std starting at log_std_init (the
    # head's log-std bias; 1,024 steps at lr <= 3e-4 move it a little).
    assert module.encoder.critic_encoder is not None
    import torch

    last = [m for m in module.pi.modules() if isinstance(m, torch.nn.Linear)][-1]
    assert abs(float(last.bias.detach()[1]) + 1.0) < 0.1
    policy = load_card(tmp_path / "pol.json")
    assert policy.env_kwargs["action_mode"] == "residual"
    tracks = select_tracks(load_suite("nut_track_v1"), "validation", 1, 0)[3:]
    (result,) = run_episodes([card_entrant(policy)], tracks, jobs=1, progress=False)
    assert result.scores["rmse_track_n"] is not None and result.scores["track_done"] > 0


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--algo", "td3"], "--engine rllib trains"),
        (["--algo", "ppo", "--frame-stack", "4"], "--frame-stack: SB3-only"),
        (["--algo", "ppo", "--obs", "ft,oracle"], "one observation mode"),
        (["--algo", "ppo", "--address", "127.0.0.1:9"], "cannot reach the Ray cluster"),
        (
            ["--algo", "ppo", "--action-mode", "residual", "--residual-velocity-m-s", "-5"],
            "residual_velocity_m_s",
        ),
    ],
)
def test_bad_rllib_options_are_one_line_and_exit_2(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    options: list[str],
    message: str,
) -> None:
    from tactile_gym.cli import main

    monkeypatch.chdir(tmp_path)
    code = main(["train-policy", "--engine", "rllib", *options, "--out", "pol"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert not (tmp_path / "pol.json").exists() and not (tmp_path / "runs").exists()


def test_a_config_rllib_refuses_is_one_line_before_ray_starts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from tactile_gym.cli import main

    (tmp_path / "bad.yml").write_text("tactile_gym/NutTrack-v0: {n_steps: 64, ent_coef: -0.5}\n")
    monkeypatch.chdir(tmp_path)
    code = main(
        ["train-policy", "--engine", "rllib", "--algo", "ppo", "--hyperparams", "bad.yml",
         "--out", "pol", "--num-env-runners", "1", "--num-envs-per-runner", "1"]
    )  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "RLlib refused the config" in err[0] and "entropy_coeff" in err[0]
    assert not (tmp_path / "runs").exists() and not (tmp_path / "pol.json").exists()
