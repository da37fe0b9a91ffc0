"""No data loss: a failed ``dataset`` / ``import-recording`` run leaves the old dataset as it was,
and a dataset's manifest cannot make a reader leave its folder."""

from __future__ import annotations

import csv
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tactile_gym.ffpm import dataset as dsmod
from tactile_gym.ffpm.dataset import DatasetError, DatasetWriter, import_recording, load_dataset
from tactile_gym.ffpm.synthetic import make_synthetic_dataset
from tactile_gym.fileio import OutputError

#: A short line keeps a recorded episode to a fraction of a second.
SHORT = '{"trajectory": {"line_length_m": 0.02, "line_start_m": [-0.01, 0.0]}}'


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tactile_gym", *args], capture_output=True, text=True, timeout=300
    )


def snapshot(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder`` (relative names)."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def no_leftovers(parent: Path) -> bool:
    return not [p for p in parent.iterdir() if ".staging-" in p.name or ".old-" in p.name]


@pytest.fixture
def old_dataset(tmp_path: Path) -> Path:
    out = tmp_path / "D"
    make_synthetic_dataset(out, n_episodes=4, frames_per_episode=6, resolution=16)
    (out / "notes.txt").write_text("mine, not the dataset's")
    return out


def one_error_line(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in proc.stderr, lines
    return lines[0]


def test_refused_record_option_keeps_the_old_dataset(old_dataset: Path) -> None:
    before = snapshot(old_dataset)
    proc = run_cli(
        *("dataset", "--out", str(old_dataset), "--overwrite", "--quiet", "--config", SHORT),
        *("--trajectory", "line", "--speed-mm-s", "100", "--episodes", "1"),
        *("--resolution", "32", "--min-force-n", "10", "--max-force-n", "1"),
    )
    assert "max_force_n" in one_error_line(proc)
    assert snapshot(old_dataset) == before
    assert no_leftovers(old_dataset.parent)


def _frames_and_csv(root: Path, nan_row: int | None = None) -> tuple[Path, Path]:
    frames = root / "frames"
    frames.mkdir()
    for k in range(4):
        Image.fromarray(np.full((20, 20, 3), 30 * k, np.uint8)).save(frames / f"f_{k}.png")
    path = root / "ft.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "fx", "fy", "fz", "tx", "ty", "tz"])
        for i, t in enumerate(np.arange(0, 12) / 20.0):
            fz = "nan" if i == nan_row else "2.0"
            w.writerow([f"{t:.3f}", 0.1, 0.2, fz, 0, 0, 0])
    return frames, path


def test_refused_import_keeps_the_old_dataset(old_dataset: Path, tmp_path: Path) -> None:
    frames, csv_path = _frames_and_csv(tmp_path, nan_row=1)  # NaN inside the frames' span
    before = snapshot(old_dataset)
    proc = run_cli(
        *("dataset", "import-recording", "--frames", str(frames), "--csv", str(csv_path)),
        *("--out", str(old_dataset), "--overwrite", "--fps", "20", "--resolution", "16"),
    )
    line = one_error_line(proc)
    assert "ft.csv:3" in line and "'fz'" in line
    assert snapshot(old_dataset) == before
    assert no_leftovers(old_dataset.parent)


def test_nan_in_a_csv_row_no_frame_uses_is_refused(tmp_path: Path) -> None:
    frames, csv_path = _frames_and_csv(tmp_path, nan_row=11)  # t = 0.55 s, after every frame
    with pytest.raises(DatasetError, match=r"ft\.csv:13: column 'fz' is nan"):
        import_recording(frames, csv_path, tmp_path / "out", fps=20.0, resolution=16)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("option", ["chunk_s", "fps", "time_offset_s", "speed_mm_s"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_import_refuses_non_finite_numbers(tmp_path: Path, option: str, value: float) -> None:
    frames, csv_path = _frames_and_csv(tmp_path)
    kwargs = {"fps": 20.0, option: value}
    with pytest.raises(DatasetError, match=option):
        import_recording(frames, csv_path, tmp_path / "out", resolution=16, **kwargs)  # type: ignore[arg-type]


def test_cli_refuses_nan_chunk(tmp_path: Path) -> None:
    frames, csv_path = _frames_and_csv(tmp_path)
    proc = run_cli(
        *("dataset", "import-recording", "--frames", str(frames), "--csv", str(csv_path)),
        *("--out", str(tmp_path / "out"), "--fps", "20", "--chunk-s", "nan"),
    )
    assert "--chunk-s" in one_error_line(proc)
    assert not (tmp_path / "out").exists()


def test_failed_writer_keeps_old_and_success_replaces_it(old_dataset: Path) -> None:
    before = snapshot(old_dataset)
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (3, 3, 16, 16), dtype=np.uint8)
    force, ft, t = np.zeros((3, 3)), np.zeros((3, 6)), np.arange(3) / 50.0
    with pytest.raises(RuntimeError, match="killed"):
        with DatasetWriter(old_dataset, {}, 0, "x", overwrite=True) as w:
            w.add_episode(frames, force, ft, t, speed_mm_s=1.0, trajectory="line", seed=0)
            raise RuntimeError("killed mid-way")
    assert snapshot(old_dataset) == before and no_leftovers(old_dataset.parent)
    with pytest.raises(DatasetError, match="already holds a dataset"):
        DatasetWriter(old_dataset, {}, 0, "x")
    with DatasetWriter(old_dataset, {}, 0, "new", overwrite=True) as w:
        w.add_episode(frames, force, ft, t, speed_mm_s=1.0, trajectory="line", seed=0)
    ds = load_dataset(old_dataset, verify=True)
    assert ds.manifest["command"] == "new" and len(ds.episode_ids()) == 1
    # The user's own file survives; the old shards do not linger.
    assert (old_dataset / "notes.txt").read_text() == "mine, not the dataset's"
    assert sorted(p.name for p in old_dataset.glob("shard_*")) == ["shard_00000.npz"]
    assert no_leftovers(old_dataset.parent)


def test_dataset_under_a_file_is_refused_before_recording(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        DatasetWriter(tmp_path / "file" / "D", {}, 0, "x")


def _tamper(root: Path, change) -> None:  # type: ignore[no-untyped-def]
    m = json.loads((root / "manifest.json").read_text())
    change(m)
    (root / "manifest.json").write_text(json.dumps(m))


@pytest.mark.parametrize("shard", ["../outside.npz", "/etc/passwd", "sub/../../x.npz"])
def test_manifest_shard_outside_the_folder_is_refused(old_dataset: Path, shard: str) -> None:
    np.savez(old_dataset.parent / "outside.npz", frames=np.zeros(1))

    def change(m: dict) -> None:
        m["episodes"][0]["shard"] = shard

    _tamper(old_dataset, change)
    with pytest.raises(OutputError, match="absolute|leaves"):
        load_dataset(old_dataset)


def test_manifest_without_shard_names_the_episode(old_dataset: Path) -> None:
    _tamper(old_dataset, lambda m: m["episodes"][0].pop("shard"))
    with pytest.raises(DatasetError, match="episode 0 has no 'shard'"):
        load_dataset(old_dataset)


@pytest.mark.parametrize("damage", ["truncate", "random", "missing_array"])
def test_corrupt_shard_is_a_dataset_error_naming_it(old_dataset: Path, damage: str) -> None:
    shard = old_dataset / "shard_00000.npz"
    data = shard.read_bytes()
    if damage == "truncate":
        shard.write_bytes(data[: len(data) // 2])
    elif damage == "random":
        shard.write_bytes(np.random.default_rng(0).bytes(len(data)))
    else:
        np.savez(shard, frames=np.zeros((1, 3, 16, 16), np.uint8))
    ds = load_dataset(old_dataset)
    with pytest.raises(DatasetError, match="shard_00000.npz"):
        ds.load_split(None)


def test_import_names_a_corrupt_frame_and_a_bad_csv(tmp_path: Path) -> None:
    frames, csv_path = _frames_and_csv(tmp_path)
    (frames / "f_2.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    with pytest.raises(DatasetError, match="f_2.png"):
        dsmod.import_recording(frames, csv_path, tmp_path / "out", fps=20.0, resolution=16)
    (frames / "f_2.png").unlink()
    csv_path.write_bytes(b"t,fx,fy,fz,tx,ty,tz\n0,\xff\xfe,0,0,0,0,0\n")
    with pytest.raises(DatasetError, match="ft.csv is not UTF-8"):
        dsmod.import_recording(frames, csv_path, tmp_path / "out", fps=20.0, resolution=16)
    with pytest.raises(DatasetError, match="missing.csv"):
        dsmod.import_recording(frames, tmp_path / "missing.csv", tmp_path / "out", fps=20.0)


def test_a_new_run_folder_never_holds_an_earlier_runs_files(tmp_path: Path) -> None:
    from tactile_gym.fileio import free_run_dir

    base = tmp_path / "runs" / "pol"
    first = free_run_dir(base)
    assert first == base and not (tmp_path / "runs").exists()  # nothing created
    first.mkdir(parents=True)
    assert free_run_dir(base) == base  # still empty: used again
    (first / "last_model.zip").write_bytes(b"first run")
    second = free_run_dir(base)
    assert second == tmp_path / "runs" / "pol-2"
    second.mkdir()
    (second / "record.json").write_text("{}")
    assert free_run_dir(base) == tmp_path / "runs" / "pol-3"
    assert (first / "last_model.zip").read_bytes() == b"first run"
