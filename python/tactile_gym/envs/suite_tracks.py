"""Episodes drawn from a benchmark split: ``suite_split="nut_track_v1:train"`` makes every reset
play one of the split's tracks (path, speed, nuts, plate, sensor unit) exactly as the suite
defines it, in the single env and in the natively batched vector env alike. That is what lets
SB3 and RLlib train on the benchmark's train split at the vector env's speed, where a Python
env per track (``benchmarks.training.SuiteTrackEnv``) steps one env at a time."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from tactile_gym.config import deep_merge
from tactile_gym.errors import ConfigError, config_error

__all__ = ["SuiteTracks", "TRACK_OF_ENV_ID"]

#: The ``track`` argument each of the suite's env ids stands for.
TRACK_OF_ENV_ID = {"tactile_gym/NutTrack-v0": "line", "tactile_gym/CircleSlide-v0": "circle"}
#: The arguments a suite track sets; the env's own values of these are not used.
TRACK_ARGUMENTS = ("speed_pct", "speed_mm_s", "desired_force_n", "track", "nut_positions_m")


@dataclass(frozen=True)
class SuiteTracks:
    """The tracks of one split and the env's other arguments (observation, action, ``config``
    overrides such as reward shaping, which are merged over each track's config)."""

    version: str
    split: str
    #: The env's resolved keyword arguments.
    base: Mapping[str, Any] = field(repr=False)
    suite: Any = field(repr=False, compare=False, default=None)
    #: Each speed band's chance at a reset (``suite_band_weights``, normalised), or None for
    #: every track of the split equally often.
    band_p: tuple[float, ...] | None = None

    @classmethod
    def parse(cls, value: object, base: Mapping[str, Any]) -> SuiteTracks:
        """``"VERSION:SPLIT"`` checked: a known suite and one of its splits."""
        from tactile_gym.benchmarks.suite import SPLITS, load_suite

        if not isinstance(value, str) or value.count(":") != 1:
            raise config_error(
                "suite_split", f"{value!r}: expected 'VERSION:SPLIT', e.g. 'nut_track_v1:train'"
            )
        version, split = value.split(":")
        if split not in SPLITS:
            raise config_error("suite_split", f"split {split!r} is not one of {list(SPLITS)}")
        if split != "train":
            use = "reporting" if split == "test" else "checkpoint and hyperparameter selection"
            raise config_error(
                "suite_split", f"the {split} split is for {use} only: train on 'train'"
            )
        try:
            suite = load_suite(version)
        except ConfigError as err:
            raise config_error("suite_split", str(err)) from None
        band_p = suite.band_weights(base.get("suite_band_weights"), "suite_band_weights")
        return cls(version, split, dict(base), suite, None if band_p is None else tuple(band_p))

    def draw(self, rng: np.random.Generator) -> tuple[dict[str, Any], np.random.Generator]:
        """One reset: the env's keyword arguments for a track drawn with ``rng``, and the
        generator of its episode (the env draws the Rust seed from it). Both are what
        ``SuiteTrackEnv`` gives for the same draw: a track from ``rng`` (``Suite.draw_seed``,
        with the band weights if any), then the env's reset with the track's episode seed."""
        track = self.suite.track(self.suite.draw_seed(self.split, rng, self.band_p), self.split)
        own = dict(track.env_kwargs)
        kwargs = {
            **self.base,
            **{name: None for name in TRACK_ARGUMENTS if name != "track"},
            "speed_mm_s": own.pop("speed_mm_s"),
            "desired_force_n": own.pop("desired_force_n", self.suite.desired_force_n),
            "track": TRACK_OF_ENV_ID[track.env_id],
            "config": deep_merge(own.pop("config", None) or {}, self.base.get("config") or {}),
        }
        if own:
            raise config_error("suite_split", f"track arguments {sorted(own)} are not supported")
        episode_rng, _ = seeding.np_random(track.episode_seed)
        return kwargs, episode_rng
