r"""Response metrics of a disturbance test (numpy only, no rclpy import).

Inputs are sampled signals: times ``t`` (N,) [s], deviation states ``X`` (N, 4) =
``[x, xdot, phi, phidot]`` (m, m/s, rad, rad/s; ``phi = theta - pi``, see
``tsla_plant.dynamics.to_deviation``) and the command ``u`` (N,) [N], plus the
disturbance onset ``t0`` and a window length ``W``. Every metric is computed on the
samples with :math:`t_0 \le t \le t_0 + W` (the whole record after ``t0`` by default).

The conventions follow MATLAB's ``lsiminfo``/``stepinfo`` where they apply: a settling
band of 2 % of the peak deviation (``lsiminfo``'s TransientTime/SettlingTime with
``SettlingTimeThreshold = 0.02`` and a final value of 0, the case of a disturbance
response), and a 10 %-90 % rise time. Because a disturbance response starts and ends at
0, "rise" is defined here on ``|phi|`` between ``t0`` and its peak; see
:data:`tsla_tools.analysis.records.DEFINITIONS`, which the report prints beside every table.

Level crossings are interpolated linearly between samples (as ``stepinfo`` does), so
times are accurate to well below one sampling step for smooth signals.

Divergence that grows without bound (the paper's "∞" for the cart position under PI/PID)
is detected by a growth test over the window and reported as ``math.inf``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from tsla_msgs_py.types import FloatArray
from tsla_tools.analysis.records import MetricOptions, ResponseMetrics, Verdict
from tsla_tools.errors import MetricsError

DEFAULT_Q = (1200.0, 0.0, 100.0, 0.0)
"""Diagonal of the default state weight Q (the paper's LQR weights, errata)."""
DEFAULT_R = 1.0
"""Default input weight R."""


def trapezoid(y: ArrayLike, t: ArrayLike) -> float:
    r"""Trapezoidal integral :math:`\sum_k \tfrac12 (y_k + y_{k+1})(t_{k+1} - t_k)`."""
    yy = np.asarray(y, dtype=float)
    tt = np.asarray(t, dtype=float)
    if yy.size < 2:
        return 0.0
    return float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)))


def _first_crossing(t: FloatArray, e: FloatArray, level: float) -> float:
    """First time ``e`` reaches ``level`` (linear interpolation); ``nan`` if never."""
    idx = np.flatnonzero(e >= level)
    if idx.size == 0:
        return math.nan
    j = int(idx[0])
    if j == 0:
        return float(t[0])
    e0, e1 = float(e[j - 1]), float(e[j])
    frac = (level - e0) / (e1 - e0) if e1 != e0 else 1.0
    return float(t[j - 1] + frac * (t[j] - t[j - 1]))


def settling_time(t: ArrayLike, y: ArrayLike, t0: float, band: float) -> float:
    r"""Settling time of ``|y|`` into ``band`` after ``t0`` (``lsiminfo`` style).

    .. math:: T_s = t^* - t_0,\quad t^* = \inf\{\tau : |y(t)| \le b\ \forall t \ge \tau\}

    with :math:`t^*` interpolated linearly between the last sample outside the band and
    the next one. Returns 0 if ``|y|`` never exceeds ``band`` and ``inf`` if the last
    sample is outside it. ``t`` and ``y`` are the window's samples (``t[0] >= t0``).
    """
    tt = np.asarray(t, dtype=float)
    e = np.abs(np.asarray(y, dtype=float))
    outside = np.flatnonzero(e > band)
    if outside.size == 0:
        return 0.0
    i = int(outside[-1])
    if i == e.size - 1:
        return math.inf
    e0, e1 = float(e[i]), float(e[i + 1])
    frac = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
    return float(tt[i] + frac * (tt[i + 1] - tt[i]) - t0)


