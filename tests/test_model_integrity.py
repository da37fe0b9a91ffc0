"""An exported model's files are one set: written under temporary names and renamed together,
their sha256 in ``NAME.json``, and a mixed set refused by every loader with a ``ModelError``
that names the file (older records without hashes still load)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import gymnasium as gym
import pytest

import tactile_gym  # noqa: F401  (registers the ids)
from tactile_gym.errors import ModelError
from tactile_gym.ffpm import model_files
from tactile_gym.ffpm.model_files import commit_parts, part_paths, record_path, verify_model_files
from tactile_gym.ffpm_runtime import make_ffpm_estimator
from tactile_gym.shipped import shipped_models_dir

SHIPPED = shipped_models_dir() / "ffpm_t4.onnx"
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def model_set(tmp_path: Path) -> Path:
    """A copy of the shipped FFPM set (three parts and the record) in a temporary folder."""
    for src in (*part_paths(SHIPPED).values(), record_path(SHIPPED)):
        shutil.copyfile(src, tmp_path / src.name)
    return tmp_path / SHIPPED.name


def test_shipped_record_holds_the_hashes_of_its_parts() -> None:
    hashes = json.loads(record_path(SHIPPED).read_text())["export"]["sha256"]
    assert set(hashes) == {"full", "encoder", "head"}
    for role, path in part_paths(SHIPPED).items():
        assert model_files.sha256_file(path) == hashes[role]
    verify_model_files(SHIPPED)
    # models/ffpm_t4.* in the checkout are links to the shipped files.
    assert (REPO / "models" / "ffpm_t4.json").resolve() == record_path(SHIPPED).resolve()


@pytest.mark.parametrize("model", sorted((REPO / "models" / "baselines").glob("*.onnx")))
def test_baseline_records_without_hashes_still_load(model: Path) -> None:
    assert model_files.recorded_hashes(model) is None
    verify_model_files(model)


@pytest.mark.parametrize("role", ["full", "encoder", "head"])
def test_a_changed_part_is_refused_by_the_env_and_the_estimator(model_set: Path, role: str) -> None:
    part = part_paths(model_set)[role]
    data = bytearray(part.read_bytes())
    data[-1] ^= 1
    part.write_bytes(bytes(data))
    with pytest.raises(ModelError, match=part.name):
        make_ffpm_estimator("ffpm", 1, model_set)
    with pytest.raises(ModelError, match="different exports"):
        gym.make("tactile_gym/NutTrack-v0", obs_mode="ffpm", ffpm_model=str(model_set))


def test_a_missing_part_is_named(model_set: Path) -> None:
    part_paths(model_set)["head"].unlink()
    with pytest.raises(ModelError, match="ffpm_t4.head.onnx is missing"):
        make_ffpm_estimator("ffpm_ewrc", 1, model_set)


def test_a_record_without_hashes_loads(model_set: Path) -> None:
    record = json.loads(record_path(model_set).read_text())
    del record["export"]["sha256"]
    record_path(model_set).write_text(json.dumps(record))
    assert make_ffpm_estimator("ffpm", 1, model_set) is not None


def test_a_corrupt_record_is_a_model_error(model_set: Path) -> None:
    record_path(model_set).write_bytes(b"\xff\xfe not json")
    with pytest.raises(ModelError, match="ffpm_t4.json"):
        make_ffpm_estimator("ffpm", 1, model_set)


def test_an_export_killed_between_renames_leaves_a_refused_set(
    model_set: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The new parts (here: the old ones with a byte changed) are staged; the run dies after
    the first rename. The record already holds the new hashes, so the mix is refused."""
    dest = part_paths(model_set)
    staged = {}
    for role, path in dest.items():
        tmp = path.with_name(f".{path.name}.new.tmp")
        tmp.write_bytes(path.read_bytes() + b"\0")
        staged[role] = tmp
    real_replace = model_files.os.replace
    calls = []

    def dying_replace(src: Path, dst: Path) -> None:
        if Path(dst) in dest.values():  # the record's own atomic write goes through
            if calls:
                raise KeyboardInterrupt("killed")
            calls.append(dst)
        real_replace(src, dst)

    monkeypatch.setattr(model_files.os, "replace", dying_replace)
    with pytest.raises(KeyboardInterrupt):
        commit_parts(staged, model_set)
    monkeypatch.setattr(model_files.os, "replace", real_replace)
    with pytest.raises(ModelError, match="different exports"):
        make_ffpm_estimator("ffpm", 1, model_set)
    # Completing the renames gives a set that matches its record again.
    for role in ("encoder", "head"):
        real_replace(staged[role], dest[role])
    verify_model_files(model_set)


def test_export_writes_the_set_atomically_with_hashes(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from tactile_gym.ffpm import export
    from tactile_gym.ffpm.model import build_model

    torch.manual_seed(0)
    model = build_model("ffpm", 2, 32, 32).eval()
    out = tmp_path / "m.onnx"
    for path in part_paths(out).values():
        path.write_bytes(b"old")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(export.ExportParityError):
        export.export_onnx(model, out, atol_n=-1.0)  # every check fails
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # no temporaries left
    report = export.export_onnx(model, out)
    assert report["sha256"] == {r: model_files.sha256_file(p) for r, p in part_paths(out).items()}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(before)
    record_path(out).write_text(json.dumps({"export": report}))
    verify_model_files(out)


def test_atomic_writes_get_the_usual_mode_not_mkstemps(tmp_path: Path) -> None:
    from tactile_gym.fileio import atomic_write_text

    mask = os.umask(0o022)
    try:
        new = atomic_write_text(tmp_path / "new.txt", "a")
        assert new.stat().st_mode & 0o777 == 0o644
        old = tmp_path / "old.txt"
        old.write_text("b")
        old.chmod(0o640)
        atomic_write_text(old, "c")
        assert old.stat().st_mode & 0o777 == 0o640 and old.read_text() == "c"
    finally:
        os.umask(mask)
