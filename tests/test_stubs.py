"""The typed stubs of the Rust extension match it (pydantic-core style)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import tactile_gym


def test_stubtest_passes(tmp_path: Path) -> None:
    # Run from a scratch folder: mypy writes its cache to the working directory.
    proc = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "tactile_gym._core"],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success" in proc.stdout


def test_py_typed_is_shipped() -> None:
    pkg = Path(tactile_gym.__file__).parent
    assert (pkg / "py.typed").exists() and (pkg / "_core.pyi").exists()
