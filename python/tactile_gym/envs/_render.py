"""``render()`` pictures drawn with numpy alone: the tactile frame, upscaled, beside a strip
chart of the true and estimated normal force and the desired force over the last seconds, with
the nut regions shaded. Nothing here runs unless an env has ``render_mode="rgb_array"``."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

PANEL = 256  # px, height of the picture and width of the tactile panel
CHART_W = 384
WINDOW_S = 3.0

_BG = np.array([255, 255, 255], np.uint8)
_GRID = np.array([225, 225, 225], np.uint8)
_AXIS = np.array([90, 90, 90], np.uint8)
_NUT = np.array([255, 232, 200], np.uint8)
_TRUE = np.array([31, 119, 180], np.uint8)
_EST = np.array([255, 127, 14], np.uint8)
_DESIRED = np.array([214, 39, 40], np.uint8)

# 3x5 digits for the force axis labels (newtons).
_DIGITS = {
    "0": "111101101101111",
    "1": "010110010010111",
    "2": "111001111100111",
    "3": "111001111001111",
    "4": "101101111001001",
    "5": "111100111001111",
    "6": "111100111101111",
    "7": "111001001001001",
    "8": "111101111101111",
    "9": "111101111001111",
}


class ForceHistory:
    """A ring buffer of (time, true Fz, estimated Fz, in nut region)."""

    def __init__(self, control_dt: float, window_s: float = WINDOW_S) -> None:
        self.n = max(2, int(round(window_s / control_dt)) + 1)
        self.window_s = window_s
        self.clear()

    def clear(self) -> None:
        self._data = np.zeros((self.n, 4))
        self._len = 0
        self._head = 0

    def push(self, time_s: float, f_true: float, f_est: float, in_nut: bool) -> None:
        self._data[self._head] = (time_s, f_true, f_est, float(in_nut))
        self._head = (self._head + 1) % self.n
        self._len = min(self._len + 1, self.n)

    def arrays(self) -> npt.NDArray[np.float64]:
        if self._len < self.n:
            return self._data[: self._len]
        return np.roll(self._data, -self._head, axis=0)


def _text(
    canvas: npt.NDArray[np.uint8],
    s: str,
    row: int,
    col: int,
    color: npt.NDArray[np.uint8],
    scale: int = 2,
) -> None:
    for k, ch in enumerate(s):
        bits = _DIGITS.get(ch)
        if bits is None:
            continue
        glyph = (
            np.array([int(b) for b in bits], bool).reshape(5, 3).repeat(scale, 0).repeat(scale, 1)
        )
        r0, c0 = row, col + k * 4 * scale
        h, w = glyph.shape
        if 0 <= r0 and r0 + h <= canvas.shape[0] and 0 <= c0 and c0 + w <= canvas.shape[1]:
            canvas[r0 : r0 + h, c0 : c0 + w][glyph] = color


def _polyline(
    canvas: npt.NDArray[np.uint8],
    rows: npt.NDArray[np.float64],
    cols: npt.NDArray[np.float64],
    color: npt.NDArray[np.uint8],
) -> None:
    """Draws a line through (row, col) points, two pixels wide, by dense sampling."""
    if len(rows) < 2:
        return
    seg = np.hypot(np.diff(rows), np.diff(cols))
    n = int(np.clip(seg.sum() * 2, 2, 20000))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n)
    r = np.interp(t, s, rows)
    c = np.interp(t, s, cols)
    h, w = canvas.shape[:2]
    for dr in (0, 1):
        ri = np.clip(np.round(r).astype(int) + dr, 0, h - 1)
        ci = np.clip(np.round(c).astype(int), 0, w - 1)
        canvas[ri, ci] = color


def render_frame(
    image_chw: npt.NDArray[np.uint8], history: ForceHistory, desired_n: float
) -> npt.NDArray[np.uint8]:
    """The picture, (256, 640, 3) uint8."""
    out = np.empty((PANEL, PANEL + CHART_W, 3), np.uint8)
    # Tactile panel: nearest-neighbour upscale of the CHW frame.
    hwc = np.transpose(image_chw, (1, 2, 0))
    h, w = hwc.shape[:2]
    rows = np.arange(PANEL) * h // PANEL
    cols = np.arange(PANEL) * w // PANEL
    out[:, :PANEL] = hwc[rows[:, None], cols[None, :]]

    chart = out[:, PANEL:]
    chart[:] = _BG
    left, right, top, bottom = 34, CHART_W - 8, 8, PANEL - 12
    data = history.arrays()
    f_top = max(2.0 * desired_n, float(np.max(data[:, 1:3])) if len(data) else 0.0, 1.0)
    f_top = float(np.ceil(f_top))

    def f_row(f: npt.NDArray[np.float64] | float) -> npt.NDArray[np.float64]:
        return bottom - (np.clip(f, 0.0, f_top) / f_top) * (bottom - top)

    t_end = float(data[-1, 0]) if len(data) else 0.0
    t_start = t_end - history.window_s

    def t_col(t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return left + (t - t_start) / history.window_s * (right - left)

    if len(data):
        nut = data[:, 3] > 0.5
        if nut.any():
            c = np.clip(np.round(t_col(data[:, 0])).astype(int), left, right)
            for k in np.flatnonzero(nut):
                c1 = c[k + 1] if k + 1 < len(c) else c[k] + 1
                chart[top:bottom, c[k] : max(c1, c[k] + 1)] = _NUT
    step = 1 if f_top <= 6 else int(np.ceil(f_top / 6))
    for f in range(0, int(f_top) + 1, step):
        r = int(round(float(f_row(float(f)))))
        chart[r, left:right] = _GRID
        _text(chart, str(f), r - 5, 4 if f < 10 else 0, _AXIS)
    chart[top:bottom, left] = _AXIS
    chart[bottom, left:right] = _AXIS
    r_des = int(round(float(f_row(desired_n))))
    for c0 in range(left, right, 12):
        chart[r_des : r_des + 2, c0 : min(c0 + 7, right)] = _DESIRED
    if len(data) >= 2:
        cols_t = t_col(data[:, 0])
        _polyline(chart, f_row(data[:, 2]), cols_t, _EST)
        _polyline(chart, f_row(data[:, 1]), cols_t, _TRUE)
    return out
