"""The linear model against the paper's printed matrices (with the errata)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from tsla_plant import PendulumParams, linear_model, linearise_numeric, transfer_functions

# errata.md, "Consistent linear model"
A_ERRATA = np.array([[0, 1, 0, 0],
                     [0, -0.18182, 2.67273, 0],
                     [0, 0, 0, 1],
                     [0, -0.45455, 31.18182, 0]])
B_ERRATA = np.array([[0], [1.81818], [0], [4.54545]])
# paper eq. 53
CTRB_PAPER = np.array([[0, 1.8182, -0.3306, 12.2089],
                       [1.8182, -0.3306, 12.2089, -4.4287],
                       [0, 4.5455, -0.8264, 141.8858],
                       [4.5455, -0.8264, 141.8858, -31.3196]])
POLES_PAPER = [5.5651, 0.0, -0.1428, -5.6041]


def exact_matrices() -> tuple[np.ndarray, np.ndarray]:
    """A and B by hand from the CTMS formulas with M=.5, m=.2, b=.1, l=.3, I=.006, g=9.8."""
    p = 0.7 * (0.006 + 0.2 * 0.09) - (0.2 * 0.3) ** 2  # = 0.0132
    A = np.array([[0, 1, 0, 0],
                  [0, -0.024 * 0.1 / p, 0.04 * 9.8 * 0.09 / p, 0],
                  [0, 0, 0, 1],
                  [0, -0.06 * 0.1 / p, 0.06 * 9.8 * 0.7 / p, 0]])
    B = np.array([[0], [0.024 / p], [0], [0.06 / p]])
    return A, B


@pytest.mark.parametrize("build", [linear_model, linearise_numeric])
def test_linearisation_equals_errata(build) -> None:
    lm = build(PendulumParams())
    A, B = exact_matrices()
    np.testing.assert_allclose(lm.A, A, atol=1e-6)
    np.testing.assert_allclose(lm.B, B, atol=1e-6)
    # and the errata's 5-digit printout
    np.testing.assert_allclose(lm.A, A_ERRATA, atol=6e-6)
    np.testing.assert_allclose(lm.B, B_ERRATA, atol=6e-6)


def test_paper_table1_inertia_does_not_reproduce_a43() -> None:
    """The errata's evidence: J = 0.06 gives A43 = 8.07, not 31.18."""
    lm = linear_model(PendulumParams(pole_inertia=0.06))
    assert lm.A[3, 2] == pytest.approx(8.07, abs=0.01)


def test_poles() -> None:
    poles = linear_model().poles().real
    np.testing.assert_allclose(sorted(poles), sorted(POLES_PAPER), atol=1e-4)


def test_controllability_matrix_equals_eq53() -> None:
    lm = linear_model()
    np.testing.assert_allclose(lm.controllability(), CTRB_PAPER, atol=1e-4)
    assert lm.controllability_rank() == 4
    np.testing.assert_allclose(lm.controllability(), control.ctrb(lm.A, lm.B), atol=1e-12)


def test_transfer_functions_match_eq72_73_after_normalisation() -> None:
    tfs = transfer_functions()
    x, th = tfs["x"].normalised(), tfs["theta"].normalised()
    # eq. 73: (1.045e-05 s) / (2.3e-06 s^3 + 4.182e-07 s^2 - 7.172e-05 s - 1.025e-05)
    lead = 2.3e-06
    np.testing.assert_allclose(th.num, np.array([1.045e-05, 0]) / lead, rtol=2e-3)
    np.testing.assert_allclose(th.den, np.array([2.3e-06, 4.182e-07, -7.172e-05, -1.025e-05])
                               / lead, rtol=3e-3)
    # eq. 72: denominator and the s^2 numerator term match ...
    np.testing.assert_allclose(x.den, np.array([2.3e-06, 4.182e-07, -7.172e-05, -1.025e-05, 0])
                               / lead, rtol=3e-3)
    assert x.num[0] == pytest.approx(4.182e-06 / lead, rel=2e-3)
    # ... but the printed constant 1.25e-04 is a misprint of 1.025e-04 (= m g l / q scaled):
    assert x.num[2] == pytest.approx(-1.025e-04 / lead, rel=3e-3)
    assert x.num[2] != pytest.approx(-1.25e-04 / lead, rel=0.1)


def test_transfer_functions_agree_with_state_space() -> None:
    lm = linear_model()
    sys_x = control.ss2tf(lm.A, lm.B, lm.C[0:1], lm.D[0:1])
    tf = transfer_functions()["x"].normalised()
    s = 0.7 + 1.3j
    ours = np.polyval(tf.num, s) / np.polyval(tf.den, s)
    assert complex(sys_x(s)) == pytest.approx(ours, rel=1e-9)


def test_lqr_gain_equals_errata() -> None:
    lm = linear_model()
    K, _, _ = control.lqr(lm.A, lm.B, np.diag([1200, 0, 100, 0]), 1)
    np.testing.assert_allclose(np.asarray(K).ravel(), [-34.641, -20.726, 67.034, 13.088],
                               atol=1e-3)
