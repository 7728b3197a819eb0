"""Panels the report's figures add to the paper's four waveforms (matplotlib axes).

- :func:`draw_force`: the force on the cart, the applied one as held over each tick
  (``Run.u_applied``, a step per tick) and, where the actuator changes it, the command;
- :func:`amplifier_voltage` and :func:`draw_voltage`: the ``dc_motor`` amplifier voltage,
  recomputed as the plant computes it (:meth:`tsla_plant.actuator.Actuator.voltage` of the
  command ``command_delay`` ticks back and the true cart velocity at the start of the
  tick), with the ±v_max limits and the saturated ticks shaded;
- :func:`draw_band`: the settling band of the metrics (``±b_φ`` about 0, b_φ =
  ``phi_band_deg``, and the settling time ``t0 + Ts``);
- :func:`near_pairs` and :func:`draw_difference`: the difference of two controllers whose
  lines nearly coincide (TS-LA on its LQR teacher);
- :func:`draw_measured`: the measurement (``joint_states``) beside the true state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers.node_specs import STUDENT_PAIRS
from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import Actuator, ActuatorParams
from tsla_tools.analysis.bag_metrics import Run

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from tsla_tools.analysis.records import ResponseMetrics

NEAR_FRACTION = 0.05
"""Two runs nearly coincide when max |a - b| of φ is below this fraction of the range of
the reference run's φ: the figure then adds their difference."""
PAIRS = STUDENT_PAIRS
"""(student, reference) pairs whose difference is drawn when they nearly coincide."""
SATURATION_TOL = 1e-9
"""|V| >= v_max (1 - this) counts as saturated."""


def amplifier_voltage(run: Run, actuator: ActuatorParams,
                      command_delay: int = 0) -> tuple[FloatArray, str]:
    """The voltage held over each tick ``[t_k, t_k+1)`` [V] and how it was obtained.

    With the command in the bag (``Run.u_cmd``): exactly the plant's
    ``Actuator.voltage(u[k - command_delay], xdot[k])`` (0 before the first delayed
    command), ``xdot`` the true cart velocity (``Run.states``); ``"command"``.
    Without it (an offline run): from the applied force, inverting
    ``F = (dF/dV) V - c ẋ`` with ẋ the mean of the tick's two samples; ``"applied force"``.
    The last sample repeats the one before (nothing is applied after it).
    """
    act = Actuator(actuator)
    xdot = run.states[:, 1]
    if run.u_cmd is not None:
        held = np.concatenate([np.zeros(command_delay), run.u_cmd])[:run.n]
        volts = np.array([act.voltage(float(u), float(v)) for u, v in zip(held, xdot,
                                                                            strict=True)])
        return volts, "command"
    mean_v = np.append(0.5 * (xdot[:-1] + xdot[1:]), xdot[-1]) if run.n > 1 else xdot
    volts = (run.u_applied + actuator.damping * mean_v) / actuator.force_per_volt
    return np.clip(volts, -actuator.v_max, actuator.v_max), "applied force"


def saturated_spans(t: FloatArray, volts: FloatArray,
                    v_max: float) -> list[tuple[float, float]]:
    """``[(start, end), ...]`` [s] of the ticks held at the limit (``|V| >= v_max``)."""
    sat = np.abs(volts) >= v_max * (1.0 - SATURATION_TOL)
    spans = []
    k, n = 0, int(t.size)
    while k < n:
        if sat[k]:
            j = k
            while j + 1 < n and sat[j + 1]:
                j += 1
            end = float(t[j + 1]) if j + 1 < n else float(t[j])
            spans.append((float(t[k]), end))
            k = j + 1
        else:
            k += 1
    return spans


def draw_force(ax: Axes, runs: Mapping[str, Run], counts: Mapping[str, int],
               colors: Mapping[str, str], labels: Mapping[str, str],
               styles: Mapping[str, str], show_command: bool) -> None:
    """The applied force (a step per tick) of every run; the command dotted beside it
    when ``show_command`` (an actuator that changes it)."""
    for name, run in runs.items():
        n = counts[name]
        ax.step(run.t[:n], run.u_applied[:n], where="post", lw=1.2, ls=styles[name],
                color=colors[name], label=f"{labels[name]} applied")
        if show_command and run.u_cmd is not None:
            ax.step(run.t[:n], run.u_cmd[:n], where="post", lw=0.8, ls=":",
                    color=colors[name], alpha=0.8, label=f"{labels[name]} command")
    ax.set_ylabel("force on the cart u [N]")


