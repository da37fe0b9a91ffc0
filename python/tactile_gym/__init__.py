"""tactile_gym: a simulated TacTip sliding over a rough plate with nut obstacles, as Gymnasium
environments for benchmarking force controllers and RL policies on holding a desired force.

Importing the package registers the environments (lazily: nothing heavy is imported until an
env is made)::

    import gymnasium as gym
    import tactile_gym  # noqa: F401

    env = gym.make("tactile_gym/NutTrack-v0", speed_pct=5, obs_mode="ft")
    venv = gym.make_vec(
        "tactile_gym/NutTrack-v0", num_envs=8, vectorization_mode="vector_entry_point"
    )

The environment needs only numpy and gymnasium; training code needs the ``[train]`` extra.
"""

from __future__ import annotations

from typing import Any

from gymnasium.envs.registration import register, registry

from tactile_gym._core import __version__
from tactile_gym.errors import (
    ActionError,
    ConfigError,
    ModelError,
    OutOfMemoryError,
    StateError,
    TactileGymError,
)

__all__ = [
    "ENV_IDS",
    "ActionError",
    "CircleSlideEnv",
    "CircleSlideVectorEnv",
    "DomainRandomization",
    "TactileForceEnv",
    "TactileForceVectorEnv",
    "ConfigError",
    "ModelError",
    "OutOfMemoryError",
    "StateError",
    "TactileGymError",
    "__version__",
]

#: Registered ids, each with a single-env and a natively batched vector entry point.
ENV_IDS = ("tactile_gym/NutTrack-v0", "tactile_gym/CircleSlide-v0")


def _register() -> None:
    # The track truncates itself at its end, which depends on the speed: no max_episode_steps.
    specs: dict[str, tuple[str, dict[str, Any]]] = {
        "tactile_gym/NutTrack-v0": ("tactile_gym.envs.nut_track:TactileForceEnv", {}),
        "tactile_gym/CircleSlide-v0": ("tactile_gym.envs.circle_slide:CircleSlideEnv", {}),
    }
    vector = {
        "tactile_gym/NutTrack-v0": "tactile_gym.vector:TactileForceVectorEnv",
        "tactile_gym/CircleSlide-v0": "tactile_gym.vector:CircleSlideVectorEnv",
    }
    for env_id, (entry_point, kwargs) in specs.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=vector[env_id],
            max_episode_steps=None,
            kwargs=kwargs,
        )


_register()

# The classes, imported on first use so that `import tactile_gym` stays light.
_LAZY = {
    "TactileForceEnv": "tactile_gym.envs.nut_track",
    "CircleSlideEnv": "tactile_gym.envs.circle_slide",
    "TactileForceVectorEnv": "tactile_gym.vector",
    "CircleSlideVectorEnv": "tactile_gym.vector",
    "DomainRandomization": "tactile_gym.config",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tactile_gym' has no attribute {name!r}")
