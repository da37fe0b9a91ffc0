"""What a comparison of controllers is over (defaults) and what it holds: ``CompareResult``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tactile_gym.config import PAPER_SPEEDS_PCT

DEFAULT_SPEEDS: tuple[float, ...] = PAPER_SPEEDS_PCT


#: Best first: the Fig. 8-style plot uses the first of these that ran.
DEFAULT_OBS: tuple[str, ...] = ("ffpm_ewrc", "ft", "oracle")


DEFAULT_BUILTINS: tuple[str, ...] = ("pid-va", "admittance", "force-pi")


#: "the built-ins and every shipped policy" (resolved when the comparison runs).
DEFAULT_CONTROLLERS = "all"


PLOT_OBS_PREFERENCE: tuple[str, ...] = ("ffpm_ewrc", "ffpm", "ft", "oracle", "image")


#: What ``score_trace`` returns (``tactile_gym.metrics.METRIC_KEYS`` plus the episode's end).
SCORE_KEYS: tuple[str, ...] = (
    "rmse_track_n",
    "rmse_n",
    "mae_n",
    "rmse_nut_n",
    "mae_nut_n",
    "rmse_off_nut_n",
    "mae_off_nut_n",
    "nut_max_overshoot_n",
    "nut_deepest_drop_n",
    "contact_loss_s",
    "within_band_share",
    "max_abs_err_n",
    "track_done",
    "terminated",
    "duration_s",
    "samples",
)


@dataclass
class CompareResult:
    """Everything ``write_outputs`` needs."""

    env_id: str
    controllers: list[str]
    speeds: list[float]
    obs_modes: list[str]
    episodes: int
    seed: int
    #: (controller, obs, speed) -> aggregate row
    rows: dict[tuple[str, str, float], dict[str, Any]] = field(default_factory=dict)
    #: per-episode scores, with controller / obs / speed_pct / seed
    episode_scores: list[dict[str, Any]] = field(default_factory=list)
    #: (controller, obs, speed) -> the first episode's trace (for the plots)
    traces: dict[tuple[str, str, float], dict[str, Any]] = field(default_factory=dict)
    #: obs modes that could not run, with the reason
    skipped_obs: dict[str, str] = field(default_factory=dict)
    #: policy card -> why it has rows on its own obs mode only
    obs_only: dict[str, str] = field(default_factory=dict)
    #: controller -> description (kind, action mode, what it was trained on)
    described: dict[str, str] = field(default_factory=dict)
    wall_s: float = 0.0
    command: str = ""
    #: extra ``gymnasium.make`` kwargs of every row (``None``: the benchmark track as registered)
    env_kwargs: dict[str, Any] | None = None
