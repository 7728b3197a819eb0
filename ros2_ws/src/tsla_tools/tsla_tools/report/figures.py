"""Figures of the report (matplotlib, Agg, PNG): the paper's four waveforms (Figs. 13-18).

- :func:`plot_waveforms`: one run, four panels x [m], xdot [m/s], phi [deg], phidot [deg/s]
  against t [s], the disturbance onset marked (dashed line).
- :func:`plot_overlay`: the same panels with one line per controller, legend.
- :func:`make_figures`: every figure of a results tree (one per run, one overlay per test,
  and the ANFIS learning curve, :func:`tsla_tools.training.plot.plot_learning_curve`).

A diverged run (|phi| > 90 deg, non-finite, or tripped) is drawn up to its divergence and
the y-axes are limited to the range of the runs that stayed up (or, if none did, to the
diverged run's range up to its divergence, padded), with "<name> diverged at t=... s"
written in the panel, so the other lines stay readable.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers import registry
from tsla_tools.analysis.bag_metrics import Run, load_run

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from tsla_tools.report.metrics_file import ExperimentResult

PANELS = (
    ("cart position x [m]", 0, 1.0),
    ("cart velocity ẋ [m/s]", 1, 1.0),
    ("pendulum φ = θ − π [deg]", 2, 180.0 / math.pi),
    ("pendulum rate θ̇ [deg/s]", 3, 180.0 / math.pi),
)
DASHED = "anfis"
"""The trained student is dashed, so that TS-LA on top of its LQR teacher leaves both visible."""
WHOLE_RUN_DEG = 180.0
"""Divergence limit of the figures of a test that starts away from upright (a swing-up):
|phi| <= 180 deg always, so the whole run is drawn."""
FIGSIZE = (9.0, 10.0)
DPI = 110


def label(controller: str) -> str:
    """Display name of a controller key (``anfis`` -> ``TS-LA``)."""
    return registry.display(controller)


def color(controller: str) -> str:
    """Report colour of a controller (its registry record's, :func:`registry.color`)."""
    return registry.color(controller)


def style(controller: str) -> str:
    """Line style of a controller: dashed for the trained student (:data:`DASHED`)."""
    return "--" if controller == DASHED else "-"


def _figure(figsize: tuple[float, float] = FIGSIZE) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _cut(run: Run, limit_deg: float) -> tuple[float | None, int]:
    """(time of divergence or trip, number of samples to draw)."""
    times = [v for v in (run.diverged_at(limit_deg), run.tripped_at) if v is not None]
    if not times:
        return None, run.n
    td = min(times)
    return td, max(int(np.searchsorted(run.t, td, side="right")) + 1, 1)


def _limits(values: Sequence[np.ndarray]) -> tuple[float, float] | None:
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return None
    lo = min(float(v.min()) for v in finite)
    hi = max(float(v.max()) for v in finite)
    span = hi - lo
    pad = 0.1 * span if span > 0 else max(abs(hi), 1e-3) * 0.1 + 1e-6
    return lo - pad, hi + pad


def plot_runs(runs: Mapping[str, Run], path: str | os.PathLike[str], title: str,
              t0: float | None = None, limit_deg: float = 90.0) -> Path:
    """Four-panel waveforms, one line per entry of ``runs`` (name -> Run)."""
    fig = _figure()
    axes = fig.subplots(4, 1, sharex=True)
    cuts = {name: _cut(run, limit_deg) for name, run in runs.items()}
    stable = [name for name, (td, _) in cuts.items() if td is None]
    for ax, (ylabel, col, scale) in zip(axes, PANELS, strict=True):
        ranges = []
        for name, run in runs.items():
            td, n = cuts[name]
            y = run.dev[:, col] * scale
            if col == 2:  # phi wraps at ±180°: a gap there, not a vertical line across
                y = y.copy()
                y[1:][np.abs(np.diff(y)) > 180.0] = np.nan
            # a diverged run is drawn up to its divergence only (the rest is wrap-around)
            ax.plot(run.t[:n], y[:n], lw=1.4, ls=style(name), color=color(name),
                    label=label(name))
            if td is None or not stable:
                ranges.append(y[:n] if td is not None else y)
        lim = _limits(ranges)
        if lim is not None:
            ax.set_ylim(*lim)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if t0 is not None:
            ax.axvline(t0, color="0.4", ls="--", lw=1.0,
                       label="disturbance onset" if col == 0 else None)
    notes = [f"{label(name)} {'tripped' if runs[name].tripped else 'diverged'} at "
             f"t={td:.2f} s" for name, (td, _) in cuts.items() if td is not None]
    if notes:
        axes[2].text(0.01, 0.97, "\n".join(notes), transform=axes[2].transAxes, va="top",
                     ha="left", fontsize=9, color="C3",
                     bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "C3"})
        for name, (td, _) in cuts.items():
            if td is not None:
                for ax in axes:
                    ax.axvline(td, color=color(name), ls=":", lw=1.0)
    axes[0].legend(loc="upper right", fontsize=9, ncol=min(len(runs) + 1, 5))
    axes[-1].set_xlabel("time t [s]")
    axes[0].set_title(title)
    fig.align_ylabels(axes)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png")
    return out