def draw_voltage(ax: Axes, runs: Mapping[str, Run], counts: Mapping[str, int],
                 colors: Mapping[str, str], labels: Mapping[str, str],
                 actuator: ActuatorParams, command_delay: int) -> None:
    """The amplifier voltage of every run, ±v_max dashed, the saturated ticks shaded."""
    v_max = actuator.v_max
    sources = set()
    for name, run in runs.items():
        n = counts[name]
        volts, src = amplifier_voltage(run, actuator, command_delay)
        sources.add(src)
        ax.step(run.t[:n], volts[:n], where="post", lw=1.0, color=colors[name],
                label=labels[name])
        for i, (a, b) in enumerate(saturated_spans(run.t[:n], volts[:n], v_max)):
            ax.axvspan(a, b, color=colors[name], alpha=0.18, lw=0,
                       label=f"{labels[name]} saturated" if i == 0 else None)
    for sign in (1.0, -1.0):
        ax.axhline(sign * v_max, color="0.3", ls="--", lw=0.9,
                   label=f"±v_max = {v_max:g} V" if sign > 0 else None)
    ax.set_ylim(-1.15 * v_max, 1.15 * v_max)
    how = " / ".join(sorted(sources))
    ax.set_ylabel(f"amplifier V [V]\n(from the {how})", fontsize=9)
    ax.legend(loc="upper right", fontsize=8, ncol=3)


def draw_band(ax: Axes, metrics: ResponseMetrics, color: str, label: str,
              t_end: float) -> None:
    """The settling band ±b_φ [deg] from the onset, and the settling time t0 + Ts."""
    b = metrics.phi_band_deg
    if not (math.isfinite(b) and b > 0):
        return
    t0 = metrics.t0_s
    ts = metrics.settling_time_s
    ax.fill_between([t0, t_end], [-b, -b], [b, b], color=color, alpha=0.15, lw=0,
                    label=f"{label}: band ±{b:.3g}°, Ts = {ts:.3g} s" if math.isfinite(ts)
                    else f"{label}: band ±{b:.3g}°, not settled (Ts = ∞)")
    if math.isfinite(ts):
        ax.axvline(t0 + ts, color=color, ls="-.", lw=0.9)


def near_pairs(runs: Mapping[str, Run], counts: Mapping[str, int]) -> list[tuple[str, str]]:
    """The :data:`PAIRS` present whose φ nearly coincide (:data:`NEAR_FRACTION`), both
    drawn whole (neither diverged) and on the same samples."""
    out = []
    for a, b in PAIRS:
        if a not in runs or b not in runs:
            continue
        ra, rb = runs[a], runs[b]
        if counts[a] != ra.n or counts[b] != rb.n or ra.n != rb.n or ra.n < 2:
            continue
        if not np.array_equal(ra.t, rb.t):
            continue
        pa, pb = ra.dev[:, 2], rb.dev[:, 2]
        span = float(np.ptp(pb))
        if span > 0 and float(np.max(np.abs(pa - pb))) < NEAR_FRACTION * span:
            out.append((a, b))
    return out


def draw_difference(ax: Axes, a: Run, b: Run, color: str, label: str,
                    window: tuple[float, float] | None = None) -> None:
    """φ of ``a`` minus φ of ``b`` [deg], with max |difference| against b's φ range."""
    sel = np.ones(a.n, dtype=bool) if window is None else (
        (a.t >= window[0]) & (a.t <= window[1]))
    diff = np.degrees(a.dev[:, 2] - b.dev[:, 2])
    ax.plot(a.t[sel], diff[sel], lw=1.0, color=color)
    ax.axhline(0.0, color="0.5", lw=0.6)
    span = float(np.degrees(np.ptp(b.dev[:, 2])))
    peak = float(np.max(np.abs(diff)))
    ax.text(0.01, 0.95, f"max |Δφ| = {peak:.3g}° ({100 * peak / span:.2g} % of the range of "
            "φ)", transform=ax.transAxes, va="top", ha="left", fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})
    ax.set_ylabel(f"Δφ = {label} [deg]", fontsize=9)


def draw_measured(ax: Axes, run: Run, col: int, scale: float, color: str, n: int,
                  label: str | None) -> None:
    """The measured state (``joint_states``, a thin line over the true state's)."""
    if run.measured is None:
        return
    y = run.measured[:, col]
    if col == 2:  # theta -> phi = wrap(theta - pi), gaps where it wraps at ±180°
        y = np.mod(y, 2.0 * math.pi) - math.pi
        y[1:][np.abs(np.diff(y)) > math.pi] = np.nan
    y = y * scale
    ax.plot(run.t[:n], y[:n], lw=0.7, color=color, alpha=0.7, ls="-", label=label,
            zorder=3)


def window_of(runs: Sequence[Run]) -> float:
    """The last sample time of the runs [s]."""
    return max((float(r.t[-1]) for r in runs if r.n), default=0.0)
