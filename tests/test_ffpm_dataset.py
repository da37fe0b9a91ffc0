"""The FFPM dataset format: round trip, splits, windows, and the real-recording importer."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from PIL import Image

from tactile_gym.ffpm import dataset as dsmod
from tactile_gym.ffpm.dataset import (
    DatasetError,
    DatasetWriter,
    SequenceIndex,
    import_recording,
    load_dataset,
    manifest_sha256,
    split_episodes,
)
from tactile_gym.ffpm.synthetic import make_synthetic_dataset


def _episode(rng: np.random.Generator, n: int, res: int = 32) -> tuple[np.ndarray, ...]:
    frames = rng.integers(0, 256, size=(n, 3, res, res), dtype=np.uint8)
    force = rng.normal(size=(n, 3)).astype(np.float32)
    ft = rng.normal(size=(n, 6)).astype(np.float32)
    t = np.arange(n) * 0.02 + rng.uniform(0, 1)
    return frames, force, ft, t


def test_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    config = {"rates": {"camera_hz": 50}, "plate": {"roughness_rms_m": 1e-4}}
    eps = [_episode(rng, n) for n in (5, 9, 3)]
    meta = [(20.0, "line", 11), (150.0, "circle", 12), (50.0, "line", 13)]
    with DatasetWriter(
        tmp_path / "d", config, seed=7, command="tactile-gym dataset --seed 7", episodes_per_shard=2
    ) as w:
        for (frames, force, ft, t), (speed, traj, seed) in zip(eps, meta, strict=True):
            w.add_episode(frames, force, ft, t, speed_mm_s=speed, trajectory=traj, seed=seed)
    ds = load_dataset(tmp_path / "d", verify=True)
    m = ds.manifest
    assert m["format_version"] == 1 and m["seed"] == 7 and m["config"] == config
    assert m["command"] == "tactile-gym dataset --seed 7"
    assert m["resolution"] == [32, 32] and m["fps"] == 50.0 and m["n_samples"] == 17
    assert [s["episode_ids"] for s in m["shards"]] == [[0, 1], [2]]
    for eid, ((frames, force, ft, t), (speed, traj, seed)) in enumerate(
        zip(eps, meta, strict=True)
    ):
        e = ds.episode(eid)
        assert e.frames.dtype == np.uint8 and np.array_equal(e.frames, frames)
        assert e.force_true.dtype == np.float32 and np.array_equal(e.force_true, force)
        assert (
            np.array_equal(e.ft_measured, ft)
            and e.time_s.dtype == np.float64
            and np.array_equal(e.time_s, t)
        )
        assert (e.speed_mm_s, e.trajectory, e.seed) == (speed, traj, seed)
        assert e.split in ("train", "val", "test")
    # Shards hold plain arrays only (readable without pickle), with per-episode scalars.
    with np.load(tmp_path / "d" / "shard_00000.npz", allow_pickle=False) as z:
        assert list(z["episodes_id"]) == [0, 1] and list(z["episodes_offset"]) == [0, 5, 14]
        assert list(z["episodes_trajectory"]) == ["line", "circle"]
        assert list(z["episode_id"]) == [0] * 5 + [1] * 9
    assert len(manifest_sha256(tmp_path / "d")) == 64


def test_unclosed_or_tampered_dataset_is_refused(tmp_path):
    rng = np.random.default_rng(2)
    w = DatasetWriter(tmp_path / "d", {}, seed=0, command="x")
    w.add_episode(*_episode(rng, 4), speed_mm_s=20.0, trajectory="line", seed=0)
    with pytest.raises(DatasetError, match="manifest.json"):
        load_dataset(tmp_path / "d")
    w.close()
    load_dataset(tmp_path / "d", verify=True)
    with np.load(tmp_path / "d" / "shard_00000.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["force_true"] = arrays["force_true"] + 1
    np.savez_compressed(tmp_path / "d" / "shard_00000.npz", **arrays)
    with pytest.raises(DatasetError, match="sha256"):
        load_dataset(tmp_path / "d", verify=True)


def test_writer_validates(tmp_path):
    rng = np.random.default_rng(3)
    w = DatasetWriter(tmp_path / "d", {}, seed=0, command="x")
    frames, force, ft, t = _episode(rng, 4)
    with pytest.raises(DatasetError, match="uint8"):
        w.add_episode(
            frames.astype(np.float32), force, ft, t, speed_mm_s=20.0, trajectory="line", seed=0
        )
    with pytest.raises(DatasetError, match="ft_measured"):
        w.add_episode(frames, force, ft[:, :3], t, speed_mm_s=20.0, trajectory="line", seed=0)
    with pytest.raises(DatasetError, match="increasing"):
        w.add_episode(frames, force, ft, t[::-1].copy(), speed_mm_s=20.0, trajectory="line", seed=0)
    with pytest.raises(DatasetError, match="trajectory"):
        w.add_episode(frames, force, ft, t, speed_mm_s=20.0, trajectory="zigzag", seed=0)
    w.add_episode(frames, force, ft, t, speed_mm_s=20.0, trajectory="line", seed=0)
    with pytest.raises(DatasetError, match="64x64"):
        w.add_episode(*_episode(rng, 4, res=64), speed_mm_s=20.0, trajectory="line", seed=1)
    # Two episodes with one seed may not be put in different splits.
    w.add_episode(frames, force, ft, t, speed_mm_s=20.0, trajectory="line", seed=5, split="train")
    w.add_episode(frames, force, ft, t, speed_mm_s=20.0, trajectory="line", seed=5, split="test")
    with pytest.raises(DatasetError, match="seed 5"):
        w.close()


def _fake_manifest(n: int, shared_seeds: bool = False) -> dict:
    speeds = (20.0, 50.0, 100.0, 150.0)
    eps = []
    for i in range(n):
        seed = i // 2 if shared_seeds else 1000 + i
        eps.append(
            {
                "episode_id": i,
                "seed": seed,
                "speed_mm_s": speeds[i % 4],
                "trajectory": ("line", "circle")[(i // 4) % 2],
            }
        )
    return {"episodes": eps}


@pytest.mark.parametrize("shared_seeds", [False, True])
def test_split_episodes_disjoint_by_episode_and_seed(shared_seeds):
    m = _fake_manifest(40, shared_seeds)
    parts = split_episodes(m, val_frac=0.2, test_frac=0.2, seed=3)
    ids = [set(parts[s]) for s in ("train", "val", "test")]
    assert not (ids[0] & ids[1]) and not (ids[0] & ids[2]) and not (ids[1] & ids[2])
    assert set().union(*ids) == set(range(40))
    seed_of = {e["episode_id"]: e["seed"] for e in m["episodes"]}
    seeds = [{seed_of[i] for i in s} for s in ids]
    assert not (seeds[0] & seeds[1]) and not (seeds[0] & seeds[2]) and not (seeds[1] & seeds[2])
    units = 20 if shared_seeds else 40
    assert len(seeds[2]) == round(units * 0.2) and len(seeds[1]) == round(units * 0.2)
    assert parts == split_episodes(m, val_frac=0.2, test_frac=0.2, seed=3)  # deterministic
    # Stratified: the test split covers every speed when there are enough episodes.
    speed_of = {e["episode_id"]: e["speed_mm_s"] for e in m["episodes"]}
    assert {speed_of[i] for i in parts["test"]} == {20.0, 50.0, 100.0, 150.0}


def test_split_episodes_small_and_invalid():
    parts = split_episodes(_fake_manifest(3), val_frac=0.1, test_frac=0.1, seed=0)
    assert [len(parts[s]) for s in ("train", "val", "test")] == [1, 1, 1]
    parts = split_episodes(_fake_manifest(1), val_frac=0.2, test_frac=0.2, seed=0)
    assert parts["train"] == [0] and parts["val"] == [] and parts["test"] == []
    with pytest.raises(DatasetError):
        split_episodes(_fake_manifest(5), val_frac=0.6, test_frac=0.5)


def test_default_split_is_stored_and_used(tmp_path):
    make_synthetic_dataset(
        tmp_path / "d", n_episodes=10, frames_per_episode=6, val_frac=0.2, test_frac=0.2, seed=4
    )
    ds = load_dataset(tmp_path / "d")
    split = ds.manifest["split"]
    assert split["seed"] == 4 and split["val_frac"] == 0.2
    for s in ("train", "val", "test"):
        assert split[s] == ds.episode_ids(s)
        assert split[s] == sorted(
            e["episode_id"] for e in ds.manifest["episodes"] if e["split"] == s
        )
    assert split_episodes(ds.manifest, 0.2, 0.2, 4) == {
        s: split[s] for s in ("train", "val", "test")
    }
    assert len(split["test"]) == 2 and len(split["val"]) == 2 and len(split["train"]) == 6
    arrays = ds.load_split("test")
    assert list(arrays.episode_ids) == split["test"] and len(arrays) == 12


def test_windows_never_cross_episodes():
    idx = SequenceIndex([(10, 5), (11, 2), (12, 7)], frames=3)
    assert len(idx) == 3 + 0 + 5
    owner = np.repeat([10, 11, 12], [5, 2, 7])
    fi = idx.frame_indices(np.arange(len(idx)))
    assert fi.shape == (8, 3)
    for w, row in enumerate(fi):
        assert np.all(np.diff(row) == 1)
        assert set(owner[row]) == {idx.episode_id[w]}
    assert list(idx.last_indices()) == [2, 3, 4, 9, 10, 11, 12, 13]
    assert len(SequenceIndex({1: 7}, frames=3, stride=2)) == 3
    assert len(SequenceIndex([(1, 2)], frames=3)) == 0
    # Batches cover every window once, shuffled reproducibly.
    b1 = np.concatenate(list(idx.batches(3, shuffle=True, seed=0)))
    b2 = np.concatenate(list(idx.batches(3, shuffle=True, seed=0)))
    assert sorted(b1) == list(range(8)) and np.array_equal(b1, b2)


def test_windows_on_a_loaded_split(tmp_path):
    make_synthetic_dataset(tmp_path / "d", n_episodes=5, frames_per_episode=7, episodes_per_shard=2)
    arrays = load_dataset(tmp_path / "d").load_split("train")
    idx = arrays.index(4)
    per_sample_episode = np.repeat(arrays.episode_ids, np.diff(arrays.offsets))
    assert len(idx) == len(arrays.episode_ids) * (7 - 4 + 1)
    for row in idx.frame_indices(np.arange(len(idx))):
        assert len(set(per_sample_episode[row])) == 1
        assert np.all(np.diff(arrays.time_s[row]) > 0)


def _write_recording(root, names, times_s, size=(48, 40)):
    root.mkdir()
    for k, name in enumerate(names):
        img = np.zeros((size[1], size[0], 3), np.uint8)
        img[..., 0] = 20 + 10 * k  # frame k is uniformly red = 20 + 10 k
        img[..., 1] = 100
        Image.fromarray(img).save(root / name)
    return times_s


def _write_csv(path, t):
    with open(path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["t", "fx", "fy", "fz", "tx", "ty", "tz", "extra"])
        for ti in t:
            wr.writerow([f"{ti:.6f}", 10 * (ti - t[0]), -ti + t[0], 2.0, 0.1, 0.2, 0.3, "ignored"])


def test_import_recording_by_index(tmp_path):
    # Indices 0, 2, ..., 10 at 20 fps: t = 0 ... 0.5 s; "frame_10" sorts before "frame_2" as text.
    names = [f"frame_{i}.png" for i in range(0, 12, 2)]
    _write_recording(tmp_path / "frames", names, None)
    _write_csv(tmp_path / "ft.csv", np.arange(5, 61) / 100.0)  # 0.05 ... 0.60 s
    rc = dsmod.main(
        [
            "import-recording",
            "--frames",
            str(tmp_path / "frames"),
            "--csv",
            str(tmp_path / "ft.csv"),
            "--out",
            str(tmp_path / "out"),
            "--resolution",
            "32",
            "--fps",
            "20",
            "--speed-mm-s",
            "50",
        ]
    )
    assert rc == 0
    ds = load_dataset(tmp_path / "out", verify=True)
    m = ds.manifest
    assert m["source"] == "recording" and m["resolution"] == [32, 32] and m["fps"] == 20.0
    assert m["config"]["frames_dropped_outside_csv"] == 1  # t = 0 precedes the first F/T reading
    e = ds.episode(0)
    assert e.split == "test" and e.speed_mm_s == 50.0 and e.frames.shape == (5, 3, 32, 32)
    assert np.allclose(e.time_s, [0.0, 0.1, 0.2, 0.3, 0.4])
    assert np.allclose(
        e.force_true[:, 0], 10 * (np.array([0.1, 0.2, 0.3, 0.4, 0.5]) - 0.05), atol=1e-5
    )
    assert np.allclose(e.force_true[:, 2], 2.0) and np.array_equal(
        e.ft_measured[:, :3], e.force_true
    )
    assert np.allclose(e.ft_measured[:, 3:], [0.1, 0.2, 0.3])
    # Numeric order, not text order: kept frames are k = 1..5, red = 30 ... 70 everywhere.
    assert [int(v) for v in e.frames[:, 0, 16, 16]] == [30, 40, 50, 60, 70]
    assert np.all(e.frames[:, 1] == 100)


def test_import_recording_by_timestamp_in_chunks(tmp_path):
    t0 = 1_700_000_000.0
    times = t0 + np.arange(12) * 0.05
    names = [f"{round(t * 1000)}.png" for t in times]  # milliseconds
    _write_recording(tmp_path / "frames", names, times)
    _write_csv(tmp_path / "ft.csv", t0 - 0.1 + np.arange(100) * 0.01)
    path = import_recording(
        tmp_path / "frames",
        tmp_path / "ft.csv",
        tmp_path / "out",
        resolution=32,
        time_unit="ms",
        chunk_s=0.149,
        split="auto",
        trajectory="circle",
        command="test",
    )
    m = json.loads(path.read_text())
    assert m["n_samples"] == 12 and len(m["episodes"]) == 4 and m["command"] == "test"
    assert abs(m["fps"] - 20.0) < 1e-3
    parts = [set(m["split"][s]) for s in ("train", "val", "test")]
    assert sum(len(p) for p in parts) == 4 and not (parts[0] & parts[2]) and parts[2] and parts[0]
    e = load_dataset(tmp_path / "out").episode(1)
    assert e.trajectory == "circle" and np.allclose(e.time_s, [0.0, 0.05, 0.1], atol=1e-6)
    assert np.allclose(e.force_true[:, 0], 10 * (times[3:6] - (t0 - 0.1)), atol=1e-3)
    with pytest.raises(DatasetError, match="no frame time"):
        import_recording(
            tmp_path / "frames",
            tmp_path / "ft.csv",
            tmp_path / "out2",
            resolution=32,
            time_unit="s",
        )


def test_content_hash_ignores_the_creation_time(tmp_path):
    import shutil

    a = tmp_path / "a"
    make_synthetic_dataset(a, n_episodes=3, frames_per_episode=6, resolution=16, seed=4)
    b = tmp_path / "b"
    shutil.copytree(a, b)
    m = json.loads((b / "manifest.json").read_text())
    m["created_utc"] = (
        "2000-01-01T00:00:00+00:00"  # a re-recording of the same data, at another time
    )
    (b / "manifest.json").write_text(json.dumps(m, indent=1))
    assert dsmod.manifest_sha256(a) != dsmod.manifest_sha256(b)
    assert dsmod.content_sha256(a) == dsmod.content_sha256(b)
    new_record = {
        "manifest_sha256": dsmod.manifest_sha256(a),
        "content_sha256": dsmod.content_sha256(a),
    }
    old_record = {"manifest_sha256": dsmod.manifest_sha256(a)}
    assert (
        dsmod.same_dataset(new_record, b)
        and not dsmod.same_dataset(old_record, b)
        and dsmod.same_dataset(old_record, a)
    )
    m["seed"] = 99  # a different dataset
    (b / "manifest.json").write_text(json.dumps(m, indent=1))
    assert not dsmod.same_dataset(new_record, b)


def test_sample_windows_takes_the_first_split_with_windows(tmp_path):
    make_synthetic_dataset(
        tmp_path / "d", n_episodes=5, frames_per_episode=10, resolution=16, seed=2
    )
    ds = dsmod.load_dataset(tmp_path / "d")
    test = ds.load_split("test")
    got = dsmod.sample_windows([ds.load_split("test"), ds.load_split("train")], 4, n=3)
    assert got.shape == (3, 4, 3, 16, 16)
    np.testing.assert_array_equal(got[0], test.frames[:4])  # the first window of the first split
    with pytest.raises(dsmod.DatasetError, match="no split has a window of 20 frames"):
        dsmod.sample_windows([test], 20)
