"""The LQR gain against python-control's ``lqr`` (the reference) and the errata's K."""

from __future__ import annotations

import control
import numpy as np
import pytest

from tsla_controllers.errors import GainError
from tsla_controllers.lqr import PAPER_Q, PAPER_R, lqr_gain, weight_matrix
from tsla_plant import PendulumParams, linear_model


def _reference(params: PendulumParams | None, Q: list[float], R: float) -> np.ndarray:
    lm = linear_model(params)
    K, _, _ = control.lqr(lm.A, lm.B, weight_matrix(Q), np.array([[float(R)]]))
    return np.asarray(K, dtype=float).ravel()


def test_the_paper_gain_is_control_lqr_to_the_bit_and_the_errata_k() -> None:
    K = lqr_gain(None, PAPER_Q, PAPER_R)
    assert np.array_equal(K, _reference(None, list(PAPER_Q), PAPER_R))
    np.testing.assert_allclose(K, [-34.641, -20.726, 67.034, 13.088], atol=1e-3)  # errata


@pytest.mark.parametrize("seed", range(8))
def test_other_plants_and_weights_equal_control_lqr_to_the_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = PendulumParams(pole_mass=float(rng.uniform(0.05, 1.0)),
                            pole_length=float(rng.uniform(0.1, 0.8)),
                            cart_mass=float(rng.uniform(0.2, 2.0)))
    Q = [float(q) for q in rng.uniform(0.0, 2000.0, 4)]
    R = float(rng.uniform(0.01, 10.0))
    assert np.array_equal(lqr_gain(params, Q, R), _reference(params, Q, R))


def test_a_full_q_matrix_equals_control_lqr() -> None:
    q = np.diag([10.0, 1.0, 50.0, 2.0])
    q[0, 2] = q[2, 0] = 3.0
    Q = [float(v) for v in q.ravel()]
    assert np.array_equal(lqr_gain(None, Q, 0.5), _reference(None, Q, 0.5))


@pytest.mark.parametrize("R", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_r_is_refused_with_its_value(R: float) -> None:
    with pytest.raises(GainError, match="R"):
        lqr_gain(None, PAPER_Q, R)
