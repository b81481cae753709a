"""Rendering shared by the envs: rgb frames of the simulator, or a matplotlib window.

``"rgb_array"``: ``(H, W, 3)`` uint8 frames from
:func:`conjugation_env.sim.render.render_rgb` (``render_width`` pixels wide, even
sizes, time and counts written in the corner, flow arrows in flow scenes; cells
in role or strain colours by ``colours``, see :data:`COLOUR_MODES`).
``"human"``: the same frame in a matplotlib window, refreshed by
:meth:`Renderer.refresh` (no window with a non-interactive backend such as Agg).
matplotlib is imported only when a frame is drawn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import logger

from ..checks import integer
from ..sim.render import COLOUR_MODES, check_colours

if TYPE_CHECKING:
    from ..sim.simulator import Simulator

__all__ = ["Renderer", "RENDER_MODES", "RENDER_FPS", "RENDER_WIDTH", "COLOUR_MODES"]

#: Accepted ``render_mode`` values (besides None).
RENDER_MODES = ("rgb_array", "human")
#: Frames per second of rendered videos (one frame per decision).
RENDER_FPS = 4
#: Default frame width in pixels.
RENDER_WIDTH = 480
_NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


class Renderer:
    """An env's frames: ``render_mode`` None, ``"rgb_array"`` or ``"human"``;
    ``render_width`` in pixels (even, in [16, 2000]); the height follows the domain;
    ``colours`` ``"auto"``, ``"role"`` or ``"strain"`` (cells in their role or strain
    colour, :func:`conjugation_env.sim.render.draw_colony`)."""

    def __init__(self, render_mode: str | None, render_width: int = RENDER_WIDTH,
                 fps: int = RENDER_FPS, colours: str = "auto") -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r}: expected None or one of "
                             f"{list(RENDER_MODES)}")
        self.render_mode = render_mode
        self.render_width = integer("render_width", render_width, lo=16, hi=2000)
        if self.render_width % 2:
            raise ValueError(f"render_width={render_width!r}: expected an even number of "
                             "pixels (video encoders need even sizes)")
        self.fps = fps
        self.colours = check_colours(colours, "render_colours")
        self._figure: Any = None
        self._image: Any = None

    def render(self, sim: Simulator | None) -> np.ndarray | None:
        """The current frame (``rgb_array``), or show it in a window (``human``)."""
        if self.render_mode is None:
            logger.warn("render() called without a render_mode; pass render_mode='rgb_array' "
                        "or 'human' when making the env")
            return None
        if sim is None:
            raise RuntimeError("render() before reset(): call reset() first")
        frame = self.frame(sim)
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def refresh(self, sim: Simulator) -> None:
        """Redraw the window in ``human`` mode (every reset and step); else nothing."""
        if self.render_mode == "human":
            self.render(sim)

    def frame(self, sim: Simulator) -> np.ndarray:
        """The ``(H, W, 3)`` uint8 frame of ``sim``, ``render_width`` pixels wide."""
        from ..sim.render import render_rgb

        aspect = float(sim.scene.height) / float(sim.scene.width)
        height = max(16, 2 * round(self.render_width * aspect / 2))
        return render_rgb(sim, self.render_width, height, label=True,
                          flow_arrows=sim.flow_field is not None, colours=self.colours)

    def close(self) -> None:
        """Close the ``human`` window, if any (safe to call twice)."""
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._image = None

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            h, w = frame.shape[:2]
            self._figure = plt.figure(figsize=(w / 100, h / 100), dpi=100)
            ax = self._figure.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        if matplotlib.get_backend().lower() not in _NON_INTERACTIVE:
            plt.pause(1.0 / self.fps)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the window (a copy opens its own)."""
        state = self.__dict__.copy()
        state["_figure"] = state["_image"] = None
        return state
