"""Figures of the stages after the comparison (PNG, :mod:`tsla_tools.figure`).

- :func:`plot_regions`: per amplifier limit, every controller's bisection from rest along
  ``phi_0`` [deg] (recovered and lost starts, the largest recovered marked);
- :func:`plot_region_maps`: every controller's 2-D map over ``(phi_0, phidot_0)``
  (recovered green, lost grey), one row per amplifier limit;
- :func:`plot_swingup`: the swing-up's angle from hanging, not wrapped [deg], cart position
  [m] and amplifier voltage [V] against t [s], with the bound's time and excursion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tsla_plant.integrate import Trajectory
from tsla_tools.figure import new_figure, save_png
from tsla_tools.teacher.regions import RegionEntry, RegionsRecord
from tsla_tools.teacher.swingup import SwingupResult


def _by_volt(regions: RegionsRecord) -> dict[float, list[RegionEntry]]:
    out: dict[float, list[RegionEntry]] = {}
    for e in regions.entries:
        out.setdefault(e.member.v_max, []).append(e)
    return dict(sorted(out.items()))


def plot_regions(regions: RegionsRecord, path: Path) -> Path:
    """The bisections from rest (module docstring)."""
    groups = _by_volt(regions)
    fig = new_figure((10.0, 1.0 + 0.45 * max(len(g) for g in groups.values()) * len(groups)))
    for i, (v, entries) in enumerate(groups.items()):
        ax = fig.add_subplot(len(groups), 1, i + 1)
        for j, e in enumerate(entries):
            pts = np.asarray([(math.degrees(p), ok) for p, ok in e.result.from_rest.points])
            ok = pts[:, 1] > 0.5
            ax.plot(pts[ok, 0], [j] * int(ok.sum()), "o", color="#2ca02c", ms=5)
            ax.plot(pts[~ok, 0], [j] * int((~ok).sum()), "x", color="0.4", ms=6)
            if e.from_rest is not None:
                ax.plot([0.0, math.degrees(e.from_rest)], [j, j], "-", color="#2ca02c", lw=3,
                        alpha=0.5)
                ax.annotate(f"{math.degrees(e.from_rest):.1f}°",
                            (math.degrees(e.from_rest), j), xytext=(4, 4),
                            textcoords="offset points", fontsize=7)
        ax.set_yticks(range(len(entries)))
        ax.set_yticklabels([e.member.label for e in entries], fontsize=7)
        ax.set_ylim(-0.6, len(entries) - 0.4)
        ax.set_xlabel("φ₀ from rest [deg] (o recovered, x lost; bar: largest by bisection)")
        ax.set_title(f"±{v:g} V: {regions.criterion.describe()}", fontsize=8, loc="left")
        ax.grid(axis="x", alpha=0.3)
    return save_png(fig, path)


def plot_region_maps(regions: RegionsRecord, path: Path) -> Path | None:
    """The 2-D maps (module docstring); None when no entry has one."""
    from matplotlib.colors import ListedColormap

    groups = {v: [e for e in es if e.result.map] for v, es in _by_volt(regions).items()}
    groups = {v: es for v, es in groups.items() if es}
    if not groups:
        return None
    cols = max(len(es) for es in groups.values())
    fig = new_figure((2.9 * cols + 0.6, 2.7 * len(groups)))
    cmap = ListedColormap(["#d0d0d0", "#2ca02c"])
    for i, (v, entries) in enumerate(groups.items()):
        for j, e in enumerate(entries):
            ax = fig.add_subplot(len(groups), cols, i * cols + j + 1)
            phis, dots = np.degrees(e.result.phis), np.asarray(e.result.phidots)
            dp = (phis[1] - phis[0]) / 2 if len(phis) > 1 else 1.0
            dw = (dots[1] - dots[0]) / 2 if len(dots) > 1 else 0.5
            ax.imshow(np.asarray(e.result.map), origin="lower", aspect="auto", cmap=cmap,
                      vmin=0.0, vmax=1.0,
                      extent=(phis[0] - dp, phis[-1] + dp, dots[0] - dw, dots[-1] + dw))
            ax.set_title(f"{e.member.label}, ±{v:g} V", fontsize=8)
            ax.set_xlabel("φ₀ [deg]", fontsize=8)
            if j == 0:
                ax.set_ylabel("φ̇₀ [rad/s]", fontsize=8)
    return save_png(fig, path)


def plot_swingup(result: SwingupResult, tr: Trajectory, volts: Sequence[float], path: Path
                 ) -> Path:
    """The swing-up (module docstring)."""
    fig = new_figure((11.0, 3.0))
    axes = [fig.add_subplot(1, 3, k + 1) for k in range(3)]
    theta = np.degrees(tr.states[:, 2])
    axes[0].plot(tr.t, theta, color="C0", lw=1.2)
    band = math.degrees(result.band)
    lo, hi = math.floor(theta.min() / 360.0), math.ceil(theta.max() / 360.0)
    ups = [180.0 + 360.0 * j for j in range(lo - 1, hi + 1)]  # every upright theta
    ups = [u for u in ups if theta.min() - band <= u <= theta.max() + band]
    for k, up in enumerate(ups):
        axes[0].axhspan(up - band, up + band, color="#2ca02c", alpha=0.2,
                        label=None if k else f"upright ±{band:g}°")
    axes[1].plot(tr.t, tr.states[:, 0], color="C1", lw=1.2)
    for s in (-1, 1):
        axes[1].axhline(s * result.bound_peak_x, color="C3", ls="--", lw=0.8)
    axes[2].step(tr.t[:len(volts)], volts, where="post", color="C2", lw=1.0)
    for ax in axes:
        ax.axvline(result.bound_time, color="C3", ls="--", lw=0.8)
        if math.isfinite(result.time_to_upright):
            ax.axvline(result.time_to_upright, color="k", ls=":", lw=0.8)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("θ from hanging, not wrapped [deg]")
    axes[1].set_ylabel("x [m] (dashed: the bound's peak)")
    axes[2].set_ylabel("amplifier voltage [V]")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{result.controller} from hanging (θ = 0), ±{result.v_max:g} V: upright at "
                 f"{result.time_to_upright:.2f} s (dotted), peak |x| {result.peak_x:.3f} m; the "
                 f"bound (dashed): {result.bound_time:g} s, {result.bound_peak_x:g} m",
                 fontsize=9)
    return save_png(fig, path)
