r"""Verdicts and response metrics of a batch of runs, as the robustness study rates one run.

This is :func:`tsla_tools.analysis.robustness.run_case` (verdicts) with
:func:`tsla_tools.analysis.metrics.compute_metrics` (metrics), vectorised over the cases
of a :class:`tsla_plant.batch.BatchTrajectory` run on an unlimited track:

* a case whose ``|x|`` passes the runaway limit (``max(1000 m, 10 x track_limit)``) ends
  at that sample (the per-case run stops there) and counts as diverged there;
* ``bad`` samples: ``|phi| > 90 deg``, a non-finite value, at or after a non-finite
  command (replaced by 0 N), or the runaway sample; ``k_div`` = the first;
* ``k_trip`` = the first sample with ``|x| > track_limit``;
* ``verdict``: the first failure wins: ``tripped`` if ``k_trip < k_div``, ``diverged`` if
  ``k_div``, else ``stable``; ``pole_verdict``: ``diverged`` if ``k_div`` else ``stable``;
* the metrics use the samples up to the failure (all of them if none), from the first
  sample with ``t >= t0`` (``t0`` = the impulse onset); the command of the last sample is
  the previous one held:

.. math::

    \varphi_{peak} = \max |\varphi|,\qquad x_{peak} = \max |x|,\qquad
    E_u = \int u^2\,dt \ \text{(trapezoid)}

    T_s = t^* - t_0,\ |\varphi(t)| \le 0.02\,\varphi_{peak}\ \forall t \ge t^*
    \ \text{(interpolated; 0 if never outside; inf if outside at the end or diverged)}

Fewer than two samples in the window (a failure before ``t0``) give ``inf`` metrics, as
the study does. Values agree with the per-case functions to rounding (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsla_msgs_py.types import BoolArray, FloatArray, IntArray
from tsla_plant.batch import BatchTrajectory, wrap_angle

DIVERGE_DEG = 90.0
"""|phi| beyond this is "diverged" (robustness.DIVERGE_DEG)."""
RUNAWAY_LIMIT_M = 1000.0
"""A run ends when |x| passes this [m] (robustness.RUNAWAY_LIMIT_M)."""
SETTLING_FRACTION = 0.02
"""Settling band as a fraction of the peak |phi| (MATLAB lsiminfo's default)."""
VERDICTS = ("stable", "tripped", "diverged")
"""Verdict codes 0, 1, 2."""


@dataclass(frozen=True)
class BatchMetrics:
    """Per-case results (arrays of shape (N,)).

    Attributes
    ----------
    verdict : ndarray of int
        Index into :data:`VERDICTS` (hardware-like, with the track limit).
    pole_diverged : ndarray of bool
        The pole fell on the unlimited track (``pole_verdict`` diverged).
    failure_time_s, tripped_at_s : ndarray
        Time of the deciding failure / of the first trip [s] (nan: none).
    settling_time_s, peak_phi_deg, peak_x_m, effort_u2, peak_u_N : ndarray
        As :data:`tsla_tools.analysis.metrics.DEFINITIONS`.
    nonfinite_command : ndarray of bool
        A non-finite command was replaced by 0 N.
    """

    verdict: IntArray
    pole_diverged: BoolArray
    failure_time_s: FloatArray
    tripped_at_s: FloatArray
    settling_time_s: FloatArray
    peak_phi_deg: FloatArray
    peak_x_m: FloatArray
    effort_u2: FloatArray
    peak_u_N: FloatArray
    nonfinite_command: BoolArray

    def verdict_names(self) -> list[str]:
        return [VERDICTS[int(v)] for v in self.verdict]

    def columns(self) -> dict[str, np.ndarray]:
        """The per-case columns of the sweep's table."""
        return {"verdict": np.array(self.verdict_names(), dtype=object),
                "pole_verdict": np.where(self.pole_diverged, "diverged", "stable").astype(object),
                "failure_time_s": self.failure_time_s, "tripped_at_s": self.tripped_at_s,
                "settling_time_s": self.settling_time_s, "peak_phi_deg": self.peak_phi_deg,
                "peak_x_m": self.peak_x_m, "effort_u2": self.effort_u2,
                "peak_u_N": self.peak_u_N, "nonfinite_command": self.nonfinite_command}


def _first(mask: np.ndarray) -> IntArray:
    """First True row per column, -1 where none; ``mask (L, N)``."""
    out: IntArray = np.where(mask.any(axis=0), mask.argmax(axis=0), -1)
    return out


def _last(mask: np.ndarray) -> IntArray:
    """Last True row per column, -1 where none."""
    rows = mask.shape[0]
    out: IntArray = np.where(mask.any(axis=0), rows - 1 - mask[::-1].argmax(axis=0), -1)
    return out


def classify(traj: BatchTrajectory, t0: float, track_limit: float,
             diverge_deg: float = DIVERGE_DEG) -> BatchMetrics:
    """Verdicts and metrics of every case (see the module docstring).

    Parameters
    ----------
    traj : BatchTrajectory
        Runs on an unlimited track (``simulate(..., track_limit=inf)``).
    t0 : float
        Metrics window start (the impulse onset) [s].
    track_limit : float
        Hardware-like track limit |x| [m] (``inf``: none).
    """
    t = traj.t
    L, N = traj.states.shape[1], traj.states.shape[2]
    x = traj.states[0]
    phi = wrap_angle(traj.states[2] - math.pi)
    rows = np.arange(L)[:, None]
    runaway_limit = (max(RUNAWAY_LIMIT_M, 10.0 * track_limit) if math.isfinite(track_limit)
                     else RUNAWAY_LIMIT_M)
    over = np.abs(x) > runaway_limit
    over[0] = False  # the plant checks its limit after a tick
    k_run = _first(over)
    length = np.where(k_run >= 0, k_run + 1, L)
    inrun = rows < length
    finite = np.isfinite(traj.states).all(axis=0)
    with np.errstate(invalid="ignore"):
        bad = ~finite | (np.abs(phi) > math.radians(diverge_deg))
        bad |= t[:, None] >= traj.first_bad[None, :] - 1e-12
    cols = np.arange(N)
    runaway = k_run >= 0
    bad[k_run[runaway], cols[runaway]] = True
    bad &= inrun
    k_div = _first(bad)
    k_trip = _first((np.abs(x) > track_limit) & inrun)
    tripped = (k_trip >= 0) & ((k_div < 0) | (k_trip < k_div))
    diverged = ~tripped & (k_div >= 0)
    verdict = np.where(tripped, 1, np.where(diverged, 2, 0)).astype(np.int64)
    end = np.where(tripped, k_trip + 1, np.where(diverged, k_div + 1, length))
    failure = np.where(tripped, t[np.maximum(k_trip, 0)],
                       np.where(diverged, t[np.maximum(k_div, 0)], math.nan))
    tripped_at = np.where(k_trip >= 0, t[np.maximum(k_trip, 0)], math.nan)

    # the command per sample: the applied one, the last sample holding the one before it
    cmd = traj.commands
    if cmd.shape[0] < 1:
        raise ValueError("classify needs runs of at least one tick")
    u = np.vstack([cmd, cmd[-1:]])
    last = end - 1
    u[last, cols] = np.where(end >= 2, cmd[np.maximum(end - 2, 0), cols], 0.0)
    window = (t[:, None] >= t0 - 1e-12) & (rows < end)
    count = window.sum(axis=0)
    ok = count >= 2

    abs_phi = np.abs(phi)
    peak_phi = np.max(np.where(window, abs_phi, -np.inf), axis=0)
    peak_x = np.max(np.where(window, np.abs(x), -np.inf), axis=0)
    peak_u = np.max(np.where(window, np.abs(u), -np.inf), axis=0)
    band = SETTLING_FRACTION * peak_phi
    outside = window & (abs_phi > band[None, :])
    i_out = _last(outside)
    i_safe = np.clip(i_out, 0, L - 2)
    e0 = abs_phi[i_safe, cols]
    e1 = abs_phi[i_safe + 1, cols]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(e0 != e1, (e0 - band) / (e0 - e1), 1.0)
    ts = t[i_safe] + frac * (t[i_safe + 1] - t[i_safe]) - t0
    ts = np.where(i_out < 0, 0.0, np.where(i_out == last, math.inf, ts))
    in_window_div = np.any(window & (abs_phi > math.radians(diverge_deg)), axis=0)
    ts = np.where(diverged | in_window_div, math.inf, ts)

    y = u ** 2
    pair = window[1:] & window[:-1]
    dt = np.diff(t)[:, None]
    effort = np.sum(np.where(pair, 0.5 * (y[1:] + y[:-1]) * dt, 0.0), axis=0)

    inf = np.full(N, math.inf)
    return BatchMetrics(
        verdict=verdict, pole_diverged=k_div >= 0, failure_time_s=failure,
        tripped_at_s=tripped_at,
        settling_time_s=np.where(ok, ts, inf),
        peak_phi_deg=np.where(ok, np.degrees(peak_phi), inf),
        peak_x_m=np.where(ok, peak_x, inf), effort_u2=np.where(ok, effort, inf),
        peak_u_N=np.where(ok, peak_u, inf),
        nonfinite_command=traj.first_bad < t[length - 1])
