"""Stability margins of linear loops, against margins derived by hand and against
python-control's own computation of the LQR loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_tools.analysis.margins import (
    LoopMargins,
    delay_margin,
    loop_margins,
    lqr_loop,
    pid_loop,
)
from tsla_tools.analysis.strict_json import Fields, jsonable

RATE = 200.0


def test_first_order_loop_margins_match_the_hand_derivation() -> None:
    """L(s) = k/(s + a), k = 10, a = 2 [1/s].

    |L(jω)| = k/sqrt(ω² + a²) = 1  =>  ωc = sqrt(k² − a²) = sqrt(96) = 9.7980 rad/s;
    ∠L(jωc) = −atan(ωc/a)  =>  PM = 180° − atan(sqrt(96)/2) = 101.537°;
    the phase never reaches −180°: no phase crossover, gain margin ∞ both ways;
    delay margin τ = PM [rad] / ωc = 1.77215/9.79796 = 0.180870 s = 36.174 ticks at 200 Hz;
    closed loop s + a + k = 0: the pole −12.
    """
    import control

    m = loop_margins(control.tf([10.0], [1.0, 2.0]), RATE)
    wc = math.sqrt(96.0)
    pm = 180.0 - math.degrees(math.atan(wc / 2.0))
    assert m.crossover_rad_s == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    assert m.gain_margin == math.inf and m.gain_margin_high == math.inf
    assert m.gain_margin_low == 0.0 and m.phase_crossover_rad_s is None
    assert m.delay_margin_s == pytest.approx(math.radians(pm) / wc, rel=1e-9)
    assert m.delay_margin_ticks == pytest.approx(math.radians(pm) / wc * RATE, rel=1e-9)
    assert m.closed_loop_stable and m.max_real_pole == pytest.approx(-12.0)


def test_unstable_open_loop_has_a_lower_gain_margin() -> None:
    """L(s) = k/(s − a), k = 4, a = 2: an unstable open-loop pole, as the pendulum's.

    Closed loop s − a + k = 0: stable for k > a, so the gain may drop by the factor
    a/k = 0.5 (the phase is −180° at ω = 0, |L(0)| = k/a = 2) and rise without limit.
    |L| = 1 at ωc = sqrt(k² − a²) = sqrt(12); ∠L = −180° + atan(ωc/a) => PM = atan(sqrt 3)
    = 60°; delay margin (π/3)/sqrt(12) = 0.302300 s.
    """
    import control

    m = loop_margins(control.tf([4.0], [1.0, -2.0]), RATE)
    assert m.gain_margin_low == pytest.approx(0.5, rel=1e-9)
    assert m.gain_margin_high == math.inf
    assert m.phase_margin_deg == pytest.approx(60.0, rel=1e-9)
    assert m.crossover_rad_s == pytest.approx(math.sqrt(12.0), rel=1e-9)
    assert m.delay_margin_s == pytest.approx((math.pi / 3) / math.sqrt(12.0), rel=1e-9)
    assert m.closed_loop_stable and m.max_real_pole == pytest.approx(-2.0)


def test_third_order_loop_has_an_upper_gain_margin() -> None:
    """L(s) = k/(s + 1)³, k = 4: ∠L = −3 atan ω = −180° at ω = tan 60° = sqrt 3, where
    |L| = k/(1 + 3)^(3/2) = k/8, so the gain may rise by 8/k = 2 (Routh on
    s³ + 3s² + 3s + 1 + k: stable while 9 > 1 + k, i.e. k < 8)."""
    import control

    m = loop_margins(control.tf([4.0], [1.0, 3.0, 3.0, 1.0]), RATE)
    assert m.gain_margin_high == pytest.approx(2.0, rel=1e-9)
    assert m.gain_margin == pytest.approx(2.0, rel=1e-9)
    assert m.phase_crossover_rad_s == pytest.approx(math.sqrt(3.0), rel=1e-9)
    assert m.gain_margin_low == 0.0 and m.closed_loop_stable


@pytest.mark.parametrize("fraction, stable", [(0.95, True), (1.05, False)])
def test_a_delay_just_inside_the_delay_margin_keeps_the_loop_stable(
        fraction: float, stable: bool) -> None:
    """The loop k/(s + a) with a delay of 0.95 (1.05) of its delay margin, the delay as a
    high-order Padé approximant: the closed loop stays stable (goes unstable)."""
    import control

    loop = control.tf([10.0], [1.0, 2.0])
    tau = loop_margins(loop, RATE).delay_margin_s
    assert tau is not None
    num, den = control.pade(fraction * tau, 12)
    delayed = loop * control.tf(num, den)
    poles = control.poles(control.feedback(delayed, 1))
    assert (float(np.max(poles.real)) < 0) == stable


def test_delay_margin_is_phase_margin_over_crossover() -> None:
    assert delay_margin(90.0, math.pi) == pytest.approx(0.5)


def test_lqr_loop_margins_equal_python_controls_own_on_the_pendulum() -> None:
    """The LQR loop K (sI − A)⁻¹ B with K from control.lqr (not the project's gain) and
    the margins from control.stability_margins directly; and LQR's guaranteed margins
    (Kalman's |1 + L(jω)| >= 1 for R scalar): PM >= 60°, the gain may halve."""
    import control

    from tsla_plant.linear import linear_model

    lm = linear_model()
    K, _, _ = control.lqr(lm.A, lm.B, np.diag([1200.0, 0.0, 100.0, 0.0]), 1.0)
    ref = control.ss(lm.A, lm.B, np.asarray(K), np.zeros((1, 1)))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(ref)
    m = loop_margins(lqr_loop(lm.A, lm.B, np.asarray(K).ravel()), RATE)
    assert m.gain_margin == pytest.approx(gm, rel=1e-9)
    assert m.gain_margin_low == pytest.approx(gm, rel=1e-9) and gm < 1
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    assert m.crossover_rad_s == pytest.approx(wgc, rel=1e-9)
    assert m.phase_crossover_rad_s == pytest.approx(wpc, rel=1e-9)
    assert m.delay_margin_ticks == pytest.approx(math.radians(pm) / wgc * RATE, rel=1e-9)
    assert m.phase_margin_deg >= 60.0 and m.gain_margin_low <= 0.5
    assert m.gain_margin_high == math.inf
    cl = np.linalg.eigvals(lm.A - lm.B @ np.asarray(K))
    assert m.closed_loop_stable and m.max_real_pole == pytest.approx(float(np.max(cl.real)))


def test_paper_pi_loop_is_reported_unstable_with_the_routh_pole() -> None:
    """The paper's PI on Φ/U: closed loop unstable, no delay margin, and its rightmost
    pole equal to the errata's Routh test (np.roots of the characteristic cubic)."""
    from tsla_controllers.pid import PAPER_PI, pi_routh
    from tsla_plant.linear import transfer_functions

    tf = transfer_functions()["theta"]
    m = loop_margins(pid_loop(PAPER_PI["kp"], PAPER_PI["ki"], 0.0, PAPER_PI["n"], tf.num,
                              tf.den), RATE)
    assert not m.closed_loop_stable
    assert m.delay_margin_s is None and m.delay_margin_ticks is None
    assert m.max_real_pole == pytest.approx(pi_routh().max_real_pole, rel=1e-6)


def test_paper_pid_loop_is_stable_with_its_routh_poles() -> None:
    """The paper's PID: the closed-loop poles of 1 + C P = 0, C P cancelled at s = 0,
    equal the roots of den3 (s + N) s + ml s (Kp s (s + N) + Ki (s + N) + Kd N s²)
    divided by s, computed here with np.roots."""
    from tsla_controllers.pid import PAPER_PID
    from tsla_plant.linear import transfer_functions

    tf = transfer_functions()["theta"]
    kp, ki, kd, n = (PAPER_PID[k] for k in ("kp", "ki", "kd", "n"))
    m = loop_margins(pid_loop(kp, ki, kd, n, tf.num, tf.den), RATE)
    c = float(tf.num[0])
    den = np.polymul(tf.den, [1.0, n])  # den3 (s + N)
    ctrl = np.polyadd(np.polyadd(kp * np.array([1.0, n, 0.0]), ki * np.array([0.0, 1.0, n])),
                      kd * n * np.array([1.0, 0.0, 0.0]))  # s (s + N) C(s)
    char = np.polyadd(den, c * ctrl)  # (1 + C P) den3 (s + N) s / s
    assert m.closed_loop_stable
    assert m.max_real_pole == pytest.approx(float(np.max(np.roots(char).real)), rel=1e-6)
    assert m.delay_margin_s is not None and 0 < m.delay_margin_s


def test_margins_round_trip_through_their_record() -> None:
    import control

    for loop in (control.tf([10.0], [1.0, 2.0]), control.tf([4.0], [1.0, 3.0, 3.0, 1.0])):
        m = loop_margins(loop, RATE)
        back = LoopMargins.read(Fields(jsonable(m.to_dict()), "margins"))
        assert back == m


def test_rate_must_be_positive() -> None:
    import control

    with pytest.raises(ValueError, match="rate_hz"):
        loop_margins(control.tf([1.0], [1.0, 1.0]), 0.0)
