"""Records simulated FFPM datasets (``tactile-gym dataset``); mounts the whole ``dataset`` command.

Each episode slides the sensor once along the configured track (line or circle) at one speed,
and every camera frame is kept with the true contact force and the F/T reading of its time.
What moves the sensor on the normal axis is the episode's *driver*, drawn from the driver mix
(``--drivers``, :mod:`tactile_gym.ffpm.record_drivers`). The default mix, ``legacy``, is the
recorder as it always was: every episode is one run of the Rust recorder,
:func:`tactile_gym._core.record_episode`, a PID variable-admittance law on the true force
tracking a random smooth force profile (0.5–6 N by default). ``--drivers coverage`` adds P and
PI laws with too much gain, random velocities, lift-offs, impacts, light contact and the shipped
policies, so the data covers the states other controllers visit. Each episode's driver is in its
``extra["driver"]``; the mix, in the manifest's ``extra["recorder"]["driver_mix"]``.

Seeds and plates
================

Episode ``k`` (0-based, in recording order) of master seed ``S`` has seed
``S * 1_000_003 + k``: it seeds the recorder (force profile, sensor noise) *and* is the plate's
``surface_seed``, so every episode slides over a fresh rough plate and no two episodes — hence no
two splits — share a plate.

Balancing speeds
================

The track is the same at every speed, so an episode at 150 mm/s has about 7.5 times fewer frames
than one at 20 mm/s. With ``balance=True`` (the default) a (trajectory, speed) condition gets
``round(episodes * speed / min(speeds))`` episodes, so every speed contributes about the same
number of frames. The split is made the same way: the slowest speed's ``episodes`` are split into
test / val / train counts (the quotas of :func:`dataset.split_episodes`: at least one each from
three episodes on), and every faster speed's counts are those scaled by its episode ratio. The
writer's default split counts episodes, not frames, which with 4 slow and 30 fast episodes would
give the test split a third of the slow frames and a tenth of the fast ones; scaling the counts
keeps each split's frames balanced over speeds too. Splits are by episode, and each episode has
its own seed, so train / val / test are disjoint in episodes, seeds and plates. The counts per
condition and split are in the manifest's ``extra["recorder"]``.

What goes in the manifest
=========================

``config`` is the full Rust config (``config.default_config()`` with ``--config`` overrides,
camera size and rate applied) that every episode starts from; each episode's
``extra["config_overrides"]`` says what it changes (``trajectory.kind``,
``trajectory.speed_mm_s``, ``plate.surface_seed``), so an episode's exact config is
``deep_merge(config, extra["config_overrides"])`` (:func:`episode_config`). ``extra`` of each
episode also holds the frames inside the nut region as ``[start, stop)`` runs, the desired-force
range and the true normal-force range. ``command`` is the exact command line, ``seed`` the master
seed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.options import (
    add_command,
    add_seed_option,
    comma_list,
    finite_float,
    json_object,
    positive_float,
    positive_int,
)
from tactile_gym.config import PAPER_SPEEDS_MM_S, deep_merge, default_config
from tactile_gym.distributed.engine import add_engine_arguments, ray_engine_of

from . import dataset as _dataset
from . import record_drivers as _drivers
from .dataset import SPLITS, TRAJECTORIES, DatasetError, DatasetWriter

__all__ = [
    "add_parser",
    "episode_config",
    "episode_counts",
    "episode_record",
    "episode_seed",
    "record_dataset",
    "run",
]

DEFAULT_SPEEDS_MM_S = PAPER_SPEEDS_MM_S
SEED_STRIDE = 1_000_003


def episode_seed(master_seed: int, k: int) -> int:
    """The seed (and plate ``surface_seed``) of the ``k``-th recorded episode."""
    s = int(master_seed) * SEED_STRIDE + int(k)
    if not 0 <= s < 2**64:
        raise DatasetError(f"seed {master_seed}: episode seeds must fit in u64")
    return s


def episode_config(manifest: Mapping[str, Any], episode: Mapping[str, Any]) -> dict[str, Any]:
    """The exact Rust config an episode of a recorded dataset was made with."""
    return deep_merge(manifest["config"], (episode.get("extra") or {}).get("config_overrides", {}))


def _quota(n: int, frac: float) -> int:
    # The same rule as dataset.split_episodes: at least one when frac > 0 and n >= 3.
    if frac <= 0.0 or n == 0:
        return 0
    return max(1, int(math.floor(n * frac + 0.5))) if n >= 3 else int(math.floor(n * frac + 0.5))


def episode_counts(
    speeds_mm_s: Sequence[float],
    episodes: int,
    *,
    balance: bool = True,
    val_frac: float = 0.15,
    test_frac: float = 0.15,
) -> dict[float, dict[str, int]]:
    """Episodes per split for each speed of one trajectory: ``{speed: {"train", "val", "test"}}``.

    See the module docstring: the slowest speed gets ``episodes``, split with the
    ``split_episodes`` quotas; with ``balance`` a speed ``v`` gets ``v / v_min`` times as many
    per split (rounded half up; train keeps at least one).
    """
    if episodes < 1:
        raise DatasetError(f"episodes={episodes}: must be >= 1")
    if not (0.0 <= val_frac < 1.0 and 0.0 <= test_frac < 1.0 and val_frac + test_frac < 1.0):
        raise DatasetError(f"val_frac={val_frac}, test_frac={test_frac}: each in [0, 1), sum < 1")
    n_test0, n_val0 = _quota(episodes, test_frac), _quota(episodes, val_frac)
    while n_test0 + n_val0 > episodes - 1 and n_test0 + n_val0 > 0:
        if n_val0 >= n_test0 and n_val0 > 0:
            n_val0 -= 1
        else:
            n_test0 -= 1
    v_min = min(speeds_mm_s)
    out: dict[float, dict[str, int]] = {}
    for v in speeds_mm_s:
        ratio = v / v_min if balance else 1.0
        total = max(1, int(math.floor(episodes * ratio + 0.5)))
        test = int(math.floor(n_test0 * ratio + 0.5))
        val = int(math.floor(n_val0 * ratio + 0.5))
        while test + val > total - 1 and test + val > 0:
            if val >= test and val > 0:
                val -= 1
            else:
                test -= 1
        out[float(v)] = {"train": total - test - val, "val": val, "test": test}
    return out


def _runs(mask: np.ndarray) -> list[list[int]]:
    """``[start, stop)`` index runs where ``mask`` is true."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [[int(a), int(b)] for a, b in zip(edges[0::2], edges[1::2], strict=True)]