def rise_time(t: ArrayLike, y: ArrayLike, low: float = 0.1, high: float = 0.9) -> float:
    r"""Rise time of ``|y|`` on the way up to its peak.

    .. math:: T_r = t_{high} - t_{low},\quad t_{p} = t_{\mathrm{first}}(|y| \ge p\,|y|_{max})

    searched between the first sample and the (first) peak, crossings interpolated.
    Returns 0 for an identically zero signal.
    """
    tt = np.asarray(t, dtype=float)
    e = np.abs(np.asarray(y, dtype=float))
    if e.size == 0:
        return math.nan
    ip = int(np.argmax(e))
    peak = float(e[ip])
    if peak <= 0.0:
        return 0.0
    t_lo = _first_crossing(tt[: ip + 1], e[: ip + 1], low * peak)
    t_hi = _first_crossing(tt[: ip + 1], e[: ip + 1], high * peak)
    return float(t_hi - t_lo)


def steady_state(t: ArrayLike, y: ArrayLike, ss_fraction: float = 0.1,
                 drift_factor: float = 1.5, drift_threshold: float = 0.0
                 ) -> tuple[float, bool]:
    r"""Final value and drift test of ``y`` over a window.

    With :math:`W = t_{end} - t_{start}`, :math:`L = f W` (``ss_fraction``):

    * final value :math:`y_{ss} = \overline{y}` over :math:`[t_{end} - L, t_{end}]`;
    * :math:`A_{end} = \overline{|y|}` over that segment,
      :math:`A_{mid} = \overline{|y|}` over :math:`[t_{mid} - L, t_{mid}]`,
      :math:`t_{mid} = t_{start} + W/2`;
    * drift :math:`\iff A_{end} > k\,A_{mid}` (``drift_factor``) and
      :math:`A_{end} - A_{mid} >` ``drift_threshold``.

    A ramp gives :math:`A_{end}/A_{mid} \approx (1 - f/2)/(1/2 - f/2) = 2.1` at f = 0.1;
    a constant gives 1; a decaying transient < 1.

    Returns
    -------
    (y_ss, drifting)
    """
    tt = np.asarray(t, dtype=float)
    yy = np.asarray(y, dtype=float)
    t_start, t_end = float(tt[0]), float(tt[-1])
    span = t_end - t_start
    seg = ss_fraction * span
    end = tt >= t_end - seg - 1e-12
    t_mid = t_start + 0.5 * span
    mid = (tt >= t_mid - seg - 1e-12) & (tt <= t_mid + 1e-12)
    if not mid.any():
        mid = np.zeros_like(end)
        mid[int(np.argmin(np.abs(tt - t_mid)))] = True
    y_ss = float(np.mean(yy[end]))
    a_end = float(np.mean(np.abs(yy[end])))
    a_mid = float(np.mean(np.abs(yy[mid])))
    drifting = a_end > drift_factor * a_mid and (a_end - a_mid) > drift_threshold
    return y_ss, bool(drifting)


def _time_mean(t: FloatArray, y: FloatArray) -> float:
    span = float(t[-1] - t[0])
    return trapezoid(y, t) / span if span > 0 else float(np.mean(y))


def time_to_upright(t: ArrayLike, phi: ArrayLike, band_deg: float, *,
                    tripped: bool = False) -> float:
    """``time_to_upright_s`` (:data:`~tsla_tools.analysis.records.UPRIGHT_DEFINITIONS`).

    Parameters
    ----------
    t : array_like
        Sample stamps [s]; the result counts from ``t[0]``.
    phi : array_like
        Pole deviation from upright [rad] (wrapped to (-pi, pi]).
    band_deg : float
        The upright band [deg], > 0.
    tripped : bool
        The plant's safety stop fired: inf.

    Returns
    -------
    float
        [s]: 0 if every sample is inside, inf if the last one is outside (or a value is
        non-finite, or ``tripped``).
    """
    tt = np.asarray(t, dtype=float)
    ph = np.asarray(phi, dtype=float)
    if not band_deg > 0:
        raise MetricsError(f"band_deg={band_deg!r} is invalid: the upright band must be > 0")
    if tripped or tt.size == 0 or not np.all(np.isfinite(ph)):
        return math.inf
    outside = np.flatnonzero(~(np.abs(ph) < math.radians(band_deg)))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == tt.size - 1:
        return math.inf
    return float(tt[last + 1] - tt[0])


