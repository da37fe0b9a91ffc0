"""From episode results to leaderboard cells: per entrant × observation × speed band, each
metric's mean with its 95 % CI, and the paired difference against PID-VA on the same tracks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from tactile_gym.benchmarks.runner import SCORE_FIELDS, EpisodeResult
from tactile_gym.benchmarks.stats import Estimate, mean_ci, paired_difference

__all__ = ["BASELINE", "Cell", "build_cells"]

#: The reference every entrant is paired against: the paper's PID variable-admittance law.
BASELINE = "pid-va"
#: The metrics whose paired difference against the baseline is reported.
PAIRED_FIELDS = ("rmse_track_n", "rmse_nut_n")
_NUMERIC = tuple(f for f in SCORE_FIELDS if f != "terminated")


@dataclass(frozen=True)
class Cell:
    """One leaderboard cell. ``vs_baseline[m]`` is mean(entrant − PID-VA) of metric ``m`` over
    the tracks both ran (same obs mode); ``beats`` when its CI lies below zero on RMSE."""

    entrant: str
    obs_mode: str
    band: str
    row: str
    episodes: int
    terminated: int
    metrics: dict[str, Estimate]
    vs_baseline: dict[str, Estimate] = field(default_factory=dict)

    @property
    def beats_baseline(self) -> bool:
        d = self.vs_baseline.get("rmse_track_n")
        return d is not None and d.excludes_zero and d.mean < 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "entrant": self.entrant,
            "obs_mode": self.obs_mode,
            "band": self.band,
            "row": self.row,
            "episodes": self.episodes,
            "terminated": self.terminated,
            "metrics": {k: v.to_json() for k, v in self.metrics.items()},
            "vs_baseline": {k: v.to_json() for k, v in self.vs_baseline.items()},
            "beats_baseline": self.beats_baseline,
        }


def _row_of(result: EpisodeResult) -> str:
    """``suite`` for generated test tracks, ``fig8`` for the paper's nominal track."""
    return (
        result.track.track_id.split("-")[0]
        if result.track.track_id.startswith("fig8")
        else ("suite")
    )


def build_cells(results: Sequence[EpisodeResult]) -> list[Cell]:
    """Cells in a stable order (row, obs mode, band, entrant as first seen)."""
    groups: dict[tuple[str, str, str, str], list[EpisodeResult]] = {}
    for r in results:
        groups.setdefault((_row_of(r), r.obs_mode, r.track.band, r.entrant), []).append(r)
    cells = []
    for (row, obs, band, name), rs in groups.items():
        metrics = {m: mean_ci([r.scores[m] for r in rs]) for m in _NUMERIC}
        base = groups.get((row, obs, band, BASELINE))
        paired: dict[str, Estimate] = {}
        if base is not None and name != BASELINE:
            by_track = {b.track.track_id: b for b in base}
            common = [r for r in rs if r.track.track_id in by_track]
            for m in PAIRED_FIELDS:
                paired[m] = paired_difference(
                    [r.scores[m] for r in common],
                    [by_track[r.track.track_id].scores[m] for r in common],
                )
        cells.append(
            Cell(
                entrant=name,
                obs_mode=obs,
                band=band,
                row=row,
                episodes=len(rs),
                terminated=sum(bool(r.scores["terminated"]) for r in rs),
                metrics=metrics,
                vs_baseline=paired,
            )
        )
    return cells