def base_config(
    overrides: Mapping[str, Any] | None = None, *, resolution: int = 64, fps: int = 50
) -> dict[str, Any]:
    """The full Rust config: the defaults, then ``overrides``, then camera size and rate."""

    cfg = default_config()
    cfg = deep_merge(cfg, overrides or {})
    cfg = deep_merge(
        cfg,
        {
            "camera": {"width_px": int(resolution), "height_px": int(resolution)},
            "rates": {"camera_hz": int(fps)},
        },
    )
    return cfg


@dataclass(frozen=True)
class RecordingPlan:
    """What :func:`record_dataset` will record, checked before anything is written."""

    trajectories: list[str]
    speeds: list[float]
    counts: dict[float, dict[str, int]]
    config: dict[str, Any]
    #: (trajectory, speed, split) of each episode, in recording order.
    episodes: list[tuple[str, float, str]]
    #: The driver of each episode, in recording order (``record_drivers``).
    drivers: list[str]
    #: The driver mix (normalised weights) the drivers were drawn from.
    mix: dict[str, float]
    seed: int
    resolution: int
    #: The recorder's force profile: min_force_n, max_force_n, segment_s.
    profile: dict[str, float]
    #: The knot spacing in sliding distance that replaces segment_s (`episode_profile`), mm.
    segment_mm: float | None = None


def segment_s_for(segment_mm: float, speed_mm_s: float) -> float:
    """The knot spacing in time of a profile whose knots are ``segment_mm`` of sliding apart at
    ``speed_mm_s``, kept at the recorder's shortest 0.05 s."""
    return max(0.05, segment_mm / speed_mm_s)


def episode_profile(
    profile: Mapping[str, float], segment_mm: float | None, speed_mm_s: float
) -> dict[str, float]:
    """The recorder's profile options for one episode at ``speed_mm_s``: with ``segment_mm``, the
    target changes every that many mm of sliding, so its bandwidth grows with speed as a
    surface's features would make it; else every ``profile["segment_s"]``."""
    if segment_mm is None:
        return dict(profile)
    return {**profile, "segment_s": segment_s_for(segment_mm, speed_mm_s)}


