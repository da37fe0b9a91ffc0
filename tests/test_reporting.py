"""tactile_gym.reporting: provenance, markdown tables, number formatting."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import pytest

from tactile_gym.reporting import (
    fixed,
    git_commit,
    machine_info,
    package_versions,
    provenance,
    sha256_file,
    signed_pct,
    table,
)

ROOT = Path(__file__).resolve().parents[1]


def _head() -> str:
    return subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()


def _installed_elsewhere(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """As a non-editable install: the package's files live outside any checkout."""
    site = tmp_path / "site-packages" / "tactile_gym" / "reporting"
    site.mkdir(parents=True)
    monkeypatch.setattr(provenance, "__file__", str(site / "provenance.py"))


def test_commit_of_an_installed_package_run_from_the_checkout(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    _installed_elsewhere(monkeypatch, tmp_path)
    monkeypatch.chdir(ROOT / "docs")
    assert git_commit().removesuffix("-dirty") == _head()


def test_commit_is_unknown_outside_a_checkout(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    _installed_elsewhere(monkeypatch, tmp_path)
    monkeypatch.chdir(tmp_path)
    assert git_commit() == "unknown"


def test_another_projects_repository_is_not_this_checkout(tmp_path: Path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    subprocess.run(["git", "init", "-q", str(other)], check=True)
    subprocess.run(
        ["git", "-C", str(other), "-c", "user.name=x", "-c", "user.email=x@y", "commit", "-q"]
        + ["--allow-empty", "-m", "x"],
        check=True,
    )
    assert git_commit([other]) == "unknown"
    assert git_commit([other, ROOT]).removesuffix("-dirty") == _head()


def test_versions_hashes_and_machine(tmp_path: Path) -> None:
    v = package_versions(["numpy", "no_such_module_xyz"])
    assert set(v) == {"numpy"} and v["numpy"][0].isdigit()
    f = tmp_path / "x.bin"
    f.write_bytes(b"abc" * 1000)
    assert sha256_file(f) == hashlib.sha256(b"abc" * 1000).hexdigest()
    m = machine_info()
    assert m.cpu and m.python.count(".") == 2


def test_tables_and_numbers() -> None:
    assert table(["a", "b"], [["1", "2"]]) == ["| a | b |", "|---|---|", "| 1 | 2 |"]
    assert table(["a", "b"], [], align="lr")[1] == "|---|---:|"
    with pytest.raises(ValueError, match="align"):
        table(["a", "b"], [], align="l")
    assert (
        fixed(1.23456) == "1.235" and fixed(float("nan")) == "–" and fixed(None, missing="—") == "—"
    )
    assert fixed("n/a") == "n/a"
    assert signed_pct(-12.345) == "-12.3 %" and signed_pct(float("inf")) == "–"
