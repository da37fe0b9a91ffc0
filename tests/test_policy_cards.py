"""Policy cards run in a user's own loop: ``gymnasium.make`` with the card's ``env_kwargs``,
``FrameStackObservation`` when ``frame_stack`` > 1, and onnxruntime on the flattened
observation; nothing from tactile_gym's benchmark code. Also: a tiny training run writes a card
that this loop runs, trained on train tracks and selected on validation tracks."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import onnxruntime as ort
import pytest

import tactile_gym  # noqa: F401  (registers the ids)
from tactile_gym.shipped import shipped_models_dir


def _v2_cards(folder: Path) -> list[Path]:
    cards = []
    for p in sorted(folder.glob("*.json")):
        pol = json.loads(p.read_text()).get("policy", {})
        if {"env_id", "env_kwargs", "frame_stack"} <= set(pol):
            cards.append(p)
    return cards


def _run_card(card: Path, steps: int = 200) -> dict[str, Any]:
    pol = json.loads(card.read_text())["policy"]
    env = gym.make(pol["env_id"], **pol["env_kwargs"])
    if pol["frame_stack"] > 1:
        env = gym.wrappers.FrameStackObservation(env, pol["frame_stack"])
    sess = ort.InferenceSession(str(card.with_suffix(".onnx")), providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    obs, info = env.reset(seed=0)
    for _ in range(steps):
        # The card format: one float32 input per Dict key (named by it), else "obs"; flattened.
        parts = obs if isinstance(obs, dict) else {"obs": obs}
        assert sorted(parts) == sorted(names)
        feeds = {k: np.asarray(parts[k], np.float32).reshape(1, -1) for k in names}
        action = sess.run(None, feeds)[0][0]
        assert env.action_space.contains(np.clip(action, -1, 1).astype(np.float32))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return info


@pytest.mark.parametrize("card", _v2_cards(shipped_models_dir() / "policies"), ids=lambda p: p.stem)
def test_every_shipped_card_runs_in_a_plain_loop(card: Path) -> None:
    info = _run_card(card)
    assert np.isfinite(info["force_true"]).all()


@pytest.mark.parametrize(
    "vector_env, obs_mode, frame_stack",
    [("native", "oracle", 2), ("python", "oracle", 2), ("native", "image", 1)],
)
def test_a_trained_baseline_card_runs_in_a_plain_loop(
    tmp_path: Path, vector_env: str, obs_mode: str, frame_stack: int
) -> None:
    pytest.importorskip("stable_baselines3")
    from tactile_gym.benchmarks.training import BaselineSpec, train_baseline

    spec = BaselineSpec(
        name="tiny",
        vector_env=vector_env,
        obs_mode=obs_mode,
        timesteps=256,
        n_envs=2,
        frame_stack=frame_stack,
        checkpoints=2,
        validation_tracks=4,
        hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        # Training-only draws and shaping: recorded in the card, not in what the policy sees.
        band_weights=None if obs_mode == "image" else {"2": 2, "5": 5, "10": 10, "15": 15},
        overshoot_penalty=0.0 if obs_mode == "image" else 0.5,
    )
    card = train_baseline(spec, tmp_path / "tiny", jobs=1)
    meta = json.loads(card.read_text())
    assert meta["training"]["spec"]["band_weights"] == spec.band_weights
    assert meta["training"]["spec"]["overshoot_penalty"] == spec.overshoot_penalty
    assert "suite_band_weights" not in meta["policy"]["env_kwargs"]
    assert meta["policy"]["frame_stack"] == frame_stack
    assert meta["policy"]["env_kwargs"]["obs_mode"] == obs_mode
    assert meta["training"]["trained_on"] == "train split"
    rows = meta["training"]["validation"]
    assert len(rows) == 2 and meta["training"]["selected"] in rows
    assert meta["training"]["selected"]["val_rmse_track_n"] == min(
        r["val_rmse_track_n"] for r in rows
    )
    info = _run_card(card, steps=50)
    assert np.isfinite(info["force_true"]).all()


@pytest.mark.parametrize("vector_env", ["native", "python"])
def test_the_overshoot_penalty_shapes_the_training_reward(vector_env: str) -> None:
    pytest.importorskip("stable_baselines3")
    from tactile_gym.benchmarks.training import BaselineSpec, _train_env
    from tactile_gym.rl.vec import OvershootPenalty

    def chain(env: object) -> list[object]:
        out = [env]
        while hasattr(out[-1], "venv"):
            out.append(out[-1].venv)  # type: ignore[attr-defined]
        return out

    for weight, wrapped in ((0.0, False), (0.5, True)):
        spec = BaselineSpec(name="x", vector_env=vector_env, n_envs=2, overshoot_penalty=weight)
        venv = _train_env(spec)
        shaping = [e for e in chain(venv) if isinstance(e, OvershootPenalty)]
        assert bool(shaping) == wrapped
        assert all(e.weight == weight for e in shaping)
        venv.close()


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"vector_env": "subproc"}, "vector_env"),
        ({"obs_mode": "image", "frame_stack": 4}, "frame_stack"),
        ({"band_weights": {"2": 1.0, "15": 1.0}}, "band_weights"),
        ({"overshoot_penalty": -1.0}, "overshoot_penalty"),
        ({"overshoot_penalty": float("nan")}, "overshoot_penalty"),
    ],
)
def test_a_bad_baseline_spec_is_a_config_error(tmp_path: Path, changes: dict, field: str) -> None:
    pytest.importorskip("stable_baselines3")
    from tactile_gym.benchmarks.training import BaselineSpec, train_baseline
    from tactile_gym.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        train_baseline(BaselineSpec(name="x", **changes), tmp_path / "x")
    assert err.value.field == field
    assert not list(tmp_path.iterdir())
