"""Gymnasium's and SB3's env checkers pass, without a warning, for every id and observation mode."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import tactile_gym


def test_ids_are_registered_lazily() -> None:
    for env_id in tactile_gym.ENV_IDS:
        spec = gym.spec(env_id)
        assert isinstance(spec.entry_point, str) and spec.entry_point.startswith(
            "tactile_gym.envs."
        )
        assert isinstance(spec.vector_entry_point, str) and spec.vector_entry_point.startswith(
            "tactile_gym.vector:"
        )
        assert spec.max_episode_steps is None


def test_gymnasium_check_env(env_id: str, obs_mode: str) -> None:
    env = gym.make(env_id, obs_mode=obs_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Also checks render(): the spec re-makes the env with render_mode="rgb_array".
        check_env(env.unwrapped)
    env.close()


def test_sb3_check_env(env_id: str, obs_mode: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    # SB3 takes images as (C, H, W): the frame stack goes on the channel axis.
    kwargs = {"tactile_layout": "channels"} if obs_mode == "image" else {}
    env = gym.make(env_id, obs_mode=obs_mode, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True, skip_render_check=False)
    env.close()


def test_sb3_warns_on_the_default_4d_frame_stack() -> None:
    """The (T, 3, H, W) layout is not an SB3 image: its checker says so (hence "channels")."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="image")
    assert env.observation_space["tactile"].shape == (4, 3, 64, 64)
    with pytest.warns(UserWarning, match="unconventional shape"):
        sb3_check_env(env.unwrapped, warn=True)


def test_spaces(obs_mode: str) -> None:
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode=obs_mode, frames=3)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), dtype="float32")
    state = obs["state"] if obs_mode == "image" else obs
    assert state.shape == (8,) and state.dtype.name == "float32"
    if obs_mode == "image":
        assert obs["tactile"].shape == (3, 3, 64, 64) and obs["tactile"].dtype.name == "uint8"
        # At reset every slot of the stack holds the reset frame.
        assert (obs["tactile"] == obs["tactile"][0]).all()
    for key in (
        "force_true",
        "force_estimate",
        "progress",
        "reward_tracking",
        "reward_contact_loss",
        "reward_safety",
        "reward_unfinished",
    ):
        assert key in info
    assert info["force_true"].shape == (3,) and info["force_estimate"].shape == (3,)


def test_import_is_light_and_classes_load_on_use() -> None:
    import subprocess
    import sys

    code = (
        "import sys, tactile_gym; heavy = [m for m in ('tactile_gym.envs.nut_track', "
        "'tactile_gym.vector', 'matplotlib') if m in sys.modules]; assert not heavy, heavy; "
        "from tactile_gym.envs import TactileForceEnv; "
        "assert tactile_gym.TactileForceEnv is TactileForceEnv; print('ok')"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
