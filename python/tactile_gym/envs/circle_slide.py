"""``tactile_gym/CircleSlide-v0``: the same task once around a 50 mm circle over both nuts."""

from __future__ import annotations

from tactile_gym.envs.args import EnvKwargs, Unpack
from tactile_gym.envs.nut_track import TactileForceEnv

__all__ = ["CircleSlideEnv"]


class CircleSlideEnv(TactileForceEnv):
    """
    ## Description

    :class:`TactileForceEnv` on the paper's second path: once around a circle of 50 mm radius
    about the plate's centre, counter-clockwise from its -y point (314 mm, 15.7 s at 20 mm/s).
    The two nuts, at (-50, 0) and (50, 0) mm, lie on the circle. The tangential force turns with
    the path, so ``force_x_n`` and ``force_y_n`` both carry friction.

    Everything else (action and observation spaces, rewards, episode end, arguments) is as in
    :class:`TactileForceEnv`; ``track`` defaults to ``"circle"``.

    ## Version History

    - v0: Initial version.
    """

    def __init__(self, **kwargs: Unpack[EnvKwargs]) -> None:
        kwargs.setdefault("track", "circle")
        super().__init__(**kwargs)
