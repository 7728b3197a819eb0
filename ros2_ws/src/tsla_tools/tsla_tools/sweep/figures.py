"""Figures of a sweep: stability-region maps with their boundary, and the stable fractions.

For every pair of numeric swept parameters and every controller, :func:`region_maps`
draws the fraction of stable cases over that plane (the mean of the stable indicator over
the other swept parameters; for a two-parameter grid it is the indicator itself, drawn as
the verdict of each case), and the **boundary** as the 0.5 contour of that fraction. The
nominal plant is marked. Grid sweeps use their grid points as cells; Monte Carlo sweeps
are binned. One file per controller and pair, plus one overlay of every controller's
boundary per pair; with a single numeric parameter, the fraction along it.
Figures are drawn and saved by :mod:`tsla_tools.figure` (Agg canvas, no global backend).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers.registry import display
from tsla_tools.figure import new_figure, save_png
from tsla_tools.sweep.params import PARAMETERS, label
from tsla_tools.sweep.results import ControllerSummary
from tsla_tools.sweep.spec import Axis, SweepSpec, grid_values

if TYPE_CHECKING:
    from matplotlib.axes import Axes

VERDICT_COLOURS = {"stable": "#4daf4a", "tripped": "#ff9f1c", "diverged": "#d7301f"}
"""Colour of each verdict."""
_LINE_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b")


def _coords(spec: SweepSpec, axis: Axis, cols: Mapping[str, np.ndarray]) -> np.ndarray:
    key = f"{axis.name}:scale" if axis.scale else axis.name
    return np.asarray(cols[key], dtype=float)


def _edges(spec: SweepSpec, axis: Axis, values: np.ndarray) -> np.ndarray:
    """Cell centres of an axis: the grid points, or bin centres for Monte Carlo."""
    if spec.mode == "grid":
        return np.array(sorted({float(v) for v in grid_values(axis, spec)}))
    bins = int(min(40, max(5, math.sqrt(values.size / 8))))
    lo, hi = float(np.min(values)), float(np.max(values))
    if axis.log:
        e = np.geomspace(lo, hi, bins + 1)
        return np.sqrt(e[:-1] * e[1:])
    e = np.linspace(lo, hi, bins + 1)
    return 0.5 * (e[:-1] + e[1:])


def _cell(values: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest centre for every value."""
    if centres.size == 1:
        return np.zeros(values.size, dtype=np.int64)
    mids = 0.5 * (centres[1:] + centres[:-1])
    out: np.ndarray = np.searchsorted(mids, values)
    return out


def _fraction(a: np.ndarray, b: np.ndarray, ca: np.ndarray, cb: np.ndarray,
              stable: np.ndarray) -> np.ndarray:
    ia, ib = _cell(a, ca), _cell(b, cb)
    tot = np.zeros((cb.size, ca.size))
    ok = np.zeros((cb.size, ca.size))
    np.add.at(tot, (ib, ia), 1.0)
    np.add.at(ok, (ib, ia), stable.astype(float))
    with np.errstate(invalid="ignore"):
        out: np.ndarray = ok / tot
    return out


def _boundary(ax: Axes, ca: np.ndarray, cb: np.ndarray, frac: np.ndarray, colour: str,
              style: str) -> None:
    """The 0.5 contour of a stable fraction (where it changes side), if any."""
    if ca.size < 2 or cb.size < 2 or not np.nanmin(frac) < 0.5 < np.nanmax(frac):
        return
    ax.contour(ca, cb, np.nan_to_num(frac, nan=0.0), levels=[0.5], colors=colour,
               linewidths=1.8, linestyles=style)


def numeric_axes(spec: SweepSpec) -> list[Axis]:
    return [a for a in spec.axes if PARAMETERS[a.name].kind in ("float", "int")]


def _nominal(spec: SweepSpec, axis: Axis) -> float | None:
    v = spec.nominal.value(axis.name, spec.impulse, spec.noise)
    if v is None:
        return None
    return 1.0 if axis.scale else float(v)


def _decorate(ax: Axes, spec: SweepSpec, a: Axis, b: Axis) -> None:
    ax.set_xlabel(label(a.name, a.scale))
    ax.set_ylabel(label(b.name, b.scale))
    if a.log:
        ax.set_xscale("log")
    if b.log:
        ax.set_yscale("log")
    na, nb = _nominal(spec, a), _nominal(spec, b)
    if na is not None and nb is not None:
        ax.plot([na], [nb], marker="*", color="black", markersize=12, linestyle="none",
                label="nominal plant")


def _title(spec: SweepSpec) -> str:
    imp = spec.impulse
    what = ("no impulse" if imp is None else
            f"impulse {imp.magnitude:g} {'N m' if imp.target == 'pole' else 'N'} x "
            f"{imp.width:g} s on the {imp.target} at {imp.time:g} s")
    tl = f"±{spec.track_limit:g} m track" if math.isfinite(spec.track_limit) else "no track limit"
    return f"{spec.name}: {what}, {spec.duration:g} s, {tl}"


