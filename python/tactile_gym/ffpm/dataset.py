"""The FFPM dataset on disk: tactile frames with their true and measured forces, by episode.

Layout (``format_version`` 1)
=============================

A dataset is one directory::

    DIR/manifest.json
    DIR/shard_00000.npz
    DIR/shard_00001.npz
    ...

``manifest.json`` is written last (by :meth:`DatasetWriter.close`), so a directory without it is an
unfinished dataset and :func:`load_dataset` refuses it. Its keys:

==================  ========================================================================
``format``          ``"tactile_gym.ffpm.dataset"``
``format_version``  ``1``
``created_utc``     ISO-8601 time the manifest was written
``source``          ``"simulator"`` or ``"recording"``
``command``         the command line that made the dataset
``seed``            the dataset's master seed (the recorder's ``--seed``)
``config``          the full simulator config dict (for a recording: the import options)
``resolution``      ``[H, W]`` of every frame, px
``fps``             camera frames per second
``n_samples``       total frames in the dataset
``shards``          list of ``{"file", "episode_ids", "n_samples", "sha256"}``
``episodes``        list of per-episode metadata, see below
``split``           the default split: ``{"method", "seed", "val_frac", "test_frac",
                    "train": [ids], "val": [ids], "test": [ids]}``
``extra``           a free dict from the maker (the recorder puts its options here); ``{}``
==================  ========================================================================

Each entry of ``episodes``: ``episode_id`` (int, unique), ``seed`` (the episode's own seed;
``null`` if not known), ``speed_mm_s`` (sliding speed, mm/s; ``null`` if not known),
``trajectory`` (``"line"``, ``"circle"`` or ``null``), ``split`` (``"train"``, ``"val"`` or
``"test"``), ``n_samples``, ``duration_s``, ``shard`` (file name) and ``extra`` (a free dict).

Each shard is an ``np.savez_compressed`` file (no pickled objects) holding one or a few
episodes, concatenated in episode order; per sample:

================  ==================  =====================================================
``frames``        uint8 [N, 3, H, W]  the RGB tactile frame, channel-first (as the env gives)
``force_true``    float32 [N, 3]      the true contact force at the frame's time, N
``ft_measured``   float32 [N, 6]      the F/T sensor's wrench (delayed, filtered, noisy),
                                      N and N·m
``time_s``        float64 [N]         the frame's time since the episode's start, s
``episode_id``    int64 [N]           the episode each sample belongs to
================  ==================  =====================================================

and per episode (length E, in the same order as the samples): ``episodes_id`` int64,
``episodes_speed_mm_s`` float64 (NaN: unknown), ``episodes_trajectory`` unicode (``""``:
unknown), ``episodes_offset`` int64 [E + 1] (episode k is samples
``offset[k]:offset[k+1]``).

Splits
======

Splits are by episode, never by sample: consecutive frames of one episode are nearly
identical, so a sample-level split would leak training frames into the test set. Episodes that
share a seed always land in the same split, so the train, val and test episodes come from
disjoint seeds. :func:`split_episodes` is deterministic in its seed and spreads every
(trajectory, speed) condition over the splits where there are enough episodes.

Windows
=======

:class:`SequenceIndex` enumerates windows of T consecutive frames that lie inside one episode
(never across two). A window ``w`` covers global samples ``global_start[w] + arange(T)`` of
the split's concatenated arrays (see :meth:`TactileDataset.load_split`); its last frame is the
"current" frame.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import hashlib
import json
import os
import re
import shlex
import sys
import zipfile
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.errors import TactileGymError
from tactile_gym.fileio import StagedDir, path_inside

FORMAT_NAME = "tactile_gym.ffpm.dataset"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
TRAJECTORIES = ("line", "circle")
SPLITS = ("train", "val", "test")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class DatasetError(TactileGymError, ValueError):
    """A dataset directory, shard or recording is missing, malformed or inconsistent."""


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode's samples and metadata (arrays as stored, see the module docstring)."""

    episode_id: int
    seed: int | None
    speed_mm_s: float | None
    trajectory: str | None
    split: str
    frames: np.ndarray
    force_true: np.ndarray
    ft_measured: np.ndarray
    time_s: np.ndarray
    extra: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.frames.shape[0])


@dataclass(frozen=True)
class SplitArrays:
    """The episodes of one split, concatenated; ``offsets[k]:offsets[k+1]`` is episode k."""

    split: str
    episode_ids: np.ndarray  # int64 [E]
    offsets: np.ndarray  # int64 [E + 1]
    speed_mm_s: np.ndarray  # float64 [E], NaN = unknown
    trajectory: np.ndarray  # unicode [E], "" = unknown
    frames: np.ndarray  # uint8 [N, 3, H, W]
    force_true: np.ndarray  # float32 [N, 3]
    ft_measured: np.ndarray  # float32 [N, 6]
    time_s: np.ndarray  # float64 [N]

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def index(self, frames: int, stride: int = 1) -> SequenceIndex:
        """The T-frame windows of these episodes, addressing these concatenated arrays."""
        lengths = np.diff(self.offsets)
        pairs = list(zip(self.episode_ids.tolist(), lengths.tolist(), strict=True))
        return SequenceIndex(pairs, frames, stride)


def concat_splits(parts: Sequence[SplitArrays], id_stride: int = 1_000_000) -> SplitArrays:
    """The episodes of several splits (for example a dataset's train split and the train split
    of a second, train-only dataset) as one; part k's episode ids are shifted by k × ``id_stride``
    so that ids stay unique. The frames must have one resolution."""
    if not parts:
        raise DatasetError("concat_splits needs at least one split")
    shapes = {p.frames.shape[1:] for p in parts}
    if len(shapes) > 1:
        raise DatasetError(f"splits with different frame shapes cannot be joined: {sorted(shapes)}")
    if len(parts) == 1:
        return parts[0]
    for p in parts:
        if len(p.episode_ids) and p.episode_ids.max() >= id_stride:
            raise DatasetError(f"episode id {int(p.episode_ids.max())} >= id_stride {id_stride}")
    lengths = np.concatenate([np.diff(p.offsets) for p in parts])
    return SplitArrays(
        split="+".join(p.split for p in parts),
        episode_ids=np.concatenate([p.episode_ids + k * id_stride for k, p in enumerate(parts)]),
        offsets=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        speed_mm_s=np.concatenate([p.speed_mm_s for p in parts]),
        trajectory=np.concatenate([p.trajectory.astype("<U16") for p in parts]),
        frames=np.concatenate([p.frames for p in parts]),
        force_true=np.concatenate([p.force_true for p in parts]),
        ft_measured=np.concatenate([p.ft_measured for p in parts]),
        time_s=np.concatenate([p.time_s for p in parts]),
    )


