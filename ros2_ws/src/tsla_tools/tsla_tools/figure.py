"""The one way the tools draw a PNG: a matplotlib figure on the Agg canvas, saved at one dpi.

Every figure of the workspace (the report's waveforms and panels, the learning curve, the
sweep's maps, the robustness study, the regions of attraction and their certificate, the
teacher study) is made by :func:`new_figure` and written by :func:`save_png`: no pyplot and
no global state (figures are drawn side by side in threads and processes), a tight layout,
PNG at :data:`DPI`, so a figure of ``w x h`` inches is ``round(w * DPI) x round(h * DPI)``
pixels. The live view's animation frames are sized in pixels instead
(:mod:`tsla_tools.view.animate`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DPI", "new_figure", "save_png"]

DPI = 110
"""Resolution of every saved figure [pixels per inch]."""


def new_figure(size: tuple[float, float]) -> Figure:
    """An empty figure of ``size`` = (width, height) [in] at :data:`DPI` on its own Agg
    canvas (matplotlib is imported here, so importing a drawing module stays cheap)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Lay ``fig`` out tightly and write it to ``path`` as a PNG at :data:`DPI`, creating
    the folder; returns the path written."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, format="png", dpi=DPI)
    return out
