"""Which checkpoint ``train-policy`` ships: each checkpoint is exported as a policy card and run
on the benchmark suite's **validation** tracks by the benchmark's own runner (never on the test
tracks, never on the Fig. 8 track the benchmark reports), then ranked by early-ended episodes,
then mean RMSE over the track or the worst ratio to PID-VA's on the same tracks."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.benchmarks.entrants import Entrant, card_entrant, load_card, resolve_entrant
from tactile_gym.benchmarks.runner import run_episodes
from tactile_gym.benchmarks.suite import Track, load_suite
from tactile_gym.rl.card import CardSpec, write_card
from tactile_gym.rl.checkpoint import save_checkpoint
from tactile_gym.rl.train_envs import _Choices

__all__ = ["pid_va_reference", "selection_key", "validate", "validation_tracks"]

#: The per-episode scores a validation row keeps.
_ROW_SCORES = ("rmse_track_n", "rmse_nut_n", "track_done", "terminated")


def validation_tracks(count: int = 8, suite: str = "nut_track_v1") -> list[Track]:
    """The first validation tracks of ``suite``, every speed band equally (at least one each)."""
    s = load_suite(suite)
    per_band = max(1, count // len(s.bands))
    return s.tracks("validation", count=per_band * len(s.bands))


def _rows(entrants: Sequence[Entrant], tracks: Sequence[Track]) -> list[dict[str, Any]]:
    """Each entrant on each track through the benchmark runner, in this process."""
    results = run_episodes(entrants, tracks, jobs=1, progress=False)
    return [
        {
            "track_id": r.track.track_id,
            "band": r.track.band,
            "obs_mode": r.obs_mode,
            **{k: r.scores[k] for k in _ROW_SCORES},
        }
        for r in results
    ]


def validate(
    card_path: Path, tracks: Sequence[Track], obs_modes: Sequence[str]
) -> list[dict[str, Any]]:
    """The card's actor on every track, once per obs mode (all share the card's observation
    shape: the 8-entry state), scored as the benchmark scores."""
    base = card_entrant(load_card(card_path))
    return _rows([dataclasses.replace(base, obs_mode=m) for m in obs_modes], tracks)


def pid_va_reference(tracks: Sequence[Track], obs_modes: Sequence[str]) -> list[dict[str, Any]]:
    """The PID-VA law on the same tracks and obs modes (the benchmark's baseline)."""
    return _rows([resolve_entrant("pid-va", m) for m in obs_modes], tracks)


def selection_key(
    rows: list[dict[str, Any]],
    select: str = "mean",
    reference: list[dict[str, Any]] | None = None,
    select_obs: Sequence[str] | None = None,
) -> tuple[int, float, float]:
    """How an evaluation ranks (lower is better): (early-ended episodes, primary, mean RMSE).

    ``select="mean"``: primary = the mean ``rmse_track_n`` over the validation episodes;
    ``"worst-ratio"``: primary = the largest ``rmse_track_n`` / the reference's (PID-VA's) on
    the same episode, so that no track or speed is traded for the others. ``select_obs``: the
    obs modes the ratio is taken over (default all rows'); early-ended episodes count on all."""
    mean_rmse = float(np.mean([r["rmse_track_n"] for r in rows]))
    terminated = int(sum(bool(r["terminated"]) for r in rows))
    if select == "mean":
        return terminated, mean_rmse, mean_rmse
    if select != "worst-ratio":
        raise ValueError(f"select must be 'mean' or 'worst-ratio', not {select!r}")
    if reference is None or len(reference) != len(rows):
        raise ValueError("select='worst-ratio' needs a reference row per validation episode")
    ratio = max(
        r["rmse_track_n"] / max(ref["rmse_track_n"], 1e-9)
        for r, ref in zip(rows, reference, strict=True)
        if select_obs is None or r.get("obs_mode") in select_obs
    )
    return terminated, float(ratio), mean_rmse


@dataclasses.dataclass
class Validation:
    """What each checkpoint is validated on and how it is ranked."""

    card: CardSpec
    tracks: list[Track]
    choices: _Choices
    select: str = "mean"
    reference: list[dict[str, Any]] | None = None


def _tracking_eval_callback(v: Validation, eval_freq: int, run_dir: Path) -> Any:
    """A callback that, every ``eval_freq`` calls, exports the model as a card
    (``run_dir/eval.json`` + ``.onnx``), validates it (``validate``) and saves the best
    checkpoint (``run_dir/best``) by ``selection_key``. Each evaluation is logged to
    TensorBoard (``eval/*``) and to ``run_dir/evaluations.json``."""
    from stable_baselines3.common.callbacks import BaseCallback

    from tactile_gym.rl.export import export_actor

    class TrackingEvalCallback(BaseCallback):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__(verbose=0)
            self.history: list[dict[str, Any]] = []
            self.best_key: tuple[int, float, float] = (2**31, float("inf"), float("inf"))

        def _on_step(self) -> bool:
            if eval_freq <= 0 or self.n_calls % eval_freq != 0:
                return True
            card = run_dir / "eval.json"
            export_actor(self.model, self.model.get_vec_normalize_env(), card.with_suffix(".onnx"))
            write_card(v.card, {"timesteps": int(self.num_timesteps)}, card)
            rows = validate(card, v.tracks, v.choices.eval_obs)
            key = selection_key(rows, v.select, v.reference, v.choices.sel_obs)
            entry = {
                "timesteps": int(self.num_timesteps),
                "mean_rmse_track_n": key[2],
                "terminated": key[0],
                "per_track": rows,
            }
            if v.select == "worst-ratio":
                entry["worst_ratio_to_pid_va"] = key[1]
                self.logger.record("eval/worst_ratio_to_pid_va", key[1])
            self.logger.record("eval/mean_rmse_track_n", key[2])
            self.logger.record("eval/terminated", key[0])
            if key < self.best_key:
                self.best_key = key
                save_checkpoint(self.model, run_dir / "best_model.zip", run_dir / "best")
                entry["best"] = True
            self.history.append(entry)
            (run_dir / "evaluations.json").write_text(json.dumps(self.history, indent=1))
            self.logger.dump(self.num_timesteps)
            return True

    return TrackingEvalCallback()


def _criterion(select: str, sel_obs: Sequence[str] | None) -> str:
    if select != "worst-ratio":
        return "fewest terminated validation episodes, then the lowest mean rmse_track_n over them"
    text = (
        "fewest terminated validation episodes, then the lowest worst per-episode ratio of "
        "rmse_track_n to PID-VA's on the same track"
    )
    return text + (f" on obs {'+'.join(sel_obs)}" if sel_obs is not None else "")


def _evaluations(history: list[dict[str, Any]], v: Validation) -> dict[str, Any]:
    """The record's ``evaluations``: what was ranked on, by what, each evaluation, the best."""
    evaluations: dict[str, Any] = {
        "ranked_on": (
            f"the {len(v.tracks)} first validation tracks of the suite "
            f"({', '.join(t.track_id for t in v.tracks)}); never the test split"
        ),
        "criterion": _criterion(v.select, v.choices.sel_obs),
        "select": v.select,
        "eval_obs_mode": "+".join(v.choices.eval_obs),
        "history": history,
    }
    if v.reference is not None:
        evaluations["pid_va_reference"] = v.reference
    best = [e for e in history if e.get("best")]
    if best:
        evaluations.update(
            best_mean_rmse_track_n=best[-1]["mean_rmse_track_n"],
            best_at_timesteps=best[-1]["timesteps"],
        )
    return evaluations


def _reference(v_tracks: Sequence[Track], choices: _Choices, select: str) -> Any:
    """PID-VA's rows on the validation tracks, for ``select="worst-ratio"`` (else None)."""
    return pid_va_reference(v_tracks, choices.eval_obs) if select == "worst-ratio" else None
