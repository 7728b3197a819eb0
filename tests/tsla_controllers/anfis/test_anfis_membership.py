"""Membership functions: values, parameter derivatives (finite differences), genfis1 init."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.anfis.errors import AnfisError
from tsla_controllers.anfis.membership import (
    check_params,
    evaluate_mf,
    init_params,
    mf_deriv,
)

CASES = {
    "gbellmf": np.array([[1.3, 2.0, 0.2], [0.7, 1.4, -0.5], [2.0, 3.1, 1.0]]),
    "gaussmf": np.array([[0.8, 0.1], [1.7, -1.2]]),
    "trimf": np.array([[-1.0, 0.3, 1.5], [-2.0, -1.9, 0.4]]),
}


def test_values_match_the_matlab_formulas() -> None:
    x = np.array([-1.0, 0.2, 0.9])
    a, b, c = 1.3, 2.0, 0.2
    want = [1.0 / (1.0 + abs((v - c) / a) ** (2 * b)) for v in x]
    np.testing.assert_allclose(evaluate_mf("gbellmf", x, [[a, b, c]])[:, 0], want, rtol=1e-15)
    s, c = 0.8, 0.1
    want = [math.exp(-((v - c) ** 2) / (2 * s * s)) for v in x]
    np.testing.assert_allclose(evaluate_mf("gaussmf", x, [[s, c]])[:, 0], want, rtol=1e-15)
    # trimf [-1, 0.3, 1.5]: left slope, peak, right slope, outside, shoulders
    xt = np.array([-2.0, -1.0, -0.35, 0.3, 0.9, 1.5, 3.0])
    want = [0.0, 0.0, 0.5, 1.0, 0.5, 0.0, 0.0]
    np.testing.assert_allclose(evaluate_mf("trimf", xt, [[-1.0, 0.3, 1.5]])[:, 0], want,
                               atol=1e-15)
    # a == b: left shoulder at 1
    assert evaluate_mf("trimf", np.array([0.0]), [[0.0, 0.0, 1.0]])[0, 0] == 1.0


@pytest.mark.parametrize("mf", sorted(CASES))
def test_parameter_derivatives_match_finite_differences(mf: str) -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(-2.5, 2.5, 200)
    p = CASES[mf]
    d = mf_deriv(mf, x, p)
    assert d.shape == (x.size, *p.shape)
    h = 1e-6
    for k in range(p.shape[0]):
        for j in range(p.shape[1]):
            pp, pm = p.copy(), p.copy()
            pp[k, j] += h
            pm[k, j] -= h
            fd = (evaluate_mf(mf, x, pp)[:, k] - evaluate_mf(mf, x, pm)[:, k]) / (2 * h)
            np.testing.assert_allclose(d[:, k, j], fd, atol=1e-6, rtol=1e-5,
                                       err_msg=f"{mf} MF {k} param {j}")


def test_initial_parameters_equal_genfis1_formulas() -> None:
    # range [-2, 4]: n = 2 -> a = 6/2 = 3; n = 3 -> a = 6/4 = 1.5
    np.testing.assert_allclose(init_params("gbellmf", -2.0, 4.0, 2), [[3, 2, -2], [3, 2, 4]])
    np.testing.assert_allclose(init_params("gbellmf", -2.0, 4.0, 3),
                               [[1.5, 2, -2], [1.5, 2, 1], [1.5, 2, 4]])
    sigma = 1.5 / math.sqrt(2 * math.log(2))  # = 1.27398...
    np.testing.assert_allclose(init_params("gaussmf", -2.0, 4.0, 3),
                               [[sigma, -2], [sigma, 1], [sigma, 4]])
    np.testing.assert_allclose(init_params("trimf", -2.0, 4.0, 3),
                               [[-5, -2, 1], [-2, 1, 4], [1, 4, 7]])
    # neighbouring gbellmf cross at 0.5 half-way (the genfis1 design)
    p = init_params("gbellmf", -2.0, 4.0, 2)
    np.testing.assert_allclose(evaluate_mf("gbellmf", np.array([1.0]), p), [[0.5, 0.5]])


def test_invalid_types_and_parameters_are_refused() -> None:
    with pytest.raises(AnfisError, match="'sigmf' is not supported"):
        evaluate_mf("sigmf", np.zeros(1), np.zeros((1, 2)))
    with pytest.raises(AnfisError, match="needs 3 parameters, got 2"):
        check_params("gbellmf", [1.0, 2.0], "input 1 MF 1")
    with pytest.raises(AnfisError, match="a <= b <= c"):
        check_params("trimf", [1.0, 0.0, 2.0])
    with pytest.raises(AnfisError, match="n_mfs=1"):
        init_params("gbellmf", 0.0, 1.0, 1)