def plot_waveforms(run: Run, path: str | os.PathLike[str], title: str, controller: str,
                   t0: float | None = None, limit_deg: float = 90.0) -> Path:
    """One run's four waveforms (the paper's Figs. 13-18 for one controller)."""
    return plot_runs({controller: run}, path, title, t0, limit_deg)


def plot_overlay(runs: Mapping[str, Run], path: str | os.PathLike[str], title: str,
                 t0: float | None = None, limit_deg: float = 90.0) -> Path:
    """The four waveforms of several controllers in one figure (one line each, legend)."""
    return plot_runs(runs, path, title, t0, limit_deg)


@dataclass(frozen=True)
class FigureSet:
    """The PNGs of a results tree, relative to it: per bag, per test, the learning curve."""

    runs: dict[str, str] = field(default_factory=dict)
    overlays: dict[str, str] = field(default_factory=dict)
    learning: str | None = None


def make_figures(results_dir: str | os.PathLike[str], result: ExperimentResult,
                 runs: Mapping[str, Run] | None = None) -> FigureSet:
    """All PNGs under ``results_dir/figures`` (``runs``: bags already loaded, by path)."""
    from tsla_tools.training.plot import plot_learning_curve

    root = Path(results_dir)
    fig_dir = root / "figures"
    loaded: dict[str, Run] = dict(runs or {})
    out = FigureSet()
    by_test: dict[str, dict[str, tuple[Run, float | None]]] = {}
    # tests that start away from upright: drawn whole, without a disturbance onset
    whole = set() if result.scenario is None else set(result.scenario.upright_bands())
    counts: dict[tuple[str, str], int] = {}
    for r in result.runs:
        counts[(r.test, r.controller)] = counts.get((r.test, r.controller), 0) + 1
    for r in result.runs:
        if r.metrics is None or r.bag is None:
            continue
        if r.bag not in loaded:
            loaded[r.bag] = load_run(root / r.bag)
        run = loaded[r.bag]
        t0 = None if r.test in whole else r.metrics.response.t0_s
        limit = WHOLE_RUN_DEG if r.test in whole else 90.0
        name = f"{r.test}_{r.controller}"
        if counts[(r.test, r.controller)] > 1:
            name += "_" + Path(r.bag).name
        title = f"{label(r.controller)}: {r.test.replace('_', ' ')} test"
        png = plot_waveforms(run, fig_dir / f"{name}.png", title, r.controller, t0, limit)
        out.runs[r.bag] = png.relative_to(root).as_posix()
        by_test.setdefault(r.test, {}).setdefault(r.controller, (run, t0))
    for test, ctrls in by_test.items():
        t0s = [t0 for _, t0 in ctrls.values()]
        png = plot_overlay({c: rt for c, (rt, _) in ctrls.items()},
                           fig_dir / f"{test}_overlay.png",
                           f"All controllers: {test.replace('_', ' ')} test",
                           t0s[0] if t0s else None,
                           WHOLE_RUN_DEG if test in whole else 90.0)
        out.overlays[test] = png.relative_to(root).as_posix()
    learning = None
    existing = root / "model" / "anfis_learning.png"
    if existing.is_file():
        learning = existing.relative_to(root).as_posix()
    elif result.training is not None and result.training.train_rmse:
        png = plot_learning_curve(result.training, fig_dir / "learning_curve.png")
        learning = png.relative_to(root).as_posix()
    return FigureSet(out.runs, out.overlays, learning)
