"""Figures of the report (matplotlib, Agg, PNG): the paper's four waveforms (Figs. 13-18)
and the control engineer's panels beside them.

- :func:`plot_runs`: four panels x [m], xdot [m/s], phi [deg], phidot [deg/s] against
  t [s], the disturbance onset marked (dashed line), then the force on the cart (applied,
  a step per tick; the command beside it when the actuator changes it), for a
  ``dc_motor`` actuator the amplifier voltage with ±v_max and the saturated ticks shaded,
  and, where TS-LA and LQR nearly coincide, their difference
  (:mod:`.panels`). With the runs' metrics the φ panel shows each run's settling band and
  settling time; a run with a measurement beside its true state (a hardware profile) has
  the measurement drawn thin under the true state; ``window`` zooms on a time range.
- :func:`plot_waveforms` (one run), :func:`plot_overlay` (one line per controller).
- :func:`make_figures`: every figure of a results tree (one per run, one overlay per test,
  a zoom on the disturbance of each test whose disturbance ends (:mod:`.zoom`), one per
  graph-checked hardware-profile bag, and the ANFIS learning curve,
  :func:`tsla_tools.training.plot.plot_learning_curve`).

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
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_tools.analysis.bag_metrics import Run, load_run
from tsla_tools.figure import new_figure, save_png
from tsla_tools.report import panels, zoom

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from tsla_tools.analysis.records import ResponseMetrics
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
"""Size of the four state panels [in]; every further panel adds :data:`ROW_HEIGHT`."""
ROW_HEIGHT = 2.1
MEASURED_LABEL = "thin: measured"
"""Legend entry of the measurement drawn over the true state (thick)."""


def label(controller: str) -> str:
    """Display name of a controller key (``anfis`` -> ``TS-LA``)."""
    return registry.display(controller)


def color(controller: str) -> str:
    """Report colour of a controller (its registry record's, :func:`registry.color`)."""
    return registry.color(controller)


def style(controller: str) -> str:
    """Line style of a controller: dashed for the trained student (:data:`DASHED`)."""
    return "--" if controller == DASHED else "-"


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


def _in(run: Run, n: int, window: tuple[float, float] | None) -> np.ndarray:
    """Mask of the drawn samples inside ``window`` (all drawn ones without it)."""
    keep = np.zeros(run.n, dtype=bool)
    keep[:n] = True
    if window is not None:
        keep &= (run.t >= window[0]) & (run.t <= window[1])
    return keep


def _voltage(actuator: ActuatorParams | None) -> bool:
    return actuator is not None and actuator.kind is ActuatorKind.DC_MOTOR


def plot_runs(runs: Mapping[str, Run], path: str | os.PathLike[str], title: str,
              t0: float | None = None, limit_deg: float = 90.0, *,
              bands: Mapping[str, ResponseMetrics] | None = None,
              actuator: ActuatorParams | None = None, command_delay: int = 0,
              window: tuple[float, float] | None = None) -> Path:
    """The waveforms and control panels (module docstring), one line per entry of
    ``runs`` (name -> Run), written to ``path`` (:func:`draw_runs`)."""
    fig = draw_runs(runs, title, t0, limit_deg, bands=bands, actuator=actuator,
                    command_delay=command_delay, window=window)
    return save_png(fig, path)


def draw_runs(runs: Mapping[str, Run], title: str, t0: float | None = None,
              limit_deg: float = 90.0, *, bands: Mapping[str, ResponseMetrics] | None = None,
              actuator: ActuatorParams | None = None, command_delay: int = 0,
              window: tuple[float, float] | None = None) -> Figure:
    """The figure of :func:`plot_runs`: rows x, ẋ, φ, θ̇, the force, the voltage (a
    ``dc_motor`` ``actuator``), one difference per nearly coinciding pair; laid out when
    saved (:func:`tsla_tools.figure.save_png`).

    ``bands``: name -> the run's metrics (settling band and time on the φ panel, for
    the runs that stayed up); ``actuator``, ``command_delay`` [ticks]: the plant's, for
    the voltage panel; ``window``: (start, end) [s] to zoom on.
    """
    cuts = {name: _cut(run, limit_deg) for name, run in runs.items()}
    counts = {name: n for name, (_, n) in cuts.items()}
    stable = [name for name, (td, _) in cuts.items() if td is None]
    pairs = panels.near_pairs(runs, counts)
    volts = _voltage(actuator)
    rows = len(PANELS) + 1 + int(volts) + len(pairs)
    fig = new_figure((FIGSIZE[0], FIGSIZE[1] + ROW_HEIGHT * (rows - len(PANELS))))
    axes = list(fig.subplots(rows, 1, sharex=True))
    names = {n: label(n) for n in runs}
    colors = {n: color(n) for n in runs}
    measured = any(r.measured is not None for r in runs.values())
    for ax, (ylabel, col, scale) in zip(axes, PANELS, strict=False):
        ranges = []
        for name, run in runs.items():
            td, n = cuts[name]
            y = run.dev[:, col] * scale
            if col == 2:  # phi wraps at ±180°: a gap there, not a vertical line across
                y = y.copy()
                y[1:][np.abs(np.diff(y)) > 180.0] = np.nan
            panels.draw_measured(ax, run, col, scale, "k" if len(runs) == 1 else colors[name],
                                 n,
                                 MEASURED_LABEL if col == 0 and
                                 name == next(iter(runs)) else None)
            # a diverged run is drawn up to its divergence only (the rest is wrap-around)
            ax.plot(run.t[:n], y[:n], lw=1.4, ls=style(name), color=colors[name],
                    label=names[name])
            keep = _in(run, n, window)
            if td is None or not stable:
                ranges.append(y[keep])
                if run.measured is not None and col != 2:
                    ranges.append(run.measured[keep, col] * scale)
        if col == 2 and bands:
            for name in runs:
                if name in bands and name in stable:
                    panels.draw_band(ax, bands[name], colors[name], names[name],
                                     panels.window_of(list(runs.values())))
        lim = _limits(ranges)
        if lim is not None:
            ax.set_ylim(*lim)
        ax.set_ylabel(ylabel)
    force_ax = axes[len(PANELS)]
    show_cmd = actuator is not None and actuator.kind is not ActuatorKind.IDEAL
    panels.draw_force(force_ax, runs, counts, colors, names, {n: style(n) for n in runs},
                      show_cmd)
    # as the states: limited to the runs that stayed up (all if none did), in the window
    shown = {n: r for n, r in runs.items() if n in stable or not stable}
    keeps = {n: _in(r, counts[n], window) for n, r in shown.items()}
    lim = _limits([r.u_applied[keeps[n]] for n, r in shown.items()]
                  + [r.u_cmd[keeps[n]] for n, r in shown.items()
                     if show_cmd and r.u_cmd is not None])
    if lim is not None:
        force_ax.set_ylim(*lim)
    if show_cmd:
        force_ax.legend(loc="upper right", fontsize=8, ncol=min(2 * len(runs), 4))
    if volts:
        assert actuator is not None
        panels.draw_voltage(axes[len(PANELS) + 1], runs, counts, colors, names, actuator,
                            command_delay)
    for ax, (a, b) in zip(axes[len(PANELS) + 1 + int(volts):], pairs, strict=True):
        panels.draw_difference(ax, runs[a], runs[b], colors[a], f"{names[a]} − {names[b]}",
                               window)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if t0 is not None:
            ax.axvline(t0, color="0.4", ls="--", lw=1.0,
                       label="disturbance onset" if ax is axes[0] else None)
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
    entries = len(runs) + int(t0 is not None) + int(measured)
    axes[0].legend(loc="upper right", fontsize=8 if measured else 9, ncol=min(entries, 5))
    if bands:
        axes[2].legend(loc="lower right", fontsize=7, ncol=2)
    if window is not None:
        axes[-1].set_xlim(*window)
    axes[-1].set_xlabel("time t [s]")
    axes[0].set_title(title)
    fig.align_ylabels(axes)
    return fig


def plot_waveforms(run: Run, path: str | os.PathLike[str], title: str, controller: str,
                   t0: float | None = None, limit_deg: float = 90.0, *,
                   bands: Mapping[str, ResponseMetrics] | None = None,
                   actuator: ActuatorParams | None = None, command_delay: int = 0,
                   window: tuple[float, float] | None = None) -> Path:
    """One run's waveforms (the paper's Figs. 13-18 for one controller) and its panels."""
    return plot_runs({controller: run}, path, title, t0, limit_deg, bands=bands,
                     actuator=actuator, command_delay=command_delay, window=window)


def plot_overlay(runs: Mapping[str, Run], path: str | os.PathLike[str], title: str,
                 t0: float | None = None, limit_deg: float = 90.0, *,
                 bands: Mapping[str, ResponseMetrics] | None = None,
                 actuator: ActuatorParams | None = None, command_delay: int = 0,
                 window: tuple[float, float] | None = None) -> Path:
    """The waveforms of several controllers in one figure (one line each, legend)."""
    return plot_runs(runs, path, title, t0, limit_deg, bands=bands, actuator=actuator,
                     command_delay=command_delay, window=window)


@dataclass(frozen=True)
class FigureSet:
    """The PNGs of a results tree, relative to it: per bag, per test (overlay and the zoom
    on its disturbance), per graph-checked profile bag, the learning curve."""

    runs: dict[str, str] = field(default_factory=dict)
    overlays: dict[str, str] = field(default_factory=dict)
    learning: str | None = None
    zooms: dict[str, str] = field(default_factory=dict)
    checks: dict[str, str] = field(default_factory=dict)


def _plant(result: ExperimentResult, profile: str | None = None) -> tuple[ActuatorParams
                                                                          | None, int]:
    """The actuator and command delay [ticks] of the scenario's plant (on ``profile``),
    from its flat ``actuator.*`` and ``delay.command_ticks`` parameters."""
    from tsla_plant import hardware

    if result.scenario is None:
        return None, 0
    plant = dict(result.scenario.plant)
    if profile is not None:
        from tsla_tools.experiment.beyond import profile_plant

        plant = profile_plant(plant, profile)
    flat = hardware.resolve(plant)
    act = ActuatorParams.from_mapping({k.removeprefix("actuator."): v for k, v in flat.items()
                                       if k.startswith("actuator.")})
    return act, hardware.command_delay(flat)


def make_figures(results_dir: str | os.PathLike[str], result: ExperimentResult,
                 runs: Mapping[str, Run] | None = None) -> FigureSet:
    """All PNGs under ``results_dir/figures`` (``runs``: bags already loaded, by path)."""
    from tsla_tools.training.plot import plot_learning_curve

    root = Path(results_dir)
    fig_dir = root / "figures"
    loaded: dict[str, Run] = dict(runs or {})
    out = FigureSet()
    by_test: dict[str, dict[str, tuple[Run, float | None, ResponseMetrics]]] = {}
    # tests that start away from upright: drawn whole, without a disturbance onset
    whole = set() if result.scenario is None else set(result.scenario.upright_bands())
    actuator, delay = _plant(result)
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
        bands = None if r.test in whole else {r.controller: r.metrics.response}
        if bands is not None and zoom.window({r.controller: run}, bands) is None:
            bands = None  # a lasting disturbance (noise): no settling to show
        png = plot_waveforms(run, fig_dir / f"{name}.png", title, r.controller, t0, limit,
                             bands=bands, actuator=actuator, command_delay=delay)
        out.runs[r.bag] = png.relative_to(root).as_posix()
        by_test.setdefault(r.test, {}).setdefault(r.controller, (run, t0, r.metrics.response))
    for test, ctrls in by_test.items():
        t0s = [t0 for _, t0, _ in ctrls.values()]
        t0 = t0s[0] if t0s else None
        limit = WHOLE_RUN_DEG if test in whole else 90.0
        group = {c: rt for c, (rt, _, _) in ctrls.items()}
        bands = None if test in whole else {c: m for c, (_, _, m) in ctrls.items()}
        win = None if bands is None else zoom.window(group, bands)
        if win is None:
            bands = None  # a lasting disturbance (noise): no settling to show
        text = test.replace("_", " ")
        png = plot_overlay(group, fig_dir / f"{test}_overlay.png",
                           f"All controllers: {text} test", t0, limit, bands=bands,
                           actuator=actuator, command_delay=delay)
        out.overlays[test] = png.relative_to(root).as_posix()
        if win is not None:
            png = plot_overlay(group, fig_dir / f"{test}_zoom.png",
                               f"All controllers: {text} test, the disturbance "
                               f"({win[0]:.3g} to {win[1]:.3g} s)", t0, limit, bands=bands,
                               actuator=actuator, command_delay=delay, window=win)
            out.zooms[test] = png.relative_to(root).as_posix()
    for p in result.profiles:
        p_act, p_delay = _plant(result, p.profile)
        for c in p.checks:
            run = loaded.get(c.bag) or load_run(root / c.bag)
            bands = {c.controller: c.graph_metrics.response}
            win = zoom.window({c.controller: run}, bands)
            png = plot_waveforms(run, fig_dir / f"{p.profile}_check_{c.test}_{c.controller}"
                                 ".png", f"{label(c.controller)} on {p.profile}: "
                                 f"{c.test.replace('_', ' ')} test, graph run (true and "
                                 "measured state)", c.controller,
                                 c.graph_metrics.response.t0_s,
                                 bands=bands if win is not None else None,
                                 actuator=p_act, command_delay=p_delay,
                                 window=win or zoom.detail(run, c.graph_metrics.response))
            out.checks[c.bag] = png.relative_to(root).as_posix()
    learning = None
    existing = root / "model" / "anfis_learning.png"
    if existing.is_file():
        learning = existing.relative_to(root).as_posix()
    elif result.training is not None and result.training.train_rmse:
        png = plot_learning_curve(result.training, fig_dir / "learning_curve.png")
        learning = png.relative_to(root).as_posix()
    return FigureSet(out.runs, out.overlays, learning, out.zooms, out.checks)
