"""Actions as the Rust env takes them: one finite float per env, every other shape or dtype an
``ActionError`` naming what was given and what is expected (nothing is stepped)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from tactile_gym.errors import ActionError


def action_value(action: Any) -> float:
    """The scalar of a (1,)-shaped action; raises ActionError naming what is wrong."""
    if isinstance(action, np.ndarray):
        if action.shape != (1,) and action.shape != ():
            raise ActionError(f"action has shape {action.shape}; expected (1,)")
        if action.dtype.kind not in "fiu":
            raise ActionError(f"action has dtype {action.dtype}; expected a float array")
        value = float(action.reshape(-1)[0])
    elif isinstance(action, (float, int, np.floating, np.integer)) and not isinstance(
        action, (bool, np.bool_)
    ):
        value = float(action)
    elif (
        isinstance(action, (list, tuple))
        and len(action) == 1
        and isinstance(action[0], (float, int, np.floating, np.integer))
    ):
        value = float(action[0])
    else:
        shape = np.shape(action) if isinstance(action, (list, tuple)) else type(action).__name__
        raise ActionError(f"action {action!r} ({shape}) is not an array of shape (1,)")
    if not math.isfinite(value):
        raise ActionError(f"action is {value}; it must be a finite number in [-1, 1]")
    return value


def batch_actions(actions: Any, n: int) -> npt.NDArray[np.float64]:
    """A batch of (n, 1) (or (n,)) actions as float64 (n,); raises ActionError naming the
    expected and the given shape."""
    try:
        a = np.asarray(actions)
    except ValueError:  # ragged nested lists
        raise ActionError(f"actions {actions!r} are not an array of shape ({n}, 1)") from None
    if a.shape != (n, 1) and a.shape != (n,):
        raise ActionError(f"actions have shape {a.shape}; expected ({n}, 1), one row per env")
    if a.dtype.kind not in "fiu":
        raise ActionError(f"actions have dtype {a.dtype}; expected floats")
    out = a.reshape(n).astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size:
        raise ActionError(
            f"action of env {int(bad[0])} is {out[bad[0]]}; "
            "actions must be finite numbers in [-1, 1]"
        )
    return out
