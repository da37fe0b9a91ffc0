"""The project's exception tree (defined in the Rust bindings, re-exported here).

::

    TactileGymError(Exception)         every error tactile_gym raises on purpose
    ├── ConfigError(ValueError)        a bad, unknown or inconsistent setting; ``.field`` names it
    ├── ActionError(ValueError)        an unusable action (NaN, wrong shape); nothing changed
    ├── ModelError                     a learned force model (FFPM) cannot be loaded or run
    ├── StateError(RuntimeError)       a call in the wrong state (``step()`` before ``reset()``),
    │                                  or an env used from two threads at once (not thread-safe)
    ├── OutOfMemoryError(MemoryError)  the memory a config asks for (``num_envs``, plate cells,
    │                                  camera pixels) is not there; nothing was built
    └── DatasetError(ValueError)       an FFPM dataset or recording that cannot be read or made
                                       (defined in :mod:`tactile_gym.ffpm.dataset`)

The ``tactile-gym`` command line prints any of these as one ``error:`` line and exits with 2.

A Rust panic inside the bindings surfaces as a plain ``TactileGymError`` (and the object that
panicked refuses further use), never as an interpreter abort.
"""

from __future__ import annotations

from tactile_gym._core import (
    ActionError,
    ConfigError,
    ModelError,
    OutOfMemoryError,
    StateError,
    TactileGymError,
)

__all__ = [
    "ActionError",
    "ConfigError",
    "ModelError",
    "OutOfMemoryError",
    "StateError",
    "TactileGymError",
]


def config_error(field: str, message: str) -> ConfigError:
    """A ``ConfigError`` for ``field`` whose message names it, like the Rust side's."""
    err = ConfigError(f"invalid config field `{field}`: {message}")
    err.field = field  # type: ignore[attr-defined]
    return err
