"""The ``"image"`` observation's frame stacks: the latest T camera frames, oldest first."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


class FrameStack:
    """The latest T camera frames, oldest first; a reset fills it with the reset frame."""

    def __init__(self, frames: int, image_shape: tuple[int, int, int], layout: str) -> None:
        self._buf = np.zeros((frames, *image_shape), dtype=np.uint8)
        self._layout = layout

    def reset(self, frame: npt.NDArray[np.uint8]) -> None:
        self._buf[:] = frame

    def push(self, frame: npt.NDArray[np.uint8]) -> None:
        self._buf[:-1] = self._buf[1:]
        self._buf[-1] = frame

    def get(self) -> npt.NDArray[np.uint8]:
        out = self._buf.copy()
        if self._layout == "channels":
            return out.reshape(-1, *out.shape[2:])
        return out


class BatchFrameStack:
    """``FrameStack`` for N envs in one (N, T, 3, H, W) array: one copy per batch step."""

    def __init__(self, n: int, frames: int, image_shape: tuple[int, int, int], layout: str) -> None:
        self._buf = np.zeros((n, frames, *image_shape), dtype=np.uint8)
        self._layout = layout

    def reset(self, i: int, frame: npt.NDArray[np.uint8]) -> None:
        self._buf[i] = frame

    def push(self, idx: npt.NDArray[np.intp], images: npt.NDArray[np.uint8]) -> None:
        """Appends ``images[i]`` to the stacks of the envs ``idx``."""
        self._buf[idx, :-1] = self._buf[idx, 1:]
        self._buf[idx, -1] = images[idx]

    def get(self) -> npt.NDArray[np.uint8]:
        out = self._buf.copy()
        if self._layout == "channels":
            return out.reshape(out.shape[0], -1, *out.shape[3:])
        return out
