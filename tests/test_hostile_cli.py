"""Hostile input to the ``tactile-gym`` CLI: every case is one ``error:`` line naming the
argument or file, exit status 2, no traceback, and, where it matters, before the long work.

Tests run as root, for whom a chmod 0o555 folder is still writable; the unwritable outputs
here are ones that fail for root too: a path under a regular *file*, a path under
``/proc/self`` (no files can be made there), or a folder given where a file is expected.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tactile_gym import cli
from tactile_gym.ffpm.synthetic import make_synthetic_dataset

FIXTURES = Path(__file__).parent / "fixtures" / "ffpm"
SHORT = '{"trajectory": {"line_length_m": 0.02, "line_start_m": [-0.01, 0.0]}}'
UNDER_PROC = "/proc/self/no_such_folder/out"


def fails(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[str, str]:
    """Runs the CLI in-process; asserts exit status 2 and one error line; returns (line, stdout)."""
    try:
        rc = cli.main(list(argv))
    except SystemExit as e:  # usage errors exit from argparse
        rc = e.code  # type: ignore[assignment]
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, (rc, out, err)
    assert len(lines) == 1 and "error:" in lines[0], err
    assert "Traceback" not in err
    return lines[0], out


@pytest.fixture
def not_a_folder(tmp_path: Path) -> Path:
    """A regular file: anything "under" it cannot be written, not even by root."""
    f = tmp_path / "plain_file"
    f.write_text("x")
    return f


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("hostile") / "data"
    make_synthetic_dataset(out, n_episodes=4, frames_per_episode=8, resolution=64)
    return out


@pytest.fixture
def random_bytes(tmp_path: Path) -> Path:
    def make(name: str) -> Path:
        p = tmp_path / name
        p.write_bytes(np.random.default_rng(0).bytes(4096))
        return p

    return make  # type: ignore[return-value]


# -- run -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--config", "[1]"], "--config must be a JSON object"),
        (["--config", "{nope"], "--config is not valid JSON"),
        (["--seed", "-1"], "--seed"),
        (["--speed-pct", "nan"], "--speed-pct"),
        (["--desired-force-n", "inf"], "--desired-force-n"),
        (["--env", "CartPole-v1"], "CartPole-v1"),
    ],
)
def test_run_bad_options(capsys: pytest.CaptureFixture[str], argv: list[str], named: str) -> None:
    line, out = fails(capsys, "run", *argv)
    assert named in line and out == ""


def test_run_plot_checked_before_the_episode(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, not_a_folder: Path
) -> None:
    for plot, why in (
        (not_a_folder / "force.png", "not a folder"),
        (Path(UNDER_PROC) / "force.png", "not writable"),
        (tmp_path / "force.xyz", "unknown format"),
        (tmp_path, "unknown format"),  # a folder (no suffix) where a file is expected
    ):
        line, out = fails(capsys, "run", "--config", SHORT, "--plot", str(plot))
        assert why in line and str(plot) in line
        assert out == ""  # nothing ran: the episode summary is printed first otherwise


def test_run_plot_does_not_overwrite_without_the_flag(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    plot = tmp_path / "force.png"
    plot.write_bytes(b"keep me")
    line, _ = fails(capsys, "run", "--config", SHORT, "--speed-pct", "10", "--plot", str(plot))
    assert "--overwrite" in line and plot.read_bytes() == b"keep me"
    argv = ["run", "--config", SHORT, "--speed-pct", "10", "--plot", str(plot), "--overwrite"]
    assert cli.main(argv) == 0
    assert plot.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in tmp_path.iterdir()] == ["force.png"]  # no temporary left


# -- bench, dataset ----------------------------------------------------------------------------


def test_bench_out_checked_before_the_benchmark(
    capsys: pytest.CaptureFixture[str], not_a_folder: Path
) -> None:
    line, out = fails(capsys, "bench", "--steps", "10", "--out", str(not_a_folder / "b.md"))
    assert "not a folder" in line and "steps/s" not in out
    line, _ = fails(capsys, "bench", "--steps", "0")
    assert "--steps" in line


def test_dataset_bad_seed_and_out(capsys: pytest.CaptureFixture[str], not_a_folder: Path) -> None:
    line, _ = fails(capsys, "dataset", "--out", "d", "--seed", "-1")
    assert "--seed" in line
    line, _ = fails(capsys, "dataset", "--out", str(not_a_folder / "d"), "--config", SHORT)
    assert str(not_a_folder) in line and "not a folder" in line
    line, _ = fails(capsys, "dataset", "--out", UNDER_PROC, "--config", SHORT)
    assert "not writable" in line
    line, _ = fails(capsys, "dataset")
    assert "--out is required" in line


def _recording(root: Path) -> tuple[Path, Path]:
    frames = root / "frames"
    frames.mkdir()
    for k in range(3):
        Image.fromarray(np.full((16, 16, 3), 40 * k, np.uint8)).save(frames / f"f_{k}.png")
    csv_path = root / "ft.csv"
    rows = [f"{t / 10:.2f},0,0,2,0,0,0" for t in range(5)]
    csv_path.write_text("t,fx,fy,fz,tx,ty,tz\n" + "\n".join(rows) + "\n")
    return frames, csv_path


def test_import_recording_names_the_bad_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    frames, csv_path = _recording(tmp_path)
    base = ["dataset", "import-recording", "--frames", str(frames), "--out", str(tmp_path / "o")]
    line, _ = fails(capsys, *base, "--csv", str(tmp_path / "missing.csv"), "--fps", "10")
    assert "missing.csv" in line
    latin1 = tmp_path / "latin1.csv"
    latin1.write_bytes("t,fx,fy,fz,tx,ty,tz\n0,0,0,2,0,0,0 # d\xe9j\xe0\n".encode("latin-1"))
    line, _ = fails(capsys, *base, "--csv", str(latin1), "--fps", "10")
    assert "latin1.csv is not UTF-8" in line
    (frames / "f_1.png").write_bytes(b"\x89PNG\r\n\x1a\ntruncated")
    line, _ = fails(capsys, *base, "--csv", str(csv_path), "--fps", "10")
    assert "f_1.png" in line
    line, _ = fails(capsys, *base, "--csv", str(csv_path), "--chunk-s", "nan")
    assert "--chunk-s" in line
    assert not (tmp_path / "o").exists()


# -- eval-ffpm -------------------------------------------------------------------------------


def test_eval_ffpm_bad_models(
    capsys: pytest.CaptureFixture[str], dataset: Path, tmp_path: Path, random_bytes
) -> None:
    base = ["eval-ffpm", "--data", str(dataset)]
    for model, why in (
        (tmp_path / "missing.onnx", "does not exist"),
        (random_bytes("random.onnx"), "not an ONNX model"),
        (FIXTURES / "bad_rank.onnx", "expected"),
        (FIXTURES / "ffpm_t4.encoder.onnx", "not an encoder/head file"),
    ):
        line, _ = fails(capsys, *base, "--model", str(model))
        assert why in line and model.name in line


def _copy_dataset(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


@pytest.mark.parametrize("damage", ["corrupt", "truncated", "no_shard", "outside"])
def test_eval_ffpm_bad_datasets(
    capsys: pytest.CaptureFixture[str], dataset: Path, tmp_path: Path, damage: str
) -> None:
    data = _copy_dataset(dataset, tmp_path / "data")
    manifest = json.loads((data / "manifest.json").read_text())
    shard = data / manifest["shards"][0]["file"]
    if damage == "corrupt":
        shard.write_bytes(np.random.default_rng(1).bytes(shard.stat().st_size))
    elif damage == "truncated":
        shard.write_bytes(shard.read_bytes()[:100])
    else:
        for e in manifest["episodes"]:
            if damage == "no_shard":
                e.pop("shard")
            else:
                e["shard"] = "../outside.npz"
        (data / "manifest.json").write_text(json.dumps(manifest))
    model = FIXTURES / "ffpm_t4.onnx"
    line, _ = fails(
        capsys, "eval-ffpm", "--data", str(data), "--model", str(model), "--split", "train"
    )
    named = {"no_shard": "'shard'", "outside": "../outside.npz"}.get(damage, shard.name)
    assert named in line


def test_eval_ffpm_mixed_model_set(
    capsys: pytest.CaptureFixture[str], dataset: Path, tmp_path: Path
) -> None:
    from tactile_gym.ffpm.model_files import part_paths, record_path
    from tactile_gym.shipped import shipped_models_dir

    shipped = shipped_models_dir() / "ffpm_t4.onnx"
    for p in (*part_paths(shipped).values(), record_path(shipped)):
        (tmp_path / p.name).write_bytes(p.read_bytes())
    (tmp_path / "ffpm_t4.head.onnx").write_bytes((FIXTURES / "bad_head_width.onnx").read_bytes())
    line, _ = fails(
        capsys, "eval-ffpm", "--data", str(dataset), "--model", str(tmp_path / "ffpm_t4.onnx")
    )
    assert "ffpm_t4.head.onnx" in line and "different exports" in line


# -- ewrc-eval, export-ffpm, train-ffpm (their modules are mounted lazily) ------------------------


def test_ewrc_eval_bad_inputs(
    capsys: pytest.CaptureFixture[str], dataset: Path, tmp_path: Path, random_bytes
) -> None:
    model = FIXTURES / "ffpm_t4.onnx"
    line, _ = fails(capsys, "ewrc-eval", "--data", str(tmp_path / "none"), "--model", str(model))
    assert str(tmp_path / "none") in line
    bad = random_bytes("random.onnx")
    out = str(tmp_path / "ewrc.md")
    line, _ = fails(capsys, "ewrc-eval", "--data", str(dataset), "--model", str(bad), "--out", out)
    assert "random.onnx" in line


def test_export_ffpm_random_checkpoint(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, random_bytes
) -> None:
    pytest.importorskip("torch")
    ckpt = random_bytes("random.pt")
    line, _ = fails(
        capsys, "export-ffpm", "--checkpoint", str(ckpt), "--out", str(tmp_path / "m.onnx")
    )
    assert "random.pt" in line
    line, _ = fails(
        capsys, "export-ffpm", "--checkpoint", str(tmp_path / "missing.pt"), "--out", "m.onnx"
    )
    assert "missing.pt does not exist" in line


def test_train_ffpm_bad_checkpoint_and_out(
    capsys: pytest.CaptureFixture[str],
    dataset: Path,
    tmp_path: Path,
    not_a_folder: Path,
    random_bytes,
) -> None:
    pytest.importorskip("torch")
    ckpt = random_bytes("random.pt")
    base = ["train-ffpm", "--data", str(dataset), "--frames", "2", "--epochs", "1", "--quiet"]
    fails(capsys, *base, "--out", str(tmp_path / "m.onnx"), "--init-from", str(ckpt))
    line, _ = fails(capsys, *base, "--out", str(not_a_folder / "m.onnx"))
    assert str(not_a_folder) in line
    assert not os.path.exists(tmp_path / "m.onnx")
