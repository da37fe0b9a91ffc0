"""The single-env classes: ``TactileForceEnv`` (linear track with two nuts) and
``CircleSlideEnv`` (a 50 mm circle)."""

from tactile_gym.envs.circle_slide import CircleSlideEnv
from tactile_gym.envs.nut_track import TactileForceEnv

__all__ = ["CircleSlideEnv", "TactileForceEnv"]
