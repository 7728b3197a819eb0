"""PI/PID against hand-derived discrete responses and the errata's stability analysis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.errors import GainError
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController, PiRouth, pi_routh
from tsla_plant import integrate

TS = 0.005


def dev(phi: float) -> np.ndarray:
    return np.array([0.0, 0.0, phi, 0.0])


def test_discrete_pid_by_hand() -> None:
    """Forward-Euler integrator, backward-Euler filtered derivative, e = -phi."""
    kp, ki, kd, n = 2.0, 3.0, 0.5, 50.0
    c = PidController(kp, ki, kd, n, sample_time=TS)
    phis = [0.0, 0.1, 0.1, 0.3, -0.2]
    integ, d, e_prev = 0.0, 0.0, None
    for k, phi in enumerate(phis):
        e = -phi
        ep = e if e_prev is None else e_prev
        d = (d + kd * n * (e - ep)) / (1 + n * TS)
        expected = kp * e + integ + d
        assert c.compute(k * TS, dev(phi)) == pytest.approx(expected, abs=1e-12)
        integ += ki * e * TS
        e_prev = e


def test_tracking_makes_the_next_output_the_applied_force() -> None:
    c = PidController(**PAPER_PID)
    for k in range(10):
        c.compute(k * TS, dev(0.01 * k))
    c.track(4.2)
    assert c.compute(10 * TS, dev(0.1)) == pytest.approx(4.2, abs=1e-12)


def test_anti_windup_clamps_the_integrator() -> None:
    c = PidController(1.0, 10.0, 0.0, 100.0, output_limit=1.0)
    for k in range(1000):
        u = c.compute(k * TS, dev(-5.0))  # e = +5: saturates high
    assert u == 1.0
    assert c.integral < 1.0 + 1e-9  # did not wind up to ki * e * t = 250
    # coming out of saturation is immediate
    assert c.compute(1000 * TS, dev(0.5)) < 0


def test_invalid_gains_are_refused() -> None:
    with pytest.raises(GainError, match="n="):
        PidController(n=0.0)
    with pytest.raises(GainError, match="kp="):
        PidController(kp=math.nan)


def test_paper_pi_is_unstable_as_the_errata_say() -> None:
    kp, ki = PAPER_PI["kp"], PAPER_PI["ki"]
    poly = [1, 0.18182, 4.54545 * kp - 31.18182, 4.54545 * ki - 4.45455]
    assert max(np.roots(poly).real) > 0  # Routh/roots by hand: not Hurwitz
    tr = integrate(6.0, initial_state=[0, 0, math.pi + 0.05, 0],
                   controller=PidController(**PAPER_PI, name="pi"))
    assert np.max(np.abs(tr.deviation[-200:, 2])) > 0.5


def test_paper_pid_holds_the_pole_but_the_cart_drifts_without_bound() -> None:
    tr = integrate(40.0, initial_state=[0, 0, math.pi + 0.1, 0], controller=PidController())
    d = tr.deviation
    assert np.max(np.abs(d[-2000:, 2])) < 1e-4  # upright
    # steady drift: the integrator supplies b * xdot, so xdot -> a constant != 0
    xdot_late = d[-2000:, 1]
    assert np.ptp(xdot_late) < 1e-5 and abs(xdot_late[-1]) > 1e-3
    assert abs(d[-1, 0]) > abs(d[-2000, 0])  # |x| still growing


def test_pi_routh_against_the_errata_numbers() -> None:
    """The errata's polynomial s^3 + 0.1818 s^2 + (4.545 Kp - 31.18) s + (4.545 Ki - 4.455)."""
    r = pi_routh()
    kp, ki = PAPER_PI["kp"], PAPER_PI["ki"]
    assert (r.kp, r.ki) == (kp, ki) == (27.234, 85.597)
    assert (r.c, r.a2, r.a1, r.a0) == pytest.approx((4.545, 0.1818, -31.18, -4.455), rel=1e-3)
    # Routh on the errata's rounded coefficients: Ki < (0.1818 (4.545 Kp - 31.18) + 4.455) / 4.545
    ki_max = (0.1818 * (4.545 * kp - 31.18) + 4.455) / 4.545
    assert r.ki_max == pytest.approx(ki_max, rel=2e-3)
    assert 4.0 < r.ki_max < 5.0  # "Ki < about 4.5 at Kp = 27.234"
    poles = np.roots([1.0, 0.1818, 4.545 * kp - 31.18, 4.545 * ki - 4.455])
    assert r.max_real_pole == pytest.approx(1.736, abs=2e-3)
    assert r.max_real_pole == pytest.approx(float(np.max(poles.real)), rel=1e-3)
    assert r.stable is False
    # a Ki just below the bound is stable, just above it is not (Routh's boundary)
    assert pi_routh(kp, 0.99 * r.ki_max).stable and pi_routh(kp, 0.99 * r.ki_max).max_real_pole < 0
    assert not pi_routh(kp, 1.01 * r.ki_max).stable
    assert PiRouth.from_dict(r.to_dict()) == r
