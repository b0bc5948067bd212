"""Drawing of an episode for the Gymnasium environments (``"rgb_array"`` and ``"human"``).

A frame is a plot of the episode so far: the state components against time (top) and the
actions with the action bound (bottom), drawn with matplotlib's Agg canvas (no window, no
display needed) and returned as an ``(height, width, 3)`` ``uint8`` array. ``"human"`` shows
the same plot in a matplotlib window; without an interactive backend (a headless machine,
``MPLBACKEND=Agg``) it warns once and shows nothing.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

__all__ = ["EpisodePlot", "RENDER_MODES", "check_render_mode"]

#: The render modes the environments offer.
RENDER_MODES = ("human", "rgb_array")

_NON_INTERACTIVE = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}


def check_render_mode(render_mode: Any) -> str | None:
    """Return ``render_mode`` if it is None or one of :data:`RENDER_MODES`, else raise."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"`render_mode` must be None, 'human' or 'rgb_array', "
                         f"got {render_mode!r}")
    return render_mode


class EpisodePlot:
    """Record an episode's states and actions and draw them.

    Parameters
    ----------
    title : str
        The system's name (the plot's title).
    dt : float
        Control period in seconds (the time axis).
    state_dim, action_dim : int
        Sizes of a state and of an action.
    action_bound : float
        Half-width of the action box (drawn as dashed lines; ``inf``: not drawn).
    size : tuple of int
        Frame size in pixels ``(width, height)``.
    """

    def __init__(self, title: str, dt: float, state_dim: int, action_dim: int,
                 action_bound: float, size: tuple[int, int] = (480, 360)) -> None:
        self.title = title
        self.dt = float(dt)
        self.state_dim = state_dim
        self.action_dim = action_dim
        self.action_bound = float(action_bound)
        self.size = size
        self.states: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self._fig = None
        self._window = None
        self._warned = False

    def start(self, state: np.ndarray) -> None:
        """Begin a new episode at ``state``."""
        self.states = [np.array(state, dtype=float)]
        self.actions = []

    def record(self, action: np.ndarray, state: np.ndarray) -> None:
        """Append the action taken and the state it led to."""
        self.actions.append(np.array(action, dtype=float).reshape(self.action_dim))
        self.states.append(np.array(state, dtype=float))

    def _draw(self, fig: Any) -> None:
        fig.clear()
        top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
        X = np.array(self.states).reshape(-1, self.state_dim)
        t = np.arange(X.shape[0]) * self.dt
        for i in range(self.state_dim):
            top.plot(t, X[:, i], lw=1.2, label=f"x[{i}]")
        top.axhline(0.0, color="0.6", lw=0.6)
        top.set_ylabel("state")
        top.legend(loc="upper right", fontsize=7, ncol=min(self.state_dim, 3))
        top.set_title(f"{self.title}   t = {t[-1]:.2f} s", fontsize=10)
        if self.actions:
            U = np.array(self.actions)
            tu = np.arange(U.shape[0]) * self.dt
            for j in range(self.action_dim):
                bottom.step(tu, U[:, j], where="post", lw=1.0, label=f"u[{j}]")
        if np.isfinite(self.action_bound):
            for s in (-1, 1):
                bottom.axhline(s * self.action_bound, color="0.5", ls="--", lw=0.8)
        bottom.set_ylabel("action")
        bottom.set_xlabel("time [s]")
        fig.subplots_adjust(left=0.14, right=0.97, top=0.92, bottom=0.13, hspace=0.12)

    def rgb_array(self) -> np.ndarray:
        """Draw the current frame; return it as ``(height, width, 3)`` uint8."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if self._fig is None:
            w, h = self.size
            self._fig = Figure(figsize=(w / 100, h / 100), dpi=100)
            FigureCanvasAgg(self._fig)
        self._draw(self._fig)
        canvas = self._fig.canvas
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def human(self, fps: float) -> None:
        """Show the current frame in a window (a no-op with one warning when headless)."""
        import matplotlib

        backend = matplotlib.get_backend().lower()
        if backend in _NON_INTERACTIVE or backend.startswith("module://"):
            if not self._warned:
                warnings.warn(
                    f"render_mode='human' needs an interactive matplotlib backend, but the "
                    f"backend is {matplotlib.get_backend()!r} (no display, or MPLBACKEND set); "
                    "nothing is shown. Use render_mode='rgb_array' for frames.",
                    UserWarning, stacklevel=3)
                self._warned = True
            return
        import matplotlib.pyplot as plt

        if self._window is None or not plt.fignum_exists(self._window.number):
            w, h = self.size
            self._window = plt.figure(figsize=(w / 100, h / 100), dpi=100)
        self._draw(self._window)
        self._window.canvas.draw_idle()
        plt.pause(1.0 / max(fps, 1.0))

    def close(self) -> None:
        """Close the window (if any) and free the figure."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None
        self._fig = None