def plan_recording(
    trajectories: Sequence[str],
    speeds_mm_s: Sequence[float],
    episodes: int,
    seed: int,
    resolution: int,
    fps: int,
    *,
    balance: bool,
    config: Mapping[str, Any] | None,
    val_frac: float,
    test_frac: float,
    mix: str | Mapping[str, float] = "legacy",
    profile: Mapping[str, float] | None = None,
    segment_mm: float | None = None,
) -> RecordingPlan:
    """Checks every option (the Rust side names bad config fields) and draws the split and the
    driver of each episode; nothing is written."""
    from tactile_gym import _core

    trajectories = list(dict.fromkeys(trajectories))
    speeds = sorted(dict.fromkeys(float(v) for v in speeds_mm_s))
    for t in trajectories:
        if t not in TRAJECTORIES:
            raise DatasetError(f"trajectory {t!r}: must be one of {TRAJECTORIES}")
    if not trajectories or not speeds:
        raise DatasetError("need at least one trajectory and one speed")
    if any(not (np.isfinite(v) and v > 0) for v in speeds):
        raise DatasetError(f"speeds {speeds}: each must be > 0 mm/s")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise DatasetError(f"seed={seed}: must be an integer >= 0")
    counts = episode_counts(
        speeds, episodes, balance=balance, val_frac=val_frac, test_frac=test_frac
    )
    cfg = base_config(config, resolution=resolution, fps=fps)
    for v in (speeds[0], speeds[-1]):
        _core.Env(
            json.dumps(deep_merge(cfg, {"trajectory": {"kind": trajectories[0], "speed_mm_s": v}}))
        )
    weights = _drivers.parse_mix(mix)
    _drivers.check_drivers(weights, cfg)
    prof = {"min_force_n": 0.5, "max_force_n": 6.0, "segment_s": 0.6, **(profile or {})}
    if segment_mm is not None and not (np.isfinite(segment_mm) and segment_mm > 0):
        raise DatasetError(f"segment_mm={segment_mm}: must be > 0 mm")
    # The Rust recorder's one check, for the Python-driven episodes' profiles too, at every speed.
    for v in speeds:
        _core.validate_record_options(**episode_profile(prof, segment_mm, v))
    rng = np.random.default_rng(seed)
    plan: list[tuple[str, float, str]] = []
    for traj in trajectories:
        for v in speeds:
            labels = [s for s in SPLITS for _ in range(counts[v][s])]
            plan.extend((traj, v, labels[i]) for i in rng.permutation(len(labels)))
    episode_seed(seed, len(plan) - 1)  # the last episode's seed must fit too
    # A stream of its own, so the splits are those of the recorder before driver mixes.
    drivers = _drivers.plan_drivers(weights, plan, np.random.default_rng([seed, 1]))
    return RecordingPlan(
        trajectories,
        speeds,
        counts,
        cfg,
        plan,
        drivers,
        weights,
        int(seed),
        resolution,
        prof,
        segment_mm,
    )


def _profile_record(plan: RecordingPlan) -> dict[str, Any]:
    """The profile options as the manifest keeps them: ``segment_s`` alone (as before
    ``segment_mm`` existed), or ``segment_mm`` with the spacing in time it gives at each speed."""
    prof: dict[str, Any] = dict(plan.profile)
    if plan.segment_mm is None:
        return prof
    del prof["segment_s"]
    per_speed = {f"{v:g}": segment_s_for(plan.segment_mm, v) for v in plan.speeds}
    return {**prof, "segment_mm": plan.segment_mm, "segment_s_by_speed": per_speed}


