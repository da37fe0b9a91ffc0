"""tactile_gym.forwarding: the read-only attributes the envs and policy controllers show."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import pytest

import tactile_gym  # noqa: F401  (registers the envs)
from tactile_gym.forwarding import Forwarded


@dataclass
class _Params:
    mode: str


class _Shows:
    mode = Forwarded[str]("params")

    def __init__(self, params: _Params) -> None:
        self.params = params


def test_reads_through_and_follows_the_holder() -> None:
    shows = _Shows(_Params("ft"))
    assert shows.mode == "ft"
    shows.params = _Params("oracle")
    assert shows.mode == "oracle"
    assert isinstance(_Shows.mode, Forwarded)
    with pytest.raises(AttributeError, match="read-only"):
        shows.mode = "image"


def test_env_attributes_come_from_its_params() -> None:
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="ft", desired_force_n=3.0).unwrapped
    try:
        assert (env.obs_mode, env.desired_force_n) == ("ft", 3.0)
        assert env.control_dt == env.params.control_dt > 0
        with pytest.raises(AttributeError):
            env.obs_mode = "oracle"
    finally:
        env.close()
