"""Installed is not checked out: the built wheel, in a fresh virtual environment, used from an
empty temporary directory, runs every observation mode and every shipped policy.

The wheel is built by maturin from this checkout (reusing ``target/``); the fresh environment
gets the wheel with ``--no-deps`` and borrows the third-party packages (numpy, gymnasium,
onnxruntime, ...) of the test's own interpreter through a ``.pth`` line, so nothing is
downloaded. The ``.pth`` files inside that borrowed folder are not processed (Python reads them
only in site folders), so the checkout's editable install is not visible there: the test
asserts that ``tactile_gym`` is imported from the fresh environment.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.expensive

SMOKE = r"""
import json, sys
import gymnasium as gym
import numpy as np
import tactile_gym
from tactile_gym.rl.policies import list_policies

out = {"file": tactile_gym.__file__, "modes": {}, "policies": sorted(list_policies())}
for mode in ("oracle", "ft", "image", "ffpm", "ffpm_ewrc"):
    env = gym.make("tactile_gym/NutTrack-v0", obs_mode=mode, speed_pct=10.0)
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    out["modes"][mode] = float(info["force_estimate"][2])
    env.close()
print(json.dumps(out))
"""


def _build_wheel(dest: Path) -> Path:
    maturin = shutil.which("maturin", path=str(Path(sys.executable).parent)) or shutil.which(
        "maturin"
    )
    if maturin is None:
        pytest.fail("maturin is not installed (it is in the [dev] extra)")
    proc = subprocess.run(
        [maturin, "build", "--release", "--out", str(dest), "--interpreter", sys.executable],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    wheels = sorted(dest.glob("tactile_gym-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def _fresh_env(path: Path, wheel: Path) -> Path:
    venv.EnvBuilder(with_pip=True).create(path)
    py = path / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    (Path(site) / "borrowed_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    proc = subprocess.run(
        [str(py), "-m", "pip", "install", "--no-deps", "--no-index", "--quiet", str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return py


def test_wheel_runs_every_mode_and_policy_from_any_directory(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path / "dist")
    names = {n for n in _wheel_names(wheel)}
    assert "tactile_gym/models/ffpm_t4.onnx" in names
    assert "tactile_gym/models/ffpm_t4.encoder.onnx" in names
    assert "tactile_gym/models/ffpm_t4.head.onnx" in names
    assert not any(n.endswith((".pkl", ".zip", ".pt")) for n in names), "pickles must not ship"

    py = _fresh_env(tmp_path / "venv", wheel)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("TACTILE_GYM_")}
    env.pop("PYTHONPATH", None)
    proc = subprocess.run(
        [str(py), "-c", SMOKE], cwd=work, env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).is_relative_to(tmp_path / "venv"), out["file"]
    assert set(out["modes"]) == {"oracle", "ft", "image", "ffpm", "ffpm_ewrc"}
    assert out["policies"], "no shipped policy found from outside the checkout"

    cli = py.parent / "tactile-gym"
    for name in out["policies"]:
        run = subprocess.run(
            [str(cli), "run", "--controller", name, "--speed-pct", "15", "--json"],
            cwd=work,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert run.returncode == 0, (name, run.stderr[-2000:])
        result = json.loads(run.stdout.strip().splitlines()[-1])
        assert result["controller"] == name


def _wheel_names(wheel: Path) -> list[str]:
    import zipfile

    with zipfile.ZipFile(wheel) as z:
        return z.namelist()