def _recorder_record(plan: RecordingPlan, episodes: int, balance: bool) -> dict[str, Any]:
    """The manifest's ``extra["recorder"]``: how the dataset was recorded."""
    return {
        "recorder": "tactile_gym.ffpm.record.record_dataset",
        "record_episode": _profile_record(plan),
        **_drivers.mix_record(plan.mix, plan.drivers),
        "trajectories": plan.trajectories,
        "speeds_mm_s": plan.speeds,
        "episodes_at_slowest_speed": int(episodes),
        "balance": (
            "episodes per (trajectory, speed) = round(episodes * speed / min speed), so each "
            "speed has about the same number of frames (the track is the same at every speed); "
            "the split counts are scaled likewise"
            if balance
            else "none: the same number of episodes at every speed"
        ),
        "episodes_per_condition": {
            traj: {f"{v:g}": plan.counts[v] for v in plan.speeds} for traj in plan.trajectories
        },
        "seed_rule": f"episode k (recording order) has seed = master_seed * {SEED_STRIDE} + k, "
        "also its plate.surface_seed",
        "split_rule": "by episode, counts per (trajectory, speed) fixed by the recorder (see "
        "episodes_per_condition), episodes drawn into splits with numpy default_rng(master_seed)",
    }


def episode_record(plan: RecordingPlan, k: int) -> dict[str, Any]:
    """Records episode ``k`` of ``plan``: the arguments of ``DatasetWriter.add_episode`` (the
    arrays, then its keywords). A pure, picklable function of (plan, k), so the episodes can be
    recorded anywhere and added in order."""
    traj, v, split = plan.episodes[k]
    ep_seed, driver, resolution = episode_seed(plan.seed, k), plan.drivers[k], plan.resolution
    over = {"trajectory": {"kind": traj, "speed_mm_s": v}, "plate": {"surface_seed": ep_seed}}
    profile = episode_profile(plan.profile, plan.segment_mm, v)
    d = _drivers.drive_episode(deep_merge(plan.config, over), driver, ep_seed, profile)
    frames = np.asarray(d["frames"])
    if frames.shape[2:] != (resolution, resolution):
        raise DatasetError(
            f"the recorder gave {frames.shape[2:]} frames; asked for {resolution}x{resolution}"
        )
    force, desired = np.asarray(d["force_true"]), np.asarray(d["desired_n"], np.float64)
    tracked = desired[np.isfinite(desired)]
    return {
        "frames": frames,
        "force_true": force,
        "ft_measured": d["ft_measured"],
        "time_s": d["time_s"],
        "speed_mm_s": v,
        "trajectory": traj,
        "seed": ep_seed,
        "split": split,
        "extra": {
            "config_overrides": over,
            "driver": driver,
            "in_nut_region_runs": _runs(d["in_nut_region"]),
            "in_nut_region_frac": float(np.mean(d["in_nut_region"])),
            # None: the driver tracks no force profile (random velocity, a policy).
            "desired_n_range": (
                [float(tracked.min()), float(tracked.max())] if tracked.size else None
            ),
            "force_z_range_n": [float(force[:, 2].min()), float(force[:, 2].max())],
        },
    }


def _add_episode(writer: DatasetWriter, record: Mapping[str, Any]) -> None:
    arrays = ("frames", "force_true", "ft_measured", "time_s")
    writer.add_episode(
        *(record[k] for k in arrays), **{k: v for k, v in record.items() if k not in arrays}
    )


