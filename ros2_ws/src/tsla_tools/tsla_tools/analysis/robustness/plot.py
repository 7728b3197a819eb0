"""The study as a heat map (cases × controllers, coloured by verdict), PNG."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tsla_tools.analysis.robustness.results import StudyResult
from tsla_tools.analysis.robustness.table import cell_text, impulse_text, track_text
from tsla_tools.figure import new_figure, save_png

VERDICT_COLOURS: dict[str, str] = {
    "stable": "#4daf4a",
    "tripped": "#ff9f1c",
    "diverged": "#d7301f",
    "error": "#9e9e9e",
}
"""Colour of each verdict in :func:`plot_study`."""


def plot_study(result: StudyResult, path: str | os.PathLike[str]) -> Path:
    """Heat map (cases × controllers) coloured by verdict, annotated; PNG at ``path``
    (:mod:`tsla_tools.figure`)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    res = result
    order = list(VERDICT_COLOURS)
    nc, nk = len(res.cases), len(res.controllers)
    grid = np.full((nc, nk), order.index("error"), dtype=float)
    texts = [["" for _ in range(nk)] for _ in range(nc)]
    for i, case in enumerate(res.cases):
        for j, ctrl in enumerate(res.controllers):
            try:
                r = res.run(case.name, ctrl)
            except KeyError:
                grid[i, j] = np.nan
                continue
            grid[i, j] = order.index(r.verdict if r.verdict in order else "error")
            texts[i][j] = cell_text(r, markdown=False)
    fig = new_figure((2.3 * nk + 3.2, 0.62 * nc + 2.2))
    ax = fig.subplots()
    cmap = ListedColormap([VERDICT_COLOURS[v] for v in order])
    ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(order) - 0.5, aspect="auto")
    for i in range(nc):
        for j in range(nk):
            ax.text(j, i, texts[i][j], ha="center", va="center", fontsize=7.5)
    ax.set_xticks(range(nk), list(res.controllers))
    ax.set_yticks(range(nc), [c.name for c in res.cases])
    ax.set_xticks(np.arange(-0.5, nk), minor=True)
    ax.set_yticks(np.arange(-0.5, nc), minor=True)
    ax.grid(which="minor", color="white", linewidth=2)
    ax.tick_params(which="minor", length=0)
    ax.set_xlabel("controller (designed / trained on the nominal plant)")
    ax.set_ylabel("plant / loop case")
    ax.set_title(f"Robustness: impulse {impulse_text(res)} at t = {res.t0:g} s, "
                 f"{res.duration:g} s run, {track_text(res, 'no')} track\n"
                 "cell: verdict, 2 % settling time Ts of phi, peak |phi|", fontsize=10)
    handles = [Patch(color=VERDICT_COLOURS[v], label=v) for v in order]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="verdict",
              frameon=False)
    return save_png(fig, path)
