"""Response metrics on hand-derived signals with closed-form or independent references."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from tsla_tools.analysis.metrics import (
    compute_metrics,
    rise_time,
    settling_time,
    steady_state,
    trapezoid,
)
from tsla_tools.analysis.records import DEFINITIONS, ResponseMetrics, Verdict
from tsla_tools.analysis.strict_json import dumps
from tsla_tools.errors import MetricsError

DT = 1e-3
A, SIGMA, OMEGA, T0 = 0.05, 0.5, 2 * math.pi, 2.0


def damped(tau: Any) -> Any:
    """phi(t0 + tau) = A e^{-sigma tau} sin(omega tau)."""
    return A * np.exp(-SIGMA * tau) * np.sin(OMEGA * tau)


def record(t_end: float = 20.0, phi=None, x=None, xdot=None, u=None):
    t = np.arange(0.0, t_end + DT / 2, DT)
    tau = np.clip(t - T0, 0.0, None)
    X = np.zeros((t.size, 4))
    X[:, 2] = damped(tau) if phi is None else phi(t)
    if x is not None:
        X[:, 0] = x(t)
    if xdot is not None:
        X[:, 1] = xdot(t)
    uu = np.zeros(t.size) if u is None else u(t)
    return t, X, uu


def test_damped_sine_peak_settling_and_rise() -> None:
    t, X, u = record()
    m = compute_metrics(t, X, u, t0=T0)
    # peak: d/dtau = 0 at tan(omega tau) = omega / sigma
    tau_p = math.atan(OMEGA / SIGMA) / OMEGA
    peak = A * math.exp(-SIGMA * tau_p) * math.sin(OMEGA * tau_p)
    assert m.peak_phi_deg == pytest.approx(math.degrees(peak), rel=1e-4)  # dt=1 ms
    assert m.peak_phi_time_s == pytest.approx(tau_p, abs=DT)
    band = 0.02 * peak
    assert m.phi_band_deg == pytest.approx(math.degrees(band), rel=1e-4)
    # envelope bound: |phi| <= A e^{-sigma tau}, so the last exit of the band happens
    # within half a period before the envelope reaches the band
    t_env = math.log(A / band) / SIGMA
    ts = float(m.settling_time_s)
    assert t_env - math.pi / OMEGA <= ts <= t_env
    # exact reference: last root of |phi(tau)| = band, found on the continuous signal
    grid = np.linspace(0.0, t_env, 200_001)
    g = np.abs(damped(grid)) - band
    last = int(np.flatnonzero(g > 0)[-1])
    ts_ref = brentq(lambda s: abs(damped(s)) - band, grid[last], grid[last + 1])
    assert ts == pytest.approx(ts_ref, abs=DT)  # linear interpolation: << one step
    # rise 10 % -> 90 % of the peak on the way up (sin is monotonic on [0, tau_p])
    t10 = brentq(lambda s: damped(s) - 0.1 * peak, 0.0, tau_p)
    t90 = brentq(lambda s: damped(s) - 0.9 * peak, 0.0, tau_p)
    assert m.rise_time_s == pytest.approx(t90 - t10, abs=DT / 2)
    assert m.verdict == "stable"
    assert m.ss_error_phi_deg == pytest.approx(0.0, abs=1e-3)
    assert m.ss_error_x_m == 0.0
    assert m.x_drift == 0.0


def test_band_floor_extends_band() -> None:
    t, X, u = record()
    m = compute_metrics(t, X, u, t0=T0, phi_band_floor_deg=0.5)
    band = math.radians(0.5)
    assert m.phi_band_deg == pytest.approx(0.5)
    assert float(m.settling_time_s) <= math.log(A / band) / SIGMA


def test_ramp_cart_drift_is_infinite_error() -> None:
    t, X, u = record(x=lambda t: 0.1 * np.clip(t - T0, 0, None))
    m = compute_metrics(t, X, u, t0=T0)
    assert m.ss_error_x_m == math.inf
    assert m.x_drift == 1.0
    assert m.settling_time_x_s == math.inf
    assert m.peak_x_m == pytest.approx(0.1 * 18.0)
    assert m.verdict == "stable"  # the pendulum itself is fine


def test_constant_offset_is_that_offset() -> None:
    t, X, u = record(x=lambda t: np.full_like(t, -0.2), phi=lambda t: np.full_like(t, 0.01))
    m = compute_metrics(t, X, u, t0=T0)
    assert m.ss_error_x_m == pytest.approx(0.2, rel=1e-12)
    assert m.x_drift == 0.0
    assert m.ss_error_phi_deg == pytest.approx(math.degrees(0.01), rel=1e-12)
    assert m.settling_time_x_s == 0.0  # never leaves the band around its final value


def test_x_settling_of_decaying_offset() -> None:
    # x = 0.3 e^{-(t-t0)} settles into 2 % of 0.3 at ln(50) s (final value 0)
    t, X, u = record(t_end=30.0, x=lambda t: 0.3 * np.exp(-np.clip(t - T0, 0, None)))
    m = compute_metrics(t, X, u, t0=T0)
    assert m.x_drift == 0.0
    assert m.settling_time_x_s == pytest.approx(math.log(50.0), abs=0.01)


def test_effort_of_sine_against_closed_form() -> None:
    # ∫_0^T (U sin ωt)² dt = U² T / 2 when T is a whole number of periods
    U, w = 3.0, 2 * math.pi * 0.5
    t, X, u = record(t_end=20.0, phi=lambda t: np.zeros_like(t), u=lambda t: U * np.sin(w * t))
    m = compute_metrics(t, X, u, t0=0.0)
    assert m.effort_u2 == pytest.approx(U ** 2 * 20.0 / 2, rel=1e-6)
    assert m.peak_u_N == pytest.approx(U, rel=1e-6)
    assert m.cost_J == pytest.approx(m.effort_u2, rel=1e-12)  # zero state


def test_quadratic_cost_of_constant_signals() -> None:
    t, X, u = record(t_end=10.0, x=lambda t: np.full_like(t, 0.1),
                     phi=lambda t: np.full_like(t, 0.02), xdot=lambda t: np.full_like(t, 5.0),
                     u=lambda t: np.full_like(t, 2.0))
    m = compute_metrics(t, X, u, t0=0.0)
    expected = (1200 * 0.1 ** 2 + 100 * 0.02 ** 2 + 2.0 ** 2) * 10.0  # xdot weight is 0
    assert m.cost_J == pytest.approx(expected, rel=1e-9)
    m2 = compute_metrics(t, X, u, t0=0.0, Q=[0, 1, 0, 0], R=0.0)
    assert m2.cost_J == pytest.approx(25.0 * 10.0, rel=1e-9)
    assert m.peak_xdot_mps == 5.0


def test_window_restricts_samples() -> None:
    t, X, u = record(u=lambda t: np.ones_like(t))
    m = compute_metrics(t, X, u, t0=T0, window=5.0)
    assert m.window_s == pytest.approx(5.0)
    assert m.effort_u2 == pytest.approx(5.0)
    assert m.samples == 5001


def test_verdicts() -> None:
    t, X, u = record(phi=lambda t: 0.3 * t)  # passes 90 deg at t ~ 5.2 s
    m = compute_metrics(t, X, u, t0=0.0)
    assert m.verdict == Verdict.DIVERGED == "diverged"
    assert m.settling_time_s == math.inf and m.ss_error_phi_deg == math.inf
    t, X, u = record()
    X[15000:, 2] = np.nan
    m = compute_metrics(t, X, u, t0=T0)
    assert m.verdict == "diverged"
    assert math.isfinite(float(m.peak_phi_deg))  # computed on the finite part
    assert compute_metrics(t, X, u, t0=T0, tripped=True).verdict == "tripped"
    t, X, u = record()
    assert compute_metrics(t, X, u, t0=T0, tripped=True).verdict == "tripped"


def test_quiet_signal() -> None:
    t, X, u = record(phi=lambda t: np.zeros_like(t))
    m = compute_metrics(t, X, u, t0=T0)
    assert m.settling_time_s == 0.0 and m.rise_time_s == 0.0
    assert m.peak_phi_deg == 0.0


def test_keys_documented_and_strict_json_round_trip() -> None:
    t, X, u = record(x=lambda t: 0.1 * t)
    m = compute_metrics(t, X, u, t0=T0)
    d = m.to_dict()
    assert list(d) == list(DEFINITIONS)
    assert all(isinstance(v, (float, str)) for v in d.values())
    text = dumps(d)
    assert '"ss_error_x_m": "inf"' in text  # strict JSON: no Infinity literal
    back = ResponseMetrics.from_dict(json.loads(text))
    assert back == m and back.ss_error_x_m == math.inf
    assert m.get("peak_x_m") == m.peak_x_m
    with pytest.raises(KeyError):
        m.get("truncated")  # a bag fact, not a response metric


def test_input_validation() -> None:
    t, X, u = record()
    with pytest.raises(MetricsError, match=r"\(3, 4\)"):
        compute_metrics(t[:3], X[:3, :3], u[:3])
    with pytest.raises(MetricsError, match="u has"):
        compute_metrics(t, X, u[:-1])
    with pytest.raises(MetricsError, match="t0=100"):
        compute_metrics(t, X, u, t0=100)


def test_helpers_directly() -> None:
    t = np.linspace(0, 1, 11)
    assert trapezoid(t, t) == pytest.approx(0.5)
    y = np.array([1.0, 0.5, 0.0, 0.0])
    assert settling_time(np.arange(4.0), y, 0.0, 0.25) == pytest.approx(1.5)
    assert settling_time(np.arange(4.0), [0, 0, 0, 1.0], 0.0, 0.25) == math.inf
    assert rise_time(np.arange(5.0), [0, 1, 2, 3, 4]) == pytest.approx(3.2)
    ss, drift = steady_state(np.linspace(0, 10, 1001), np.linspace(0, 1, 1001))
    assert drift and ss == pytest.approx(0.95, abs=0.01)
