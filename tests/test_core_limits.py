"""The Rust extension's limits: memory per env (4096 envs fit in 8 GB), memory that is not there
(an error, never an abort), bounded num_envs and threads, and objects used from two threads."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import race
from tactile_gym import _core
from tactile_gym.errors import ConfigError, OutOfMemoryError, StateError
from tactile_gym.ffpm_runtime import onnxruntime_library

TINY = Path(__file__).parent / "fixtures" / "ffpm" / "ffpm_t4.onnx"


def _run(script: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_envs_share_the_plate_so_4096_fit_in_8_gb() -> None:
    # RSS growth per env at 256 envs, in a fresh process; 8 GB / 4096 envs is 2 MB each.
    proc = _run(
        """
        import numpy as np
        from tactile_gym import _core

        def rss_mb():
            for line in open("/proc/self/status"):
                if line.startswith("VmRSS"):
                    return int(line.split()[1]) / 1024

        n = 256
        before = rss_mb()
        v = _core.VecEnv(None, n, "ft", "residual", 1)
        for i in range(n):
            v.reset_one(i, i)
        v.step(np.zeros(n))
        print((rss_mb() - before) / n)
        """
    )
    assert proc.returncode == 0, proc.stderr
    per_env_mb = float(proc.stdout.split()[-1])
    assert per_env_mb < 1.0, f"{per_env_mb:.2f} MB per env: 4096 envs would need more than 4 GB"


def test_memory_that_is_not_there_is_an_error_not_an_abort() -> None:
    # Under an address-space cap, 4096 envs with a plate each (surface_seed None: a new plate per
    # reset, about 9 GB) are refused before anything is built.
    proc = _run(
        """
        import json, resource
        from tactile_gym import _core
        from tactile_gym.errors import OutOfMemoryError

        size = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status")
                    if l.startswith("VmSize"))
        cap = size + (2 << 30)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        cfg = json.dumps({"plate": {"surface_seed": None}})
        try:
            _core.VecEnv(cfg, 4096, "oracle", "velocity", 1)
        except OutOfMemoryError as e:
            print("refused:", e)
        """
    )
    assert proc.returncode == 0, f"rc {proc.returncode}: {proc.stderr[-2000:]}"
    assert "refused:" in proc.stdout and "num_envs = 4096" in proc.stdout, proc.stdout
    assert issubclass(OutOfMemoryError, MemoryError)


@pytest.mark.parametrize("n", [0, 4097, 10**8])
def test_num_envs_is_bounded(n: int) -> None:
    with pytest.raises(ConfigError, match=r"num_envs.*\[1, 4096\]") as err:
        _core.VecEnv(None, n)
    assert err.value.field == "num_envs"  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="num_envs") as err:
        _core.FfpmEstimator(str(TINY), n, onnxruntime_library())
    assert err.value.field == "num_envs"  # type: ignore[attr-defined]
    assert _core.MAX_ENVS == 4096


def test_threads_are_bounded() -> None:
    with pytest.raises(ConfigError, match=r"threads.*100000.*256") as err:
        _core.VecEnv(None, 2, threads=100_000)
    assert err.value.field == "threads"  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="threads") as err:
        _core.FfpmEstimator(str(TINY), 1, onnxruntime_library(), threads=100_000)
    assert err.value.field == "threads"  # type: ignore[attr-defined]
    assert _core.VecEnv(None, 2, threads=_core.MAX_THREADS).threads == 256


def test_an_env_used_from_two_threads_raises_state_error() -> None:
    env = _core.Env(None, "ft", "residual")
    env.reset(0)
    errors = race(lambda: env.step(0.0), seconds=5.0)
    assert errors, "two threads stepping one env never overlapped"
    assert all(isinstance(e, StateError) for e in errors), errors
    assert "Env is not thread-safe" in str(errors[0])
    env.step(0.0)  # still usable afterwards
    assert env.force_source == "ft"  # getters of fixed facts never wait


def test_a_vec_env_used_from_two_threads_raises_state_error() -> None:
    v = _core.VecEnv(None, 8, "ft", "residual", 2)
    for i in range(8):
        v.reset_one(i, i)
    errors = race(lambda: v.step(np.zeros(8)), seconds=5.0)
    assert errors and all(isinstance(e, StateError) for e in errors), errors
    assert "VecEnv is not thread-safe" in str(errors[0])
    v.step(np.zeros(8))


def test_an_ffpm_estimator_serialises_calls_from_two_threads() -> None:
    est = _core.FfpmEstimator(str(TINY), 1, onnxruntime_library(), correction="ewrc")
    frame_len = est.frame_len
    side = int(round((frame_len / 3) ** 0.5))
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(12, 3, side, side), dtype=np.uint8)
    ft = rng.normal(size=(12, 3))
    want = est.run_sequence(frames, ft)
    results: list[np.ndarray] = []
    errors = race(lambda: results.append(est.run_sequence(frames, ft)), seconds=1.0)
    assert not errors, errors
    assert results and all(np.array_equal(r, want) for r in results)
