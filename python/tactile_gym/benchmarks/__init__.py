"""The controller benchmark: a versioned suite of generated nut tracks, split by seed into
train / validation / test, on which any entrant that acts on the env's observation alone is
scored with confidence intervals and paired against PID-VA (``tactile-gym benchmark``).

>>> from tactile_gym.benchmarks import load_suite, run_benchmark
>>> suite = load_suite("nut_track_v1")
>>> train_tracks = suite.tracks("train", count=100)   # what training samples
>>> run = run_benchmark(["pid-va", "force-pi"], obs_modes=["oracle"], episodes=4, jobs=1)
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

from tactile_gym.benchmarks.entrants import Entrant, callable_entrant, load_card, resolve_entrant
from tactile_gym.benchmarks.leaderboard import BASELINE, build_cells
from tactile_gym.benchmarks.report import BenchmarkRun, write_outputs
from tactile_gym.benchmarks.runner import run_episodes
from tactile_gym.benchmarks.suite import SPLITS, Suite, Track, load_suite
from tactile_gym.distributed.engine import Engine
from tactile_gym.errors import config_error

__all__ = [
    "BenchmarkRun",
    "Entrant",
    "Suite",
    "Track",
    "callable_entrant",
    "load_suite",
    "run_benchmark",
    "write_outputs",
]

#: Splits a benchmark may report on (training tracks are never scored here).
REPORT_SPLITS = ("validation", "test")


#: Every built-in law, in the order a leaderboard lists them.
LAWS = ("pid-va", "admittance", "force-pi")


#: Controller keywords that stand for a set of entrants.
KEYWORDS = ("all", "laws", "policies", "best")


def best_policies() -> list[str]:
    """Per observation mode, the shipped card with the lowest validation score (the mean track
    RMSE its checkpoint was selected on): a choice made on validation, never on test. Cards
    without a validation score are left out."""
    from tactile_gym.rl.policies import list_policies

    best: dict[str, tuple[float, str]] = {}
    for name, path in list_policies().items():
        card = load_card(path)
        score = ((card.meta.get("training") or {}).get("selected") or {}).get("val_rmse_track_n")
        obs = card.env_kwargs.get("obs_mode", "oracle")
        if isinstance(score, (int, float)) and (obs not in best or score < best[obs][0]):
            best[obs] = (float(score), name)
    return sorted(name for _, name in best.values())


def expand_controllers(controllers: Sequence[str | Entrant]) -> list[str | Entrant]:
    """``"all"``: the built-in laws and every shipped policy card; ``"laws"``, ``"policies"``:
    one of the two; ``"best"``: the best shipped card per observation mode on validation
    (``best_policies``); anything else as it is."""
    from tactile_gym.rl.policies import list_policies

    out: list[str | Entrant] = []
    for c in controllers:
        if c in ("all", "laws"):
            out += LAWS
        if c in ("all", "policies"):
            out += list(list_policies())
        if c == "best":
            out += best_policies()
        if not (isinstance(c, str) and c in KEYWORDS):
            out.append(c)
    return list(dict.fromkeys(out))


def _entrants(controllers: Sequence[str | Entrant], obs_modes: Sequence[str]) -> list[Entrant]:
    """Laws once per obs mode, cards and callables once; PID-VA on every obs mode in use."""
    out: list[Entrant] = []
    for c in expand_controllers(controllers):
        if isinstance(c, Entrant):
            out.append(c)
        else:
            first = resolve_entrant(c, obs_modes[0])
            out += [resolve_entrant(c, o) for o in obs_modes] if first.law else [first]
    used = dict.fromkeys(e.obs_mode for e in out)
    have = {(e.name, e.obs_mode) for e in out}
    base = [resolve_entrant(BASELINE, o) for o in used if (BASELINE, o) not in have]
    return base + out


def card_summaries(entrants: Sequence[Entrant]) -> dict[str, dict[str, Any]]:
    """How each policy-card entrant was trained, from its card's ``training`` record: what the
    report's "Learned entrants" table shows (budget, selection, wall time)."""
    out: dict[str, dict[str, Any]] = {}
    for e in entrants:
        if e.law is not None or e.spec is None or not e.spec.endswith(".json"):
            continue
        training = load_card(e.spec).meta.get("training") or {}
        spec, selected = training.get("spec") or {}, training.get("selected") or {}
        out[e.name] = {
            "algo": spec.get("algo"),
            "obs_mode": e.obs_mode,
            "action_mode": e.action_mode,
            "frame_stack": e.frame_stack,
            "trained_on": training.get("trained_on"),
            "timesteps": spec.get("timesteps"),
            "seed": spec.get("seed"),
            "vector_env": spec.get("vector_env", "python" if spec else None),
            "selected_timesteps": selected.get("timesteps"),
            "val_rmse_track_n": selected.get("val_rmse_track_n"),
            "wall_s": training.get("wall_s"),
            "stopped_early": training.get("stopped_early"),
        }
    return out


