"""Locating the shipped FFPM model and ONNX Runtime, and building the Rust FFPM estimator that
the ``ffpm`` and ``ffpm_ewrc`` observation modes plug into the env (no torch needed).

The model: the ``ffpm_model=`` argument, else ``$TACTILE_GYM_FFPM_MODEL``, else
``models/ffpm_t4.onnx`` in the working directory, else the one shipped inside the package. Its
streaming parts ``X.encoder.onnx`` and ``X.head.onnx`` must sit beside it; if ``X.json``
records their sha256, a set that does not match is refused (``ffpm.model_files``).
ONNX Runtime: the shared library inside the installed ``onnxruntime`` wheel, or
``$TACTILE_GYM_ORT_LIB``.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path

from tactile_gym import _core
from tactile_gym.errors import ModelError
from tactile_gym.ffpm.model_files import verify_model_files
from tactile_gym.shipped import shipped_models_dir

__all__ = ["DEFAULT_MODEL", "default_model_path", "make_ffpm_estimator", "onnxruntime_library"]

DEFAULT_MODEL = Path("models") / "ffpm_t4.onnx"
MODEL_ENV = "TACTILE_GYM_FFPM_MODEL"
ORT_ENV = "TACTILE_GYM_ORT_LIB"
#: Observation mode → the Rust estimator's correction.
CORRECTIONS = {"ffpm": "raw", "ffpm_ewrc": "ewrc"}


def default_model_path() -> Path:
    """The FFPM model the ``ffpm`` modes load when no ``ffpm_model`` is given."""
    env = os.environ.get(MODEL_ENV)
    if env:
        return Path(env)
    here = Path.cwd() / DEFAULT_MODEL
    if here.exists():
        return here
    return shipped_models_dir() / DEFAULT_MODEL.name


def onnxruntime_library() -> str:
    """Path of ``libonnxruntime.so.*`` from ``$TACTILE_GYM_ORT_LIB`` or the onnxruntime wheel."""
    env = os.environ.get(ORT_ENV)
    if env:
        return env
    try:
        import onnxruntime
    except ImportError as e:  # pragma: no cover - a runtime dependency
        raise ModelError(f"the ffpm observation modes need the onnxruntime package: {e}") from e
    capi = Path(onnxruntime.__file__).parent / "capi"
    libs = sorted(glob.glob(str(capi / "libonnxruntime.so*")))
    if not libs:
        raise ModelError(
            f"no libonnxruntime.so* in {capi}; set {ORT_ENV} to the ONNX Runtime library"
        )
    return libs[-1]


def make_ffpm_estimator(
    obs_mode: str,
    num_envs: int,
    model_path: str | os.PathLike[str] | None = None,
    *,
    streaming: bool = True,
    threads: int = 1,
    ewrc_json: str | None = None,
) -> _core.FfpmEstimator:
    """The Rust FFPM estimator for ``num_envs`` envs in ``obs_mode`` ("ffpm" or "ffpm_ewrc") on
    ``threads`` (0: one per core): the streaming form splits a batch over that many lanes of one
    ONNX Runtime thread each, the full model runs on that many ONNX Runtime threads.
    ``ewrc_json``: EWRC settings over the Rust defaults (bad ones raise ``ConfigError`` naming
    the field)."""
    path = Path(model_path) if model_path is not None else default_model_path()
    if not path.exists():
        raise ModelError(
            f"FFPM model `{path}` does not exist (train one with `tactile-gym train-ffpm`, "
            "or pass ffpm_model=)"
        )
    verify_model_files(path)
    return _core.FfpmEstimator(
        str(path),
        num_envs,
        onnxruntime_library(),
        correction=CORRECTIONS[obs_mode],
        streaming=streaming,
        ewrc_json=ewrc_json,
        threads=threads,
    )
