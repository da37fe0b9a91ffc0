"""Where the models that ship inside the package live, so that an installed wheel finds them
from any working directory (nothing is looked up beside a checkout's sources)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["shipped_models_dir"]


def shipped_models_dir() -> Path:
    """The package's ``models`` folder: the default FFPM (full model, streaming encoder and
    head, its JSON card) and the shipped policies under ``policies/``."""
    # The package is always installed as files (a wheel or an editable install), never zipped:
    # the Rust side opens these paths itself.
    return Path(str(resources.files("tactile_gym").joinpath("models")))
