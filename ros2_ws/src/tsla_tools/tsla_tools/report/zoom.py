"""The time window of a figure's zoom on a disturbance that ends (an impulse).

:func:`window` gives ``(onset - BEFORE_S, onset + Ts_max + margin)`` [s], with ``Ts_max``
the longest finite settling time of the runs (their metrics' ``settling_time_s``) and
``margin = max(MIN_MARGIN_S, MARGIN_FRACTION Ts_max)``, at least :data:`MIN_MARGIN_S`
past the disturbance's end, and inside the record. No window for a disturbance that
lasts (white noise over the whole record: more than :data:`LASTING_FRACTION` of the
time after its onset) or for runs without a disturbance; :func:`detail` gives a short
window about the peak instead.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from tsla_tools.analysis.bag_metrics import Run
from tsla_tools.analysis.records import ResponseMetrics

BEFORE_S = 0.5
"""The zoom starts this long before the disturbance onset [s]."""
MIN_MARGIN_S = 1.0
"""Shortest time shown after the settling time and after the disturbance's end [s]."""
MARGIN_FRACTION = 0.25
"""Time shown after the settling time, as a fraction of it."""
UNSETTLED_S = 5.0
"""Time shown after the onset when no run settles [s]."""
LASTING_FRACTION = 0.2
"""A disturbance longer than this fraction of the time after its onset is not zoomed on."""
DETAIL_S = 3.0
"""Length of :func:`detail`'s window [s]."""


def disturbance_span(run: Run) -> tuple[float, float] | None:
    """(onset, end) [s] of the run's non-zero disturbance; the end is the last non-zero
    sample's stamp plus its hold (one sample period). None without one."""
    d = run.disturbance
    if d is None or d.t.size == 0:
        return None
    nz = np.flatnonzero((d.force != 0.0) | (d.torque != 0.0))
    if nz.size == 0:
        return None
    last = int(nz[-1])
    hold = float(d.t[last + 1] - d.t[last]) if last + 1 < d.t.size else (
        float(np.median(np.diff(d.t))) if d.t.size > 1 else 0.0)
    return float(d.t[int(nz[0])]), float(d.t[last]) + hold


def window(runs: Mapping[str, Run], metrics: Mapping[str, ResponseMetrics]
           ) -> tuple[float, float] | None:
    """The zoom window of these runs (module docstring), None if there is none."""
    spans = [s for s in (disturbance_span(r) for r in runs.values()) if s is not None]
    if not spans or not runs:
        return None
    onset = min(s[0] for s in spans)
    end_dist = max(s[1] for s in spans)
    t_first = min(float(r.t[0]) for r in runs.values() if r.n)
    t_last = max(float(r.t[-1]) for r in runs.values() if r.n)
    if end_dist - onset > LASTING_FRACTION * (t_last - onset):
        return None
    settle = [m.settling_time_s for m in metrics.values() if math.isfinite(m.settling_time_s)]
    if settle:
        ts = max(settle)
        end = onset + ts + max(MIN_MARGIN_S, MARGIN_FRACTION * ts)
    else:
        end = onset + UNSETTLED_S
    end = min(max(end, end_dist + MIN_MARGIN_S), t_last)
    start = max(onset - BEFORE_S, t_first)
    return (start, end) if end > start else None


def detail(run: Run, metrics: ResponseMetrics) -> tuple[float, float] | None:
    """A :data:`DETAIL_S` window centred on the run's peak |φ| (``peak_phi_time_s`` after
    ``t0_s``), inside the record: where a lasting disturbance (noise) shows the sensors
    (encoder steps, filtered velocities) beside the true state."""
    if run.n < 2 or not math.isfinite(metrics.peak_phi_time_s):
        return None
    mid = metrics.t0_s + metrics.peak_phi_time_s
    start = max(float(run.t[0]), mid - DETAIL_S / 2)
    end = min(float(run.t[-1]), start + DETAIL_S)
    return (start, end) if end > start else None
