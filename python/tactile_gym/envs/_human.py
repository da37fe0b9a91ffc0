"""``render_mode="human"``: the ``rgb_array`` picture shown in a matplotlib window (matplotlib is
a dependency already; Gymnasium's own human wrapper would need pygame).

The window is redrawn without blocking (as ``plt.pause`` does: the GUI loop runs for 1 ms).
Under a non-interactive backend (Agg, as on a machine without a display) the picture is drawn
off screen and nothing fails.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

#: How long each redraw lets the GUI event loop run, s.
PAUSE_S = 1e-3


class HumanWindow:
    """One matplotlib figure showing the latest picture; made on the first ``show``."""

    def __init__(self, title: str) -> None:
        self._title = title
        self._fig: Any = None
        self._image: Any = None

    def show(self, picture: npt.NDArray[np.uint8]) -> None:
        import matplotlib.pyplot as plt

        new = self._fig is None or not plt.fignum_exists(self._fig.number)
        if new:
            h, w = picture.shape[:2]
            self._fig = plt.figure(self._title, figsize=(w / 100, h / 100), dpi=100)
            ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._image = ax.imshow(picture, interpolation="nearest")
        else:
            self._image.set_data(picture)
        canvas = self._fig.canvas
        if canvas.required_interactive_framework is None:
            # Agg and the like: no window to show (showing would warn), but draw all the same.
            canvas.draw()
            return
        # What plt.pause does, for this figure rather than the current one.
        canvas.draw_idle()
        if new:
            self._fig.show()
        canvas.start_event_loop(PAUSE_S)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = self._image = None