def sample_windows(candidates: Iterable[SplitArrays], frames: int, n: int = 8) -> np.ndarray:
    """``n`` evenly spaced T-frame windows [n, T, 3, H, W] of the first split that has any
    (export parity checks use real frames: test first, then val, then train)."""
    for arrays in candidates:
        index = arrays.index(frames)
        if len(index):
            pick = np.unique(
                np.linspace(0, len(index) - 1, num=min(n, len(index))).round().astype(np.int64)
            )
            return arrays.frames[index.frame_indices(pick)]
    raise DatasetError(f"no split has a window of {frames} frames")


# ----------------------------------------------------------------------------------------------
# Validation helpers


def _check_episode_arrays(
    frames: np.ndarray, force_true: np.ndarray, ft_measured: np.ndarray, time_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    frames = np.asarray(frames)
    if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[1] != 3:
        raise DatasetError(f"frames must be uint8 [N, 3, H, W]; got {frames.dtype} {frames.shape}")
    n = frames.shape[0]
    if n == 0:
        raise DatasetError("an episode needs at least one frame")
    force_true = np.asarray(force_true, dtype=np.float32)
    ft_measured = np.asarray(ft_measured, dtype=np.float32)
    time_s = np.asarray(time_s, dtype=np.float64)
    if force_true.shape != (n, 3):
        raise DatasetError(f"force_true must be [N, 3] = [{n}, 3]; got {force_true.shape}")
    if ft_measured.shape != (n, 6):
        raise DatasetError(f"ft_measured must be [N, 6] = [{n}, 6]; got {ft_measured.shape}")
    if time_s.shape != (n,):
        raise DatasetError(f"time_s must be [N] = [{n}]; got {time_s.shape}")
    for name, arr in (("force_true", force_true), ("ft_measured", ft_measured), ("time_s", time_s)):
        if not np.all(np.isfinite(arr)):
            raise DatasetError(f"{name} has non-finite values")
    if n > 1 and np.any(np.diff(time_s) <= 0):
        raise DatasetError("time_s must be strictly increasing within an episode")
    return np.ascontiguousarray(frames), force_true, ft_measured, time_s


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def manifest_sha256(data_dir: str | os.PathLike[str]) -> str:
    """sha256 of ``manifest.json``'s bytes; the manifest holds every shard's sha256 in turn."""
    return _sha256_file(Path(data_dir) / MANIFEST)


#: Manifest fields that record when a dataset was written, not what it holds.
_NOT_CONTENT = ("created_utc",)


def content_sha256(data_dir: str | os.PathLike[str]) -> str:
    """sha256 of the manifest without its creation time (canonical JSON): the same for two
    recordings of the same data (same command, config, seeds, hence the same shard hashes), where
    :func:`manifest_sha256` differs. Shard contents are covered through their sha256 entries."""
    m = json.loads((Path(data_dir) / MANIFEST).read_text())
    for k in _NOT_CONTENT:
        m.pop(k, None)
    return hashlib.sha256(json.dumps(m, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def same_dataset(record_dataset: Mapping[str, Any], data_dir: str | os.PathLike[str]) -> bool:
    """Whether a training record's ``dataset`` entry names the dataset in ``data_dir``: by content
    hash where the record has one, else by the manifest's byte hash (older records)."""
    if record_dataset.get("content_sha256"):
        return record_dataset["content_sha256"] == content_sha256(data_dir)
    return record_dataset.get("manifest_sha256") == manifest_sha256(data_dir)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


_SHARD_NAME = re.compile(r"shard_\d+\.npz")


def is_dataset_file(name: str) -> bool:
    """Whether a file name in a dataset folder is the dataset's own (its manifest or a shard)."""
    return name == MANIFEST or _SHARD_NAME.fullmatch(name) is not None


# ----------------------------------------------------------------------------------------------
# Splits


def split_episodes(
    manifest: Mapping[str, Any], val_frac: float = 0.15, test_frac: float = 0.15, seed: int = 0
) -> dict[str, list[int]]:
    """Splits a manifest's episodes into disjoint ``{"train", "val", "test"}`` id lists.

    The unit is the episode *seed* (episodes without one are their own unit), so two splits never
    share a seed. Units are shuffled with ``seed`` inside each (trajectory, speed) condition and
    the conditions are interleaved round-robin before the test and val quotas are cut from the
    front, so a split of enough episodes covers every condition. Quotas are
    ``round(n_units * frac)``, at least 1 whenever ``frac > 0`` and at least 3 units exist,
    leaving train at least one unit.
    """
    if not (0.0 <= val_frac < 1.0 and 0.0 <= test_frac < 1.0 and val_frac + test_frac < 1.0):
        raise DatasetError(f"val_frac={val_frac}, test_frac={test_frac}: each in [0, 1), sum < 1")
    episodes = list(manifest["episodes"])
    units: dict[tuple[str, Any], list[int]] = {}
    cond_of: dict[tuple[str, Any], tuple[str, str]] = {}
    for ep in episodes:
        key = ("seed", ep["seed"]) if ep.get("seed") is not None else ("episode", ep["episode_id"])
        units.setdefault(key, []).append(int(ep["episode_id"]))
        speed = ep.get("speed_mm_s")
        cond_of.setdefault(
            key, (str(ep.get("trajectory")), "nan" if speed is None else f"{speed:.6g}")
        )
    rng = np.random.default_rng(seed)
    by_cond: dict[tuple[str, str], list[tuple[str, Any]]] = {}
    for key in sorted(units, key=lambda k: (k[0], str(k[1]))):
        by_cond.setdefault(cond_of[key], []).append(key)
    queues = []
    for cond in sorted(by_cond):
        keys = by_cond[cond]
        order = rng.permutation(len(keys))
        queues.append([keys[i] for i in order])
    # Round-robin over conditions, starting at a seeded offset so that small datasets do not
    # always put the same condition in the test split.
    start = int(rng.integers(len(queues))) if queues else 0
    queues = queues[start:] + queues[:start]
    interleaved: list[tuple[str, Any]] = []
    while any(queues):
        for q in queues:
            if q:
                interleaved.append(q.pop(0))
    n = len(interleaved)

    def quota(frac: float) -> int:
        if frac <= 0.0 or n == 0:
            return 0
        return max(1, int(round(n * frac))) if n >= 3 else int(round(n * frac))

    n_test, n_val = quota(test_frac), quota(val_frac)
    while n_test + n_val > n - 1 and (n_test + n_val) > 0:
        if n_val >= n_test and n_val > 0:
            n_val -= 1
        else:
            n_test -= 1
    parts = {
        "test": interleaved[:n_test],
        "val": interleaved[n_test : n_test + n_val],
        "train": interleaved[n_test + n_val :],
    }
    return {s: sorted(eid for key in parts[s] for eid in units[key]) for s in SPLITS}


# ----------------------------------------------------------------------------------------------
# Writer


class DatasetWriter:
    """Writes episodes as shards, then the manifest on :meth:`close`.

    ``config`` is the full simulator config dict, ``seed`` the dataset's master seed and
    ``command`` the command line that made it; all three go into the manifest verbatim, and so
    does ``extra`` (a free dict, e.g. the recorder's options). ``fps``
    defaults to ``config["rates"]["camera_hz"]`` when present, else to 1 / median frame interval
    of the first episode. Episodes without an explicit ``split`` are assigned by
    :func:`split_episodes` (with ``val_frac``, ``test_frac``, ``split_seed`` or else ``seed``)
    when the writer closes. Progress display is the caller's.

    Use as a context manager: on an exception the manifest is not written, so the half-written
    directory cannot be loaded by mistake.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        config: Mapping[str, Any],
        seed: int,
        command: str,
        *,
        fps: float | None = None,
        episodes_per_shard: int = 1,
        val_frac: float = 0.15,
        test_frac: float = 0.15,
        split_seed: int | None = None,
        source: str = "simulator",
        overwrite: bool = False,
        extra: Mapping[str, Any] | None = None,
    ) -> None:
        if episodes_per_shard < 1:
            raise DatasetError(f"episodes_per_shard={episodes_per_shard}: must be >= 1")
        if source not in ("simulator", "recording"):
            raise DatasetError(f"source={source!r}: must be 'simulator' or 'recording'")
        self.out_dir = Path(out_dir)
        if (self.out_dir / MANIFEST).exists() and not overwrite:
            raise DatasetError(f"{self.out_dir} already holds a dataset (pass overwrite=True)")
        # Written beside out_dir and swapped in by close(): a failed or killed run leaves the
        # dataset that was there as it was.
        self._stage = StagedDir(self.out_dir, is_dataset_file)
        self.config = json.loads(json.dumps(dict(config), default=_json_default))
        self.seed = int(seed)
        self.command = str(command)
        self.fps = None if fps is None else float(fps)
        if self.fps is None:
            camera_hz = (
                self.config.get("rates", {}).get("camera_hz")
                if isinstance(self.config.get("rates"), dict)
                else None
            )
            if camera_hz is not None:
                self.fps = float(camera_hz)
        self.episodes_per_shard = int(episodes_per_shard)
        self.val_frac, self.test_frac = float(val_frac), float(test_frac)
        self.split_seed = self.seed if split_seed is None else int(split_seed)
        self.source = source
        self.extra = json.loads(json.dumps(dict(extra or {}), default=_json_default))
        self.resolution: tuple[int, int] | None = None
        self._pending: list[EpisodeRecord] = []
        self._episodes: list[dict[str, Any]] = []
        self._shards: list[dict[str, Any]] = []
        self._next_id = 0
        self._closed = False

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def abort(self) -> None:
        """Drops what was written so far; ``out_dir`` keeps what it held before."""
        self._closed = True
        self._stage.abort()

    @property
    def n_episodes(self) -> int:
        return len(self._episodes)

    def add_episode(
        self,
        frames: np.ndarray,
        force_true: np.ndarray,
        ft_measured: np.ndarray,
        time_s: np.ndarray,
        *,
        speed_mm_s: float | None,
        trajectory: str | None,
        seed: int | None,
        split: str | None = None,
        episode_id: int | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> int:
        """Adds one episode (arrays as in the module docstring); returns its episode id."""
        if self._closed:
            raise DatasetError("the writer is closed")
        frames, force_true, ft_measured, time_s = _check_episode_arrays(
            frames, force_true, ft_measured, time_s
        )
        res = (int(frames.shape[2]), int(frames.shape[3]))
        if self.resolution is None:
            self.resolution = res
        elif res != self.resolution:
            raise DatasetError(
                f"frames are {res[0]}x{res[1]}; this dataset is "
                f"{self.resolution[0]}x{self.resolution[1]}"
            )
        if trajectory is not None and trajectory not in TRAJECTORIES:
            raise DatasetError(f"trajectory={trajectory!r}: must be one of {TRAJECTORIES} or None")
        if split is not None and split not in SPLITS:
            raise DatasetError(f"split={split!r}: must be one of {SPLITS} or None")
        if speed_mm_s is not None and not (np.isfinite(speed_mm_s) and speed_mm_s >= 0):
            raise DatasetError(f"speed_mm_s={speed_mm_s}: must be finite and >= 0, or None")
        eid = self._next_id if episode_id is None else int(episode_id)
        if any(e["episode_id"] == eid for e in self._episodes):
            raise DatasetError(f"episode_id {eid} was already added")
        self._next_id = max(self._next_id, eid + 1)
        if self.fps is None and len(time_s) > 1:
            self.fps = float(1.0 / np.median(np.diff(time_s)))
        meta = {
            "episode_id": eid,
            "seed": None if seed is None else int(seed),
            "speed_mm_s": None if speed_mm_s is None else float(speed_mm_s),
            "trajectory": trajectory,
            "split": split,
            "n_samples": int(frames.shape[0]),
            "duration_s": float(time_s[-1] - time_s[0]),
            "shard": None,
            "extra": json.loads(json.dumps(dict(extra or {}), default=_json_default)),
        }
        self._episodes.append(meta)
        self._pending.append(
            EpisodeRecord(
                eid,
                meta["seed"],
                meta["speed_mm_s"],
                trajectory,
                split or "",
                frames,
                force_true,
                ft_measured,
                time_s,
            )
        )
        if len(self._pending) >= self.episodes_per_shard:
            self._flush()
        return eid

    def _flush(self) -> None:
        if not self._pending:
            return
        name = f"shard_{len(self._shards):05d}.npz"
        eps = self._pending
        offsets = np.concatenate([[0], np.cumsum([len(e) for e in eps])]).astype(np.int64)
        arrays = {
            "frames": np.concatenate([e.frames for e in eps]),
            "force_true": np.concatenate([e.force_true for e in eps]),
            "ft_measured": np.concatenate([e.ft_measured for e in eps]),
            "time_s": np.concatenate([e.time_s for e in eps]),
            "episode_id": np.concatenate([np.full(len(e), e.episode_id, np.int64) for e in eps]),
            "episodes_id": np.array([e.episode_id for e in eps], np.int64),
            "episodes_speed_mm_s": np.array(
                [np.nan if e.speed_mm_s is None else e.speed_mm_s for e in eps], np.float64
            ),
            "episodes_trajectory": np.array([e.trajectory or "" for e in eps], dtype="<U16"),
            "episodes_offset": offsets,
        }
        path = self._stage.path / name
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
        ids = [e.episode_id for e in eps]
        self._shards.append(
            {
                "file": name,
                "episode_ids": ids,
                "n_samples": int(offsets[-1]),
                "sha256": _sha256_file(path),
            }
        )
        for meta in self._episodes:
            if meta["episode_id"] in ids:
                meta["shard"] = name
        self._pending = []

    def close(self) -> Path:
        """Writes pending shards and the manifest (with the default split); returns its path."""
        if self._closed:
            return self.out_dir / MANIFEST
        try:
            self._write_manifest()
        except BaseException:
            self.abort()
            raise
        self._stage.commit()
        self._closed = True
        return self.out_dir / MANIFEST

    def _write_manifest(self) -> None:
        self._flush()
        if not self._episodes:
            raise DatasetError("no episodes were added")
        free = [e for e in self._episodes if e["split"] is None]
        if free:
            parts = split_episodes(
                {"episodes": free}, self.val_frac, self.test_frac, self.split_seed
            )
            for s, ids in parts.items():
                for e in free:
                    if e["episode_id"] in ids:
                        e["split"] = s
        fixed = len(self._episodes) - len(free)
        split = {
            "method": "split_episodes"
            if not fixed
            else f"split_episodes ({fixed} episodes fixed by the caller)",
            "seed": self.split_seed,
            "val_frac": self.val_frac,
            "test_frac": self.test_frac,
            **{
                s: sorted(e["episode_id"] for e in self._episodes if e["split"] == s)
                for s in SPLITS
            },
        }
        _check_seed_disjoint(self._episodes)
        assert self.resolution is not None
        manifest = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "source": self.source,
            "command": self.command,
            "seed": self.seed,
            "config": self.config,
            "resolution": list(self.resolution),
            "fps": self.fps,
            "n_samples": int(sum(e["n_samples"] for e in self._episodes)),
            "shards": self._shards,
            "episodes": sorted(self._episodes, key=lambda e: e["episode_id"]),
            "split": split,
            "extra": self.extra,
        }
        text = json.dumps(manifest, indent=1, default=_json_default) + "\n"
        (self._stage.path / MANIFEST).write_text(text, encoding="utf-8")


def _check_seed_disjoint(episodes: Sequence[Mapping[str, Any]]) -> None:
    split_of_seed: dict[int, str] = {}
    for e in episodes:
        if e.get("seed") is None:
            continue
        prev = split_of_seed.setdefault(e["seed"], e["split"])
        if prev != e["split"]:
            raise DatasetError(
                f"seed {e['seed']} appears in both the {prev!r} and {e['split']!r} splits"
            )


# ----------------------------------------------------------------------------------------------
# Reader


class TactileDataset:
    """A loaded dataset: the manifest, plus lazy access to its episodes (one shard cached)."""

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self.manifest = manifest
        self._meta = {int(e["episode_id"]): e for e in manifest["episodes"]}
        self._cached: tuple[str, dict[str, np.ndarray]] | None = None

    @property
    def resolution(self) -> tuple[int, int]:
        h, w = self.manifest["resolution"]
        return int(h), int(w)

    @property
    def fps(self) -> float | None:
        return self.manifest.get("fps")

    def episode_ids(self, split: str | None = None) -> list[int]:
        """Episode ids, all or those of ``split`` (the manifest's default split)."""
        if split is not None and split not in SPLITS:
            raise DatasetError(f"split={split!r}: must be one of {SPLITS}")
        return sorted(eid for eid, e in self._meta.items() if split is None or e["split"] == split)

    def _shard(self, name: str) -> dict[str, np.ndarray]:
        if self._cached is None or self._cached[0] != name:
            self._cached = (name, read_shard(self.root, name))
        return self._cached[1]

    def episode(self, episode_id: int) -> EpisodeRecord:
        meta = self._meta.get(int(episode_id))
        if meta is None:
            raise DatasetError(f"no episode {episode_id} in {self.root}")
        shard = meta.get("shard")
        if not isinstance(shard, str):
            raise DatasetError(
                f"{self.root / MANIFEST}: episode {episode_id} has no shard file name"
            )
        z = self._shard(shard)
        hits = np.flatnonzero(z["episodes_id"] == int(episode_id))
        if len(hits) != 1:
            raise DatasetError(f"shard {self.root / shard} does not hold episode {episode_id}")
        k = int(hits[0])
        a, b = int(z["episodes_offset"][k]), int(z["episodes_offset"][k + 1])
        return EpisodeRecord(
            episode_id=int(episode_id),
            seed=meta["seed"],
            speed_mm_s=meta["speed_mm_s"],
            trajectory=meta["trajectory"],
            split=meta["split"],
            frames=z["frames"][a:b],
            force_true=z["force_true"][a:b],
            ft_measured=z["ft_measured"][a:b],
            time_s=z["time_s"][a:b],
            extra=dict(meta.get("extra") or {}),
        )

    def episodes(self, split: str | None = None) -> Iterator[EpisodeRecord]:
        # Shard order keeps the one-shard cache effective.
        ids = self.episode_ids(split)
        ids.sort(key=lambda i: (self._meta[i]["shard"], i))
        for eid in ids:
            yield self.episode(eid)

    def load_split(
        self, split: str | None, episode_ids: Sequence[int] | None = None
    ) -> SplitArrays:
        """Concatenates the episodes of ``split`` (or the given ids) into memory, in id order.

        Memory: N × 3 × H × W bytes of frames (12 KiB a frame at 64 × 64).
        """
        ids = (
            sorted(int(i) for i in episode_ids)
            if episode_ids is not None
            else self.episode_ids(split)
        )
        eps = sorted(
            (self.episode(i) for i in sorted(ids, key=lambda i: (self._meta[i]["shard"], i))),
            key=lambda e: e.episode_id,
        )
        h, w = self.resolution
        if not eps:
            z3 = np.zeros((0, 3), np.float32)
            return SplitArrays(
                split or "all",
                np.zeros(0, np.int64),
                np.zeros(1, np.int64),
                np.zeros(0),
                np.zeros(0, "<U16"),
                np.zeros((0, 3, h, w), np.uint8),
                z3,
                np.zeros((0, 6), np.float32),
                np.zeros(0),
            )
        return SplitArrays(
            split=split or "all",
            episode_ids=np.array([e.episode_id for e in eps], np.int64),
            offsets=np.concatenate([[0], np.cumsum([len(e) for e in eps])]).astype(np.int64),
            speed_mm_s=np.array(
                [np.nan if e.speed_mm_s is None else e.speed_mm_s for e in eps], np.float64
            ),
            trajectory=np.array([e.trajectory or "" for e in eps], dtype="<U16"),
            frames=np.concatenate([e.frames for e in eps]),
            force_true=np.concatenate([e.force_true for e in eps]),
            ft_measured=np.concatenate([e.ft_measured for e in eps]),
            time_s=np.concatenate([e.time_s for e in eps]),
        )


#: What every shard holds, with its element kind and rank (see the module docstring).
_SHARD_ARRAYS = {
    "frames": ("u", 4),
    "force_true": ("f", 2),
    "ft_measured": ("f", 2),
    "time_s": ("f", 1),
    "episodes_id": ("i", 1),
    "episodes_offset": ("i", 1),
}


def read_shard(root: Path, name: str) -> dict[str, np.ndarray]:
    """The arrays of shard ``name`` of the dataset in ``root`` (which it may not leave); a
    missing, corrupt, truncated or mis-shaped shard is a ``DatasetError`` naming it."""
    path = path_inside(root, name, "shard")
    if not path.is_file():
        raise DatasetError(f"shard {path} is missing")
    try:
        # Opened here: np.load leaks its own handle when the zip cannot be parsed.
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        raise DatasetError(f"shard {path} cannot be read (corrupt or truncated?): {e}") from e
    for key, (kind, ndim) in _SHARD_ARRAYS.items():
        a = arrays.get(key)
        if a is None or a.dtype.kind != kind or a.ndim != ndim:
            raise DatasetError(f"shard {path}: {key!r} is missing or not a {ndim}-D {kind} array")
    offsets = arrays["episodes_offset"]
    if len(offsets) != len(arrays["episodes_id"]) + 1 or offsets[-1] != len(arrays["frames"]):
        raise DatasetError(f"shard {path}: episodes_offset does not match its episodes and frames")
    return arrays


def load_dataset(data_dir: str | os.PathLike[str], verify: bool = False) -> TactileDataset:
    """Opens a dataset directory; ``verify`` also checks every shard's sha256."""
    root = Path(data_dir)
    path = root / MANIFEST
    if not path.exists():
        raise DatasetError(f"{path} does not exist (not a dataset, or its writer never closed)")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path} is not valid JSON: {e}") from e
    if not isinstance(manifest, dict):
        raise DatasetError(f"{path}: not a JSON object")
    if manifest.get("format") != FORMAT_NAME:
        raise DatasetError(f"{path}: format {manifest.get('format')!r}, expected {FORMAT_NAME!r}")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise DatasetError(
            f"{path}: format_version {manifest.get('format_version')}, "
            f"this code reads {FORMAT_VERSION}"
        )
    for key in ("resolution", "shards", "episodes", "split"):
        if key not in manifest:
            raise DatasetError(f"{path}: missing key {key!r}")
    _check_manifest_files(path, manifest)
    if verify:
        for shard in manifest["shards"]:
            digest = _sha256_file(path_inside(root, shard["file"], "shard"))
            if digest != shard["sha256"]:
                raise DatasetError(
                    f"shard {shard['file']}: sha256 {digest} != manifest's {shard['sha256']}"
                )
    return TactileDataset(root, manifest)


def _check_manifest_files(path: Path, manifest: Mapping[str, Any]) -> None:
    """Every episode names a shard, and every shard name stays inside the dataset's folder."""
    root = path.parent
    episodes, shards = manifest["episodes"], manifest["shards"]
    if not isinstance(episodes, list) or not isinstance(shards, list):
        raise DatasetError(f"{path}: 'episodes' and 'shards' must be lists")
    for e in episodes:
        if not isinstance(e, dict) or "episode_id" not in e:
            raise DatasetError(f"{path}: an episode entry without an episode_id: {e!r:.80}")
        if not isinstance(e.get("shard"), str):
            raise DatasetError(f"{path}: episode {e['episode_id']} has no 'shard' file name")
        path_inside(root, e["shard"], f"{path}: episode {e['episode_id']}'s shard")
    for sh in shards:
        if not isinstance(sh, dict) or not isinstance(sh.get("file"), str):
            raise DatasetError(f"{path}: a shard entry without a 'file' name: {sh!r:.80}")
        path_inside(root, sh["file"], f"{path}: shard")


# ----------------------------------------------------------------------------------------------
# Windows


class SequenceIndex:
    """All windows of ``frames`` consecutive samples inside single episodes.

    ``episodes`` is a sequence of ``(episode_id, n_samples)`` in the order the episodes are
    concatenated (or a mapping id -> n_samples, taken in its iteration order). Window ``w``
    starts at sample ``starts[w]`` of episode ``episode_id[w]``, which is global sample
    ``global_starts[w]`` of the concatenation. Episodes shorter than ``frames`` contribute none,
    and the first ``frames - 1`` samples of each episode are never a window's last frame.
    """

    def __init__(
        self, episodes: Sequence[tuple[int, int]] | Mapping[int, int], frames: int, stride: int = 1
    ) -> None:
        if frames < 1 or stride < 1:
            raise DatasetError(f"frames={frames}, stride={stride}: both must be >= 1")
        items = (
            list(episodes.items())
            if isinstance(episodes, Mapping)
            else [tuple(x) for x in episodes]
        )
        self.frames = int(frames)
        self.stride = int(stride)
        ep_ids, starts, gstarts = [], [], []
        offset = 0
        for eid, n in items:
            s = np.arange(0, max(0, int(n) - self.frames + 1), self.stride, dtype=np.int64)
            ep_ids.append(np.full(len(s), int(eid), np.int64))
            starts.append(s)
            gstarts.append(s + offset)
            offset += int(n)
        self.n_total_samples = offset
        self.episode_id = np.concatenate(ep_ids) if ep_ids else np.zeros(0, np.int64)
        self.starts = np.concatenate(starts) if starts else np.zeros(0, np.int64)
        self.global_starts = np.concatenate(gstarts) if gstarts else np.zeros(0, np.int64)

    def __len__(self) -> int:
        return int(self.global_starts.shape[0])

    def frame_indices(self, windows: np.ndarray | Sequence[int]) -> np.ndarray:
        """Global sample indices [len(windows), T] of the given windows, oldest first."""
        w = np.asarray(windows, dtype=np.int64)
        return self.global_starts[w][:, None] + np.arange(self.frames, dtype=np.int64)[None, :]

    def last_indices(self, windows: np.ndarray | Sequence[int] | None = None) -> np.ndarray:
        """Global index of each window's last (current) frame."""
        g = (
            self.global_starts
            if windows is None
            else self.global_starts[np.asarray(windows, np.int64)]
        )
        return g + self.frames - 1

    def batches(
        self,
        batch_size: int,
        shuffle: bool = False,
        seed: int | np.random.Generator | None = None,
        drop_last: bool = False,
    ) -> Iterator[np.ndarray]:
        """Yields arrays of window numbers; shuffled with ``seed`` (an int or a Generator)."""
        if batch_size < 1:
            raise DatasetError(f"batch_size={batch_size}: must be >= 1")
        order = np.arange(len(self), dtype=np.int64)
        if shuffle:
            rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
            order = rng.permutation(order)
        stop = len(order) - (len(order) % batch_size if drop_last else 0)
        for i in range(0, stop, batch_size):
            yield order[i : i + batch_size]

    def n_batches(self, batch_size: int, drop_last: bool = False) -> int:
        return len(self) // batch_size if drop_last else -(-len(self) // batch_size)


# ----------------------------------------------------------------------------------------------
# Real recordings


_NUMBER = re.compile(r"\d+(?:\.\d+)?")
_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_FT_COLUMNS = ("t", "fx", "fy", "fz", "tx", "ty", "tz")


def _frame_number(name: str) -> float:
    nums = _NUMBER.findall(Path(name).stem)
    if not nums:
        raise DatasetError(f"frame file {name!r} has no number (timestamp or index) in its name")
    return float(nums[-1])


def _csv_rows(csv_path: str | os.PathLike[str]) -> list[list[float]]:
    """The t, fx, ..., tz numbers of every non-blank row; every one must be finite."""
    try:
        with open(csv_path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            try:
                header = [h.strip().lower() for h in next(reader)]
            except StopIteration:
                raise DatasetError(f"{csv_path} is empty") from None
            missing = [c for c in _FT_COLUMNS if c not in header]
            if missing:
                raise DatasetError(f"{csv_path}: missing columns {missing}; header is {header}")
            cols = [header.index(c) for c in _FT_COLUMNS]
            rows = []
            for line_no, row in enumerate(reader, start=2):
                if row and any(c.strip() for c in row):
                    rows.append(_csv_numbers(csv_path, line_no, row, cols))
    except UnicodeDecodeError as e:
        raise DatasetError(f"{csv_path} is not UTF-8 text ({e.reason} at byte {e.start})") from e
    except OSError as e:
        raise DatasetError(f"cannot read the F/T CSV {csv_path}: {e.strerror or e}") from e
    return rows


def _csv_numbers(path: Any, line_no: int, row: list[str], cols: list[int]) -> list[float]:
    values = []
    for name, c in zip(_FT_COLUMNS, cols, strict=True):
        try:
            v = float(row[c])
        except IndexError:
            raise DatasetError(f"{path}:{line_no}: no value in column {name!r}") from None
        except ValueError:
            raise DatasetError(
                f"{path}:{line_no}: column {name!r} is {row[c]!r}, not a number"
            ) from None
        if not np.isfinite(v):
            raise DatasetError(f"{path}:{line_no}: column {name!r} is {row[c].strip()}, not finite")
        values.append(v)
    return values


def read_ft_csv(csv_path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Reads a CSV with a header holding (any order, any case) t, fx, fy, fz, tx, ty, tz.

    Returns (t [M] float64, wrench [M, 6] float32) sorted by t; duplicate times, non-numbers and
    non-finite numbers (in any row, used or not) are errors naming the row and column.
    """
    rows = _csv_rows(csv_path)
    if len(rows) < 2:
        raise DatasetError(f"{csv_path}: needs at least two F/T readings")
    data = np.array(rows, dtype=np.float64)
    data = data[np.argsort(data[:, 0], kind="stable")]
    if np.any(np.diff(data[:, 0]) <= 0):
        raise DatasetError(f"{csv_path}: duplicate timestamps")
    return data[:, 0], data[:, 1:].astype(np.float32)


def _load_frame(path: Path, resolution: int) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError  # Pillow ships with matplotlib.

    try:
        with Image.open(path) as f:
            im = f.convert("RGB")
    except (
        UnidentifiedImageError,
        Image.DecompressionBombError,
        OSError,
        SyntaxError,
        ValueError,
    ) as e:
        # Pillow reports truncated or corrupt files as any of these.
        raise DatasetError(f"frame {path} is not a readable image: {e}") from e
    w, h = im.size
    side = min(w, h)
    left, top = (w - side) // 2, (h - side) // 2
    im = im.crop((left, top, left + side, top + side))
    if side != resolution:
        im = im.resize((resolution, resolution), Image.Resampling.BILINEAR)
    return np.asarray(im, dtype=np.uint8).transpose(2, 0, 1).copy()


def _finite_or_none(name: str, value: float | None, *, positive: bool = False) -> None:
    if value is None:
        return
    if not np.isfinite(value) or (positive and value <= 0):
        raise DatasetError(
            f"{name}={value}: must be a finite number" + (" > 0" if positive else "")
        )


def _check_import_options(
    resolution: int, names: str, fps: float | None, time_unit: str, split: str, **numbers: Any
) -> str:
    """Refuses bad import options before anything is read; returns ``names`` resolved."""
    if not 8 <= resolution <= 1024:
        raise DatasetError(f"resolution={resolution}: must be in [8, 1024]")
    if time_unit not in _TIME_UNITS:
        raise DatasetError(f"time_unit={time_unit!r}: must be one of {sorted(_TIME_UNITS)}")
    if names not in ("auto", "time", "index"):
        raise DatasetError(f"names={names!r}: must be 'auto', 'time' or 'index'")
    if split not in (*SPLITS, "auto"):
        raise DatasetError(f"split={split!r}: must be one of {SPLITS} or 'auto'")
    if split == "auto" and numbers["chunk_s"] is None:
        raise DatasetError("split='auto' needs chunk_s (a single episode cannot be split)")
    _finite_or_none("fps", fps, positive=True)
    _finite_or_none("chunk_s", numbers["chunk_s"], positive=True)
    _finite_or_none("time_offset_s", numbers["time_offset_s"])
    _finite_or_none("speed_mm_s", numbers["speed_mm_s"])
    if numbers["seed"] < 0:
        raise DatasetError(f"seed={numbers['seed']}: must be >= 0")
    if names == "auto":
        names = "index" if fps is not None else "time"
    if names == "index" and fps is None:
        raise DatasetError("frames named by index need fps > 0")
    return names


def _frame_files(frames_dir: Path) -> tuple[list[Path], np.ndarray]:
    """The image files of ``frames_dir`` in the order of the numbers in their names."""
    if not frames_dir.is_dir():
        raise DatasetError(f"{frames_dir} is not a directory")
    files = [p for p in frames_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()]
    if not files:
        raise DatasetError(f"{frames_dir} has no image files ({', '.join(IMAGE_SUFFIXES)})")
    numbers = np.array([_frame_number(p.name) for p in files])
    order = np.argsort(numbers, kind="stable")
    numbers = numbers[order]
    if np.any(np.diff(numbers) <= 0):
        raise DatasetError(f"{frames_dir}: two frames share the number in their names")
    return [files[i] for i in order], numbers


def _episode_bounds(t_frames: np.ndarray, chunk_s: float | None) -> list[tuple[int, int]]:
    """``[start, stop)`` frame ranges: the whole recording, or consecutive ``chunk_s`` pieces."""
    if chunk_s is None:
        return [(0, len(t_frames))]
    k = np.floor((t_frames - t_frames[0]) / chunk_s).astype(np.int64)
    cuts = [0, *(np.flatnonzero(np.diff(k)) + 1).tolist(), len(t_frames)]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


@dataclass(frozen=True)
class _Recording:
    """The frames of a recording that fall inside its F/T CSV's span, with their wrenches."""

    files: list[Path]
    t_frames: np.ndarray  # float64 [N], s
    ft: np.ndarray  # float32 [N, 6], interpolated at t_frames
    frames_found: int
    frames_dropped: int


def _match_recording(
    files: list[Path], t_frames: np.ndarray, csv_path: str | os.PathLike[str]
) -> _Recording:
    t_ft, wrench = read_ft_csv(csv_path)
    keep = (t_frames >= t_ft[0]) & (t_frames <= t_ft[-1])
    if not keep.any():
        raise DatasetError(
            f"no frame time falls inside the CSV's span [{t_ft[0]:.6g}, {t_ft[-1]:.6g}] s "
            f"(frames span [{t_frames[0]:.6g}, {t_frames[-1]:.6g}] s); "
            "check names/time_unit/time_offset_s"
        )
    kept = t_frames[keep]
    ft = np.stack(
        [np.interp(kept, t_ft, wrench[:, j].astype(np.float64)) for j in range(6)], axis=1
    ).astype(np.float32)
    return _Recording(
        [f for f, k in zip(files, keep, strict=True) if k],
        kept,
        ft,
        frames_found=len(files),
        frames_dropped=int((~keep).sum()),
    )


def import_recording(
    frames_dir: str | os.PathLike[str],
    csv_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    resolution: int = 64,
    names: str = "auto",
    fps: float | None = None,
    time_unit: str = "s",
    time_offset_s: float = 0.0,
    speed_mm_s: float | None = None,
    trajectory: str | None = None,
    split: str = "test",
    chunk_s: float | None = None,
    seed: int = 0,
    command: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Converts a real TacTip recording into a dataset; returns the manifest's path.

    ``frames_dir`` holds image files (png/jpg/bmp/tif) whose names end in a number: a timestamp
    (``names="time"``, in ``time_unit``) or a frame index (``names="index"``, at ``fps`` frames
    per second, index 0 at t = 0). ``names="auto"`` means index if ``fps`` is given, else time.
    ``csv_path`` has columns t, fx, fy, fz, tx, ty, tz (t in seconds, on the frames' clock
    after adding ``time_offset_s`` to each frame time, e.g. to undo a known F/T latency); every
    number in it must be finite.

    Each frame gets the F/T reading linearly interpolated at its time: the force as
    ``force_true`` (on a real bench the F/T sensor is the reference) and the whole wrench as
    ``ft_measured``. Frames outside the CSV's time span are dropped, never extrapolated.
    Frames are centre-cropped to a square and resized to ``resolution`` px (bilinear).

    The recording is one episode in ``split``, or, with ``chunk_s``, consecutive episodes of
    ``chunk_s`` seconds (each its own seed unit) that ``split="auto"`` spreads over train / val /
    test with :func:`split_episodes`. A dataset already in ``out_dir`` (replaced only with
    ``overwrite``) stays as it was unless the import succeeds.
    """
    frames_dir = Path(frames_dir)
    names = _check_import_options(
        resolution, names, fps, time_unit, split,
        chunk_s=chunk_s, time_offset_s=time_offset_s, speed_mm_s=speed_mm_s, seed=seed,
    )  # fmt: skip
    files, numbers = _frame_files(frames_dir)
    t_frames = (numbers / fps if names == "index" else numbers * _TIME_UNITS[time_unit]) + float(
        time_offset_s
    )
    rec = _match_recording(files, t_frames, csv_path)
    frames = np.stack([_load_frame(p, resolution) for p in rec.files])
    if fps is None:
        fps = float(1.0 / np.median(np.diff(rec.t_frames))) if len(rec.t_frames) > 1 else None
    options = {
        "source": "recording",
        "frames_dir": str(frames_dir),
        "csv": str(csv_path),
        "resolution": resolution,
        "names": names,
        "time_unit": time_unit,
        "time_offset_s": time_offset_s,
        "chunk_s": chunk_s,
        "crop": "centre square",
        "resize": "bilinear",
        "frames_found": rec.frames_found,
        "frames_dropped_outside_csv": rec.frames_dropped,
    }
    writer = DatasetWriter(
        out_dir,
        options,
        seed,
        shlex.join(sys.argv) if command is None else command,
        fps=fps,
        source="recording",
        overwrite=overwrite,
        split_seed=seed,
    )
    with writer:
        _add_recording_episodes(writer, rec, frames, chunk_s, split, speed_mm_s, trajectory, seed)
    return writer.out_dir / MANIFEST


def _add_recording_episodes(
    writer: DatasetWriter, rec: _Recording, frames: np.ndarray, chunk_s: float | None,
    split: str, speed_mm_s: float | None, trajectory: str | None, seed: int,
) -> None:  # fmt: skip
    """The recording as one episode, or ``chunk_s`` pieces, each its own seed unit."""
    for i, (a, b) in enumerate(_episode_bounds(rec.t_frames, chunk_s)):
        writer.add_episode(
            frames[a:b],
            rec.ft[a:b, :3],
            rec.ft[a:b],
            rec.t_frames[a:b] - rec.t_frames[a],
            speed_mm_s=speed_mm_s,
            trajectory=trajectory,
            seed=seed * 1_000_003 + i,
            split=None if split == "auto" else split,
            extra={
                "time_origin_s": float(rec.t_frames[a]),
                "files": [rec.files[a].name, rec.files[b - 1].name],
            },
        )


# ----------------------------------------------------------------------------------------------
# CLI: `tactile-gym dataset import-recording ...`


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``import-recording`` to the ``tactile-gym dataset`` group's sub-parsers."""
    from tactile_gym.commands.options import (
        add_command,
        add_seed_option,
        finite_float,
        positive_float,
    )

    p = add_command(
        subparsers,
        "import-recording",
        "convert a real TacTip recording (image frames + F/T CSV) into an FFPM dataset",
        import_recording.__doc__,
    )
    p.add_argument(
        "--frames", required=True, type=Path, help="folder of frames named by timestamp or index"
    )
    p.add_argument("--csv", required=True, type=Path, help="CSV with columns t,fx,fy,fz,tx,ty,tz")
    p.add_argument("--out", required=True, type=Path, help="output dataset folder")
    p.add_argument("--resolution", type=int, default=64, help="square frame size, px (default 64)")
    p.add_argument(
        "--names",
        choices=("auto", "time", "index"),
        default="auto",
        help="what the number in a frame's name is (auto: index if --fps, else time)",
    )
    p.add_argument(
        "--fps", type=positive_float, default=None, help="frame rate, for frames named by index"
    )
    p.add_argument(
        "--time-unit", choices=sorted(_TIME_UNITS), default="s", help="unit of timestamps in names"
    )
    p.add_argument(
        "--time-offset-s",
        type=finite_float,
        default=0.0,
        help="added to frame times before matching the CSV",
    )
    p.add_argument(
        "--speed-mm-s", type=finite_float, default=None, help="the sliding speed, if known"
    )
    p.add_argument("--trajectory", choices=TRAJECTORIES, default=None, help="the path, if known")
    p.add_argument(
        "--split",
        choices=(*SPLITS, "auto"),
        default="test",
        help="split of the episode(s); auto needs --chunk-s (default test)",
    )
    p.add_argument(
        "--chunk-s",
        type=positive_float,
        default=None,
        help="cut the recording into episodes this long",
    )
    add_seed_option(p, "seed of the episodes (default 0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset in --out")
    p.set_defaults(func=run)
    return p


#: ``import_recording`` keywords taken from the options of the same names.
_IMPORT_OPTIONS = (
    "resolution", "names", "fps", "time_unit", "time_offset_s", "speed_mm_s", "trajectory",
    "split", "chunk_s", "seed", "overwrite",
)  # fmt: skip


def run(args: argparse.Namespace) -> int:
    options = {k: getattr(args, k) for k in _IMPORT_OPTIONS}
    path = import_recording(args.frames, args.csv, args.out, **options)
    m = json.loads(path.read_text())
    print(
        f"wrote {path}: {len(m['episodes'])} episode(s), {m['n_samples']} frames at "
        f"{m['resolution'][0]}x{m['resolution'][1]}, "
        f"{m['config']['frames_dropped_outside_csv']} dropped"
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from tactile_gym.cli import Parser, run_command

    parser = Parser(prog="python -m tactile_gym.ffpm.dataset")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return run_command(parser.prog, args.func, args)


if __name__ == "__main__":
    raise SystemExit(main())