def compute_metrics(t: ArrayLike, states: ArrayLike, u: ArrayLike, t0: float = 0.0,
                    window: float | None = None, *, tripped: bool = False,
                    settling_fraction: float = 0.02, phi_band_floor_deg: float = 0.0,
                    x_band_floor_m: float = 0.0, rise_low: float = 0.1,
                    rise_high: float = 0.9, ss_fraction: float = 0.1,
                    drift_factor: float = 1.5, drift_threshold_x_m: float = 0.05,
                    drift_threshold_phi_deg: float = 1.0, diverge_deg: float = 90.0,
                    Q: Sequence[float] | ArrayLike | None = None,
                    R: float | None = None) -> ResponseMetrics:
    r"""Every response metric of one run (the fields of ``records.DEFINITIONS``).

    Parameters
    ----------
    t : (N,) array
        Sample times [s], strictly increasing.
    states : (N, 4) array
        Deviation states ``[x, xdot, phi, phidot]`` (m, m/s, rad, rad/s).
    u : (N,) array
        Command [N].
    t0 : float
        Disturbance onset [s]; the window starts at the first sample with ``t >= t0``.
    window : float, optional
        Window length W [s] after ``t0`` (default: to the last sample).
    tripped : bool
        The plant's safety stop fired: verdict ``"tripped"``.
    settling_fraction : float
        Settling band as a fraction of the peak deviation (0.02, MATLAB's default).
    phi_band_floor_deg, x_band_floor_m : float
        Absolute floors of the bands: :math:`b = \max(f\,\mathrm{peak}, \mathrm{floor})`.
    rise_low, rise_high : float
        Rise-time levels as fractions of the peak |phi| (0.1, 0.9).
    ss_fraction : float
        Final part of the window used for steady-state values (0.1).
    drift_factor, drift_threshold_x_m, drift_threshold_phi_deg : float
        Growth test of :func:`steady_state` for x and phi.
    diverge_deg : float
        |phi| beyond this is ``"diverged"`` (90 deg).
    Q : 4 weights or (4, 4) array, optional
        State weight (default ``diag(1200, 0, 100, 0)``).
    R : float, optional
        Input weight (default 1).

    Returns
    -------
    ResponseMetrics
        One field per key of ``records.DEFINITIONS`` (floats may be ``inf``).

    Notes
    -----
    .. math::

        T_s = t^* - t_0,\ |\varphi(t)| \le b_\varphi\ \forall t \ge t^*,\quad
        b_\varphi = \max(0.02 \max_t |\varphi|, b_{floor})

        T_r = t_{90\%} - t_{10\%} \text{ on } |\varphi| \text{ before its peak}

        E_u = \int u^2\,dt,\qquad J = \int (x^T Q x + R u^2)\,dt
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    X = np.asarray(states, dtype=float)
    uu = np.asarray(u, dtype=float).reshape(-1)
    if X.ndim != 2 or X.shape[1] != 4 or X.shape[0] != tt.size:
        raise MetricsError(f"states has shape {X.shape}; ({tt.size}, 4) is needed "
                           "([x, xdot, phi, phidot] per sample)")
    if uu.size != tt.size:
        raise MetricsError(f"u has {uu.size} samples but t has {tt.size}")
    if tt.size and np.any(np.diff(tt) <= 0):
        raise MetricsError("t must be strictly increasing")
    if Q is None:
        Qm = np.diag(DEFAULT_Q)
    else:
        Qa = np.asarray(Q, dtype=float)
        Qm = np.diag(Qa) if Qa.ndim == 1 else Qa
        if Qm.shape != (4, 4):
            raise MetricsError(f"Q has shape {Qa.shape}; 4 weights or a (4, 4) matrix needed")
    Rv = DEFAULT_R if R is None else float(R)

    sel = tt >= t0 - 1e-12
    if window is not None:
        if not window > 0:
            raise MetricsError(f"window={window!r} s is invalid: it must be > 0")
        sel &= tt <= t0 + window + 1e-9
    tw, Xw, uw = tt[sel], X[sel], uu[sel]
    if tw.size < 2:
        raise MetricsError(f"only {tw.size} samples at or after t0={t0!r} s: need >= 2")

    finite = np.isfinite(Xw).all(axis=1) & np.isfinite(uw)
    nonfinite = not bool(finite.all())
    if nonfinite:
        cut = int(np.argmin(finite))
        tw, Xw, uw = tw[:cut], Xw[:cut], uw[:cut]
    n = tw.size
    inf = math.inf
    if n < 2:
        return ResponseMetrics.failed(Verdict.TRIPPED if tripped else Verdict.DIVERGED,
                                      float(t0), n)

    x, xdot, phi, phidot = Xw[:, 0], Xw[:, 1], Xw[:, 2], Xw[:, 3]
    abs_phi = np.abs(phi)
    diverged = nonfinite or bool(np.any(abs_phi > math.radians(diverge_deg)))
    verdict = Verdict.TRIPPED if tripped else (Verdict.DIVERGED if diverged else
                                               Verdict.STABLE)

    ip = int(np.argmax(abs_phi))
    peak_phi = float(abs_phi[ip])
    phi_band = max(settling_fraction * peak_phi, math.radians(phi_band_floor_deg))
    ts_phi = settling_time(tw, phi, t0, phi_band)
    tr = rise_time(tw, phi, rise_low, rise_high)

    phi_ss, phi_drift = steady_state(tw, phi, ss_fraction, drift_factor,
                                     math.radians(drift_threshold_phi_deg))
    x_ss, x_drift = steady_state(tw, x, ss_fraction, drift_factor, drift_threshold_x_m)
    ss_phi = inf if (phi_drift or diverged) else abs(math.degrees(phi_ss))
    ss_x = inf if (x_drift or diverged) else abs(x_ss)

    ex = x - x_ss
    # a tiny relative floor keeps round-off of x - x_ss from counting as "outside"
    x_band = max(settling_fraction * float(np.max(np.abs(ex))), x_band_floor_m,
                 1e-9 * float(np.max(np.abs(x))))
    ts_x = inf if (x_drift or diverged) else settling_time(tw, ex, t0, x_band)
    if diverged:
        ts_phi = inf

    quad = np.einsum("ni,ij,nj->n", Xw, Qm, Xw) + Rv * uw ** 2
    return ResponseMetrics(
        verdict=verdict,
        t0_s=float(t0),
        window_s=float(tw[-1] - t0),
        samples=float(n),
        peak_phi_deg=math.degrees(peak_phi),
        peak_phi_time_s=float(tw[ip] - t0),
        mean_abs_phi_deg=math.degrees(_time_mean(tw, abs_phi)),
        rms_phi_deg=math.degrees(math.sqrt(max(_time_mean(tw, phi ** 2), 0.0))),
        phi_band_deg=math.degrees(phi_band),
        settling_time_s=float(ts_phi),
        rise_time_s=float(tr),
        ss_error_phi_deg=float(ss_phi),
        ss_error_x_m=float(ss_x),
        x_drift=1.0 if x_drift else 0.0,
        x_band_m=float(x_band),
        settling_time_x_s=float(ts_x),
        peak_x_m=float(np.max(np.abs(x))),
        peak_xdot_mps=float(np.max(np.abs(xdot))),
        peak_phidot_degps=math.degrees(float(np.max(np.abs(phidot)))),
        peak_u_N=float(np.max(np.abs(uw))),
        effort_u2=trapezoid(uw ** 2, tw),
        cost_J=trapezoid(quad, tw),
    )


def measure(options: MetricOptions, t: ArrayLike, states: ArrayLike, u: ArrayLike,
            t0: float, *, tripped: bool = False) -> ResponseMetrics:
    """:func:`compute_metrics` with the window and parameters of ``options`` (the
    scenario's ``metrics:``, ``tsla metrics``'s options)."""
    return compute_metrics(
        t, states, u, t0, options.window, tripped=tripped,
        settling_fraction=options.settling_fraction,
        phi_band_floor_deg=options.phi_band_floor_deg, x_band_floor_m=options.x_band_floor_m,
        rise_low=options.rise_low, rise_high=options.rise_high,
        ss_fraction=options.ss_fraction, drift_factor=options.drift_factor,
        drift_threshold_x_m=options.drift_threshold_x_m,
        drift_threshold_phi_deg=options.drift_threshold_phi_deg,
        diverge_deg=options.diverge_deg,
        Q=None if options.Q is None else np.asarray(options.Q, dtype=float), R=options.R)