def region_maps(spec: SweepSpec, cols: Mapping[str, np.ndarray],
                summaries: Sequence[ControllerSummary], out_dir: Path) -> list[Path]:
    """Write every region map (and the boundary overlays); return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    axes = numeric_axes(spec)
    paths: list[Path] = []
    if len(axes) == 1:
        paths.append(_line(spec, axes[0], cols, summaries, out_dir))
        return paths
    verdict_map = spec.mode == "grid" and len(spec.axes) == 2
    for a, b in itertools.combinations(axes, 2):
        xa, xb = _coords(spec, a, cols), _coords(spec, b, cols)
        ca, cb = _edges(spec, a, xa), _edges(spec, b, xb)
        overlay = new_figure((8.6, 5.2))
        oax = overlay.add_subplot()
        for k, s in enumerate(summaries):
            sel = cols["controller"] == s.name
            stable = cols["verdict"][sel] == "stable"
            frac = _fraction(xa[sel], xb[sel], ca, cb, stable)
            fig = new_figure((8.2, 5.2))
            ax = fig.add_subplot()
            if verdict_map:
                codes = {"stable": 0, "tripped": 1, "diverged": 2}
                grid = np.full((cb.size, ca.size), np.nan)
                v = np.array([codes[str(x)] for x in cols["verdict"][sel]], dtype=float)
                grid[_cell(xb[sel], cb), _cell(xa[sel], ca)] = v
                from matplotlib.colors import ListedColormap

                cmap = ListedColormap(list(VERDICT_COLOURS.values()))
                ax.pcolormesh(ca, cb, grid, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
                from matplotlib.patches import Patch

                handles = [Patch(color=c, label=n) for n, c in VERDICT_COLOURS.items()]
            else:
                mesh = ax.pcolormesh(ca, cb, frac, cmap="RdYlGn", vmin=0.0, vmax=1.0,
                                     shading="nearest")
                fig.colorbar(mesh, ax=ax, label="fraction of stable cases")
                handles = []
            pole = _fraction(xa[sel], xb[sel], ca, cb, cols["pole_verdict"][sel] == "stable")
            colour = _LINE_COLOURS[k % len(_LINE_COLOURS)]
            _boundary(ax, ca, cb, frac, "black", "-")
            _boundary(ax, ca, cb, pole, "black", "--")
            _boundary(oax, ca, cb, frac, colour, "-")
            _boundary(oax, ca, cb, pole, colour, "--")
            oax.plot([], [], color=colour, label=f"{display(s.name)} ({s.stable_fraction:.0%} "
                     f"stable, pole up {s.pole_stable_fraction:.0%})")
            _decorate(ax, spec, a, b)
            ax.plot([], [], color="black", label="boundary: stable")
            ax.plot([], [], color="black", linestyle="--", label="boundary: pole stays up")
            ax.set_title(f"{display(s.name)}: stability region ({s.stable_fraction:.1%} of "
                         f"{s.runs} cases stable)\n{_title(spec)}", fontsize=8.5)
            ax.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="upper left",
                      bbox_to_anchor=(1.02, 1.0), fontsize=7, frameon=False)
            paths.append(save_png(fig, out_dir / f"region_{s.name}__{a.name}__{b.name}.png"))
        _decorate(oax, spec, a, b)
        oax.plot([], [], color="grey", label="solid: stable (track limit)")
        oax.plot([], [], color="grey", linestyle="--", label="dashed: pole stays up")
        oax.set_title(f"Stability boundaries of every controller\n{_title(spec)}", fontsize=8.5)
        oax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        paths.append(save_png(overlay, out_dir / f"boundaries__{a.name}__{b.name}.png"))
    return paths


def _line(spec: SweepSpec, axis: Axis, cols: Mapping[str, np.ndarray],
          summaries: Sequence[ControllerSummary], out_dir: Path) -> Path:
    x = _coords(spec, axis, cols)
    centres = _edges(spec, axis, x)
    fig = new_figure((6.4, 4.2))
    ax = fig.add_subplot()
    for k, s in enumerate(summaries):
        sel = cols["controller"] == s.name
        idx = _cell(x[sel], centres)
        stable = (cols["verdict"][sel] == "stable").astype(float)
        tot = np.bincount(idx, minlength=centres.size)
        ok = np.bincount(idx, weights=stable, minlength=centres.size)
        with np.errstate(invalid="ignore"):
            ax.plot(centres, ok / tot, marker="o", markersize=3,
                    color=_LINE_COLOURS[k % len(_LINE_COLOURS)], label=display(s.name))
    ax.set_xlabel(label(axis.name, axis.scale))
    ax.set_ylabel("fraction of stable cases")
    ax.set_ylim(-0.05, 1.05)
    if axis.log:
        ax.set_xscale("log")
    nominal = _nominal(spec, axis)
    if nominal is not None:
        ax.axvline(nominal, color="black", linestyle=":", label="nominal")
    ax.legend(fontsize=8)
    ax.set_title(_title(spec), fontsize=8.5)
    return save_png(fig, out_dir / f"region__{axis.name}.png")


def fraction_figure(spec: SweepSpec, summaries: Sequence[ControllerSummary],
                    path: Path) -> Path:
    """Stacked bars: the fraction of stable / tripped / diverged runs per controller."""
    fig = new_figure((1.3 * len(summaries) + 3.0, 4.0))
    ax = fig.add_subplot()
    names = [display(s.name) for s in summaries]
    bottom = np.zeros(len(summaries))
    for verdict, colour in VERDICT_COLOURS.items():
        vals = np.array([getattr(s, verdict) / s.runs if s.runs else 0.0 for s in summaries])
        ax.bar(names, vals, bottom=bottom, color=colour, label=verdict)
        for i, (v, b) in enumerate(zip(vals, bottom)):
            if v > 0.04:
                ax.text(i, b + v / 2, f"{v:.0%}", ha="center", va="center", fontsize=8)
        bottom += vals
    ax.set_ylabel(f"fraction of the {summaries[0].runs if summaries else 0} cases")
    ax.set_ylim(0, 1)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title(_title(spec), fontsize=8)
    return save_png(fig, path)
