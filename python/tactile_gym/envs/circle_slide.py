"""``tactile_gym/CircleSlide-v0``: the same task once around a 50 mm circle over both nuts."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from tactile_gym.config import DomainRandomization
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

    def __init__(
        self,
        speed_pct: float | None = None,
        speed_mm_s: float | None = None,
        desired_force_n: float = 2.0,
        obs_mode: str = "oracle",
        action_mode: str = "velocity",
        render_mode: str | None = None,
        roughness_rms_m: float | None = None,
        nut_positions_m: Sequence[Sequence[float]] | None = None,
        domain_randomization: bool = False,
        randomization: DomainRandomization | None = None,
        frames: int = 4,
        tactile_layout: str = "frames",
        config: Mapping[str, Any] | None = None,
        track: str = "circle",
        ffpm_model: str | os.PathLike[str] | None = None,
        ewrc: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(
            speed_pct=speed_pct,
            speed_mm_s=speed_mm_s,
            desired_force_n=desired_force_n,
            obs_mode=obs_mode,
            action_mode=action_mode,
            render_mode=render_mode,
            roughness_rms_m=roughness_rms_m,
            nut_positions_m=nut_positions_m,
            domain_randomization=domain_randomization,
            randomization=randomization,
            frames=frames,
            tactile_layout=tactile_layout,
            config=config,
            track=track,
            ffpm_model=ffpm_model,
            ewrc=ewrc,
        )