def select_tracks(suite: Suite, split: str, episodes: int | None, fig8: int) -> list[Track]:
    """The first ``episodes`` tracks of each band (all by default), then the Fig. 8 row."""
    if split not in REPORT_SPLITS:
        raise config_error("split", f"{split!r}: a benchmark reports on {list(REPORT_SPLITS)}")
    pool = suite.tracks(split) if split == "test" else suite.tracks(split, count=4 * 24)
    chosen: list[Track] = []
    for band in suite.bands:
        in_band = [t for t in pool if t.band == band]
        chosen += in_band if episodes is None else in_band[:episodes]
    return chosen + (suite.fig8_tracks(fig8) if fig8 > 0 else [])


def run_benchmark(
    controllers: Sequence[str | Entrant],
    *,
    obs_modes: Sequence[str] = ("oracle",),
    suite: str = "nut_track_v1",
    split: str = "test",
    episodes: int | None = None,
    fig8_episodes: int = 20,
    jobs: int | None = None,
    progress: bool = True,
    command: str = "",
    engine: Engine | None = None,
) -> BenchmarkRun:
    """Runs every entrant on the suite's ``split`` and builds the leaderboard cells.

    ``controllers``: built-in law names (run on each of ``obs_modes``), policy cards or ONNX
    paths (their card fixes the observation), or ``Entrant``s (``callable_entrant`` wraps a
    Python callable or an SB3 model). Everything is checked before the first episode runs.
    ``engine``: where the episodes run (``tactile_gym.distributed``; default ``jobs`` local
    processes); the results are the same on every engine."""
    from tactile_gym.reporting.provenance import (
        command_line,
        git_commit,
        machine_info,
        package_versions,
        utc_now,
    )

    if split not in SPLITS:
        raise config_error("split", f"{split!r} is not one of {list(SPLITS)}")
    s = load_suite(suite)
    tracks = select_tracks(s, split, episodes, fig8_episodes)
    entrants = _entrants(controllers, list(obs_modes))
    traced = [t.track_id for t in tracks if t.track_id.endswith("-00")]
    jobs = max(1, jobs if jobs is not None else (os.cpu_count() or 1))
    t0 = time.perf_counter()
    results = run_episodes(
        entrants, tracks, jobs=jobs, keep_trace=traced, progress=progress, engine=engine
    )
    m = machine_info()
    versions = package_versions(["tactile_gym", "gymnasium", "numpy", "onnxruntime", "scipy"])
    provenance: dict[str, Any] = {
        "command": command or command_line(),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores, {m.system} {m.release}",
        "git_commit": git_commit(),
        "versions": ", ".join(f"{k} {v}" for k, v in versions.items()),
        "date": utc_now().strftime("%Y-%m-%d %H:%M UTC"),
        "episodes": len(results),
        "wall_s": time.perf_counter() - t0,
        "jobs": jobs,
        "engine": "local" if engine is None else engine.name,
        "suite_test_sha256": s.spec.get("test_sha256"),
        "cards": card_summaries(entrants),
    }
    return BenchmarkRun(s.version, split, results, build_cells(results), provenance)
