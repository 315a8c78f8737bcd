"""A figure and its file, and the colours every figure uses.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, never
through pyplot's global state, so nothing is shown and the caller's backend is left alone.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

FRONT_COLOUR = "#d62828"
REAR_COLOUR = "#1d3557"
DIFFERENCE_COLOUR = "#6a4c93"
PROFILE_COLOUR = "#7f7f7f"
DPI = 130


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure of ``width_in`` × ``height_in`` [inch] on the Agg canvas, constrained layout."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI` (its folder made if need be); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path