def record_dataset(
    out_dir: str | os.PathLike[str],
    trajectories: Sequence[str] = TRAJECTORIES,
    speeds_mm_s: Sequence[float] = DEFAULT_SPEEDS_MM_S,
    episodes: int = 4,
    seed: int = 0,
    resolution: int = 64,
    fps: int = 50,
    *,
    balance: bool = True,
    config: Mapping[str, Any] | None = None,
    min_force_n: float = 0.5,
    max_force_n: float = 6.0,
    segment_s: float = 0.6,
    segment_mm: float | None = None,
    val_frac: float = 0.15,
    test_frac: float = 0.15,
    drivers: str | Mapping[str, float] = "legacy",
    episodes_per_shard: int = 1,
    command: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
    engine: Any = None,
) -> Path:
    """Records a simulated dataset into ``out_dir``; returns its manifest's path.

    ``episodes`` is the number of episodes per trajectory at the slowest speed; faster speeds get
    proportionally more with ``balance`` (module docstring). ``config`` holds Rust config
    overrides (any section; unknown keys are the Rust config's errors). ``resolution`` (px,
    square) and ``fps`` set ``camera.width_px/height_px`` and ``rates.camera_hz``.
    ``min_force_n``, ``max_force_n`` and ``segment_s`` shape the random target-force profile;
    ``segment_mm``, if given, spaces its knots in sliding distance instead (`episode_profile`).
    ``drivers`` is the driver mix (:func:`record_drivers.parse_mix`: a preset or
    ``"name=weight,..."``; ``"legacy"``, the default, is the recorder before driver mixes).
    A dataset already in ``out_dir`` (replaced only with ``overwrite``) stays as it was unless
    the whole recording succeeds (:class:`~tactile_gym.ffpm.dataset.DatasetWriter`).
    """
    from tqdm.auto import tqdm

    profile = {"min_force_n": min_force_n, "max_force_n": max_force_n, "segment_s": segment_s}
    plan = plan_recording(
        trajectories, speeds_mm_s, episodes, seed, resolution, fps,
        balance=balance, config=config, val_frac=val_frac, test_frac=test_frac, mix=drivers,
        profile=profile, segment_mm=segment_mm,
    )  # fmt: skip
    with DatasetWriter(
        out_dir,
        plan.config,
        seed,
        shlex.join(sys.argv) if command is None else command,
        fps=float(fps),
        episodes_per_shard=episodes_per_shard,
        val_frac=val_frac,
        test_frac=test_frac,
        overwrite=overwrite,
        extra={"recorder": _recorder_record(plan, episodes, balance)},
    ) as writer:
        if engine is not None:  # a tactile_gym.distributed engine: Ray tasks, added in order
            work, jobs = partial(episode_record, plan), range(len(plan.episodes))
            for record in engine.imap(work, jobs, desc="recording", progress=progress):
                _add_episode(writer, record)
            return Path(out_dir) / _dataset.MANIFEST
        bar = tqdm(
            plan.episodes, desc="recording", unit="episode", disable=not progress, file=sys.stderr
        )
        for k, _ in enumerate(bar):
            _add_episode(writer, episode_record(plan, k))
    return Path(out_dir) / _dataset.MANIFEST


# ----------------------------------------------------------------------------------------------
# CLI: `tactile-gym dataset [record] --out DIR ...` and `tactile-gym dataset import-recording ...`


def _add_profile_arguments(p: argparse.ArgumentParser) -> None:
    """The target-force profile's options (PID-VA's random target, ``episode_profile``)."""
    p.add_argument(
        "--min-force-n", type=finite_float, default=0.5, help="lowest target force, N (default 0.5)"
    )
    p.add_argument(
        "--max-force-n", type=finite_float, default=6.0, help="highest target force, N (default 6)"
    )
    # One spacing or the other: a --segment-s beside --segment-mm would be silently ignored.
    spacing = p.add_mutually_exclusive_group()
    spacing.add_argument(
        "--segment-s",
        type=finite_float,
        default=0.6,
        help="time between target-force knots, s (default 0.6)",
    )
    spacing.add_argument(
        "--segment-mm",
        type=positive_float,
        default=None,
        help="sliding distance between target-force knots, mm, instead of --segment-s: the "
        "target then changes faster in time at higher speeds, as a surface's features would",
    )


