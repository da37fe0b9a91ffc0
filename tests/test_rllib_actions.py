"""RLlib runs send the policy's sampled actions to the env unclipped
(``normalize_actions=False`` in ``distributed.rllib_config``): that is only the same run as
RLlib's clipping if the native vector env clips actions to its Box(-1, 1) itself."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import tactile_gym  # noqa: F401  (registers the ids)


def _rollout(actions: np.ndarray) -> list[np.ndarray]:
    env = gym.make_vec(
        "tactile_gym/NutTrack-v0", 2, vectorization_mode="vector_entry_point",
        obs_mode="ft", action_mode="residual", domain_randomization=True, threads=1,
    )  # fmt: skip
    obs, _ = env.reset(seed=5)
    out = [obs]
    for a in actions:
        obs, reward, *_ = env.step(a)
        out += [obs, reward]
    env.close()
    return out


def test_the_vector_env_clips_actions_as_rllib_would() -> None:
    single = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft", action_mode="residual")
    assert single.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    single.close()
    rng = np.random.default_rng(0)
    wide = rng.normal(0.0, 3.0, (60, 2, 1)).astype(np.float32)
    assert np.abs(wide).max() > 1.5, "some actions lie outside [-1, 1]"
    clipped = np.clip(wide, -1.0, 1.0)
    for a, b in zip(_rollout(wide), _rollout(clipped), strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(_rollout(clipped)[-1], _rollout(clipped * 0.5)[-1])
