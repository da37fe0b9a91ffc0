"""The feature extractor of the end-to-end tactile policy (``obs_mode="image"``).

The tactile frames show where on the dome a nut edge presses before the total force rises, which
no force signal shows; a policy that sees them can lift earlier. SB3's ``NatureCNN`` costs about
7.6 M multiply-adds per 12 x 64 x 64 observation, too slow to train with PPO on two CPU cores;
this one pools the frames to 32 x 32 first and uses two strided convolutions (about 1 M), then
puts the image features beside the state vector (F/T reading, position, progress, previous
action). Needs the ``[train]`` extra (torch, SB3).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["TactileExtractor"]


class TactileExtractor(BaseFeaturesExtractor):  # type: ignore[misc]
    """``Dict(tactile=(C, H, W) uint8, state=(n,))`` -> ``image_features + n`` features.

    SB3 hands the frames in scaled to [0, 1] (it divides image spaces by 255)."""

    def __init__(self, observation_space: spaces.Dict, image_features: int = 64) -> None:
        shape = tuple(observation_space["tactile"].shape or ())
        if len(shape) != 3:
            raise ValueError(
                f"TactileExtractor needs tactile frames as (C, H, W) (tactile_layout='channels'), "
                f"got {shape}"
            )
        n_state = int(np.prod(observation_space["state"].shape or ()))
        super().__init__(observation_space, image_features + n_state)
        self.cnn = nn.Sequential(
            nn.AvgPool2d(2),
            nn.Conv2d(shape[0], 16, kernel_size=4, stride=2),
            nn.ReLU(),
            nn.Conv2d(16, 32, kernel_size=3, stride=2),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, *shape)).shape[1]
        self.head = nn.Sequential(nn.Linear(flat, image_features), nn.ReLU())

    def forward(self, obs: dict[str, Any]) -> torch.Tensor:
        return torch.cat([self.head(self.cnn(obs["tactile"])), obs["state"]], dim=1)