def _add_record_arguments(p: argparse.ArgumentParser, *, top_level: bool) -> None:
    # At the `dataset` level --out is optional to argparse (so that `dataset import-recording`
    # parses); `run` insists on it.
    p.add_argument(
        "--out",
        type=Path,
        required=not top_level,
        default=None,
        help="output dataset folder; a dataset there is replaced (--overwrite) only when the new "
        "one is complete",
    )
    p.add_argument(
        "--trajectory",
        action="append",
        type=comma_list(str, TRAJECTORIES),
        default=None,
        help="line, circle or a comma list; repeatable (default both)",
    )
    p.add_argument(
        "--speed-mm-s",
        action="append",
        type=comma_list(positive_float),
        default=None,
        help="sliding speeds, mm/s, comma list; repeatable (default 20,50,100,150)",
    )
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=4,
        help="episodes per trajectory at the slowest speed; faster speeds get more (default 4)",
    )
    p.add_argument(
        "--no-balance",
        action="store_true",
        help="record --episodes at every speed (unbalanced frames)",
    )
    add_seed_option(p, "master seed; episode k gets seed*1000003+k (default 0)")
    p.add_argument(
        "--frames-per-second", type=positive_int, default=50, help="camera rate, Hz (default 50)"
    )
    p.add_argument(
        "--resolution", type=positive_int, default=64, help="square frame size, px (default 64)"
    )
    p.add_argument(
        "--config",
        type=json_object("--config"),
        default=None,
        help="Rust config overrides: a JSON object or a .json file",
    )
    _add_profile_arguments(p)
    p.add_argument(
        "--drivers",
        default="legacy",
        help="driver mix: a preset (legacy: PID-VA on a force profile, the old recorder; "
        "coverage: every driver) or name=weight,... over "
        f"{', '.join(_drivers.DRIVERS)}, policy:NAME (default legacy)",
    )
    p.add_argument("--val-frac", type=finite_float, default=0.15)
    p.add_argument("--test-frac", type=finite_float, default=0.15)
    p.add_argument("--episodes-per-shard", type=positive_int, default=1)
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_engine_arguments(p, "the episodes")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds the whole ``dataset`` command to ``subparsers``.

    ``tactile-gym dataset --out DIR ...`` (or ``dataset record --out DIR ...``) records a
    simulated dataset; ``tactile-gym dataset import-recording ...`` is
    :func:`tactile_gym.ffpm.dataset.import_recording`. Imports neither torch nor the simulator.
    """
    p = add_command(
        subparsers,
        "dataset",
        "record a simulated FFPM dataset, or import a real recording (dataset import-recording)",
        __doc__,
    )
    _add_record_arguments(p, top_level=True)
    p.set_defaults(func=run)
    actions = p.add_subparsers(dest="dataset_action", metavar="{record,import-recording}")
    rec = add_command(actions, "record", "record a simulated dataset (the default action)", __doc__)
    _add_record_arguments(rec, top_level=False)
    rec.set_defaults(func=run)
    _dataset.add_parser(actions)  # import-recording, with func=dataset.run
    return p


#: ``record_dataset`` keywords taken from the options of the same names.
_RECORD_OPTIONS = (
    "episodes", "seed", "resolution", "config", "min_force_n", "max_force_n", "segment_s",
    "segment_mm", "val_frac", "test_frac", "episodes_per_shard", "overwrite", "drivers",
)  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Records the dataset that ``args`` describe and prints frames per speed and split."""
    if args.out is None:
        raise DatasetError("--out is required (or use `dataset import-recording ...`)")
    trajectories = [t for group in (args.trajectory or [list(TRAJECTORIES)]) for t in group]
    speeds = [v for group in (args.speed_mm_s or [list(DEFAULT_SPEEDS_MM_S)]) for v in group]
    path = record_dataset(
        args.out,
        trajectories,
        speeds,
        fps=args.frames_per_second,
        balance=not args.no_balance,
        command=getattr(args, "command_line", None) or shlex.join(sys.argv),
        progress=not args.quiet,
        engine=ray_engine_of(args),
        **{k: getattr(args, k) for k in _RECORD_OPTIONS},
    )
    print(summary(path))
    return 0


def summary(manifest_path: str | os.PathLike[str]) -> str:
    """A short table of episodes and frames per (trajectory, speed) and split."""
    m = json.loads(Path(manifest_path).read_text())
    rows: dict[tuple[str, str], dict[str, list[int]]] = {}
    for e in m["episodes"]:
        key = (str(e["trajectory"]), f"{e['speed_mm_s']:g}")
        cell = rows.setdefault(key, {s: [0, 0] for s in SPLITS})
        cell[e["split"]][0] += 1
        cell[e["split"]][1] += e["n_samples"]
    lines = [
        f"wrote {manifest_path}: {len(m['episodes'])} episodes, {m['n_samples']} frames at "
        f"{m['resolution'][0]}x{m['resolution'][1]}, {m['fps']:g} fps",
        "trajectory speed_mm_s  train(ep/frames)  val(ep/frames)  test(ep/frames)",
    ]
    for (traj, v), cell in sorted(rows.items(), key=lambda kv: (kv[0][0], float(kv[0][1]))):
        lines.append(
            f"{traj:10s} {v:>10s}  "
            + "  ".join(f"{cell[s][0]:>5d}/{cell[s][1]:<8d}" for s in SPLITS)
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.record [record|import-recording] ...`` (= ``tactile-gym
    dataset ...``)."""
    from tactile_gym.cli import group_main

    return group_main("tactile_gym.ffpm.record", "dataset", add_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
