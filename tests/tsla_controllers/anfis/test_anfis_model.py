"""The Sugeno model: genfis1 grid partition, rule order, evaluation, fast path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.anfis import AnfisModel, TrainingDataError, genfis_grid, grid_rules


def test_grid_rules_follow_matlab_order_last_input_fastest() -> None:
    np.testing.assert_array_equal(grid_rules([2, 2]), [[1, 1], [1, 2], [2, 1], [2, 2]])
    r = grid_rules([2, 3, 2])
    assert r.shape == (12, 3)
    np.testing.assert_array_equal(r[:4], [[1, 1, 1], [1, 1, 2], [1, 2, 1], [1, 2, 2]])
    np.testing.assert_array_equal(r[-1], [2, 3, 2])


def test_genfis_grid_paper_structure() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (50, 4))
    X[0] = [-1, -2, -3, -4]
    X[1] = [1, 2, 3, 4]
    m = genfis_grid(X, 2, "gbellmf", y=np.linspace(-5, 7, 50))
    assert m.n_inputs == 4 and m.n_rules == 16 and m.n_mfs == [2, 2, 2, 2]
    for i, half in enumerate([1, 2, 3, 4]):
        # range [-half, half]: a = 2 half / 2 = half, b = 2, c = -half, half
        np.testing.assert_allclose(m.mf_params[i], [[half, 2, -half], [half, 2, half]])
        np.testing.assert_allclose(m.input_ranges[i], [-half, half])
    assert np.all(m.consequents == 0.0) and m.consequents.shape == (16, 5)
    assert m.output_range is not None
    np.testing.assert_allclose(m.output_range, [-5.0, 7.0])


def test_evaluate_matches_a_hand_computation() -> None:
    # 2 inputs, 2 gaussmf each, 4 rules, linear consequents
    params = [np.array([[1.0, 0.0], [1.0, 1.0]]), np.array([[2.0, -1.0], [0.5, 1.0]])]
    cons = np.array([[1.0, 2.0, 3.0], [0.0, -1.0, 0.5], [2.0, 0.0, -1.0], [0.3, 0.3, 0.3]])
    m = AnfisModel(["u", "v"], np.array([[0.0, 1.0], [-1.0, 1.0]]), ["gaussmf", "gaussmf"],
                   params, grid_rules([2, 2]), cons)
    x = (0.4, 0.2)
    mu1 = [math.exp(-(0.4 - 0.0) ** 2 / 2), math.exp(-(0.4 - 1.0) ** 2 / 2)]
    mu2 = [math.exp(-(0.2 + 1.0) ** 2 / 8), math.exp(-(0.2 - 1.0) ** 2 / 0.5)]
    w = [mu1[0] * mu2[0], mu1[0] * mu2[1], mu1[1] * mu2[0], mu1[1] * mu2[1]]
    f = [c[0] * x[0] + c[1] * x[1] + c[2] for c in cons]
    want = sum(wi * fi for wi, fi in zip(w, f)) / sum(w)
    assert m.evaluate([x])[0] == pytest.approx(want, rel=1e-14)
    assert m.evaluate_one(x) == pytest.approx(want, rel=1e-14)


@pytest.mark.parametrize("mf", ["gbellmf", "gaussmf", "trimf"])
def test_fast_path_equals_vectorised_path(mf: str) -> None:
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (200, 4))
    m = genfis_grid(X, 3 if mf == "trimf" else 2, mf)
    m.consequents = rng.normal(size=m.consequents.shape)
    m.__post_init__()
    y = m.evaluate(X)
    fast = np.array([m.evaluate_one(x) for x in X])
    np.testing.assert_allclose(fast, y, rtol=1e-12, atol=1e-12)


def test_no_rule_firing_gives_middle_of_output_range() -> None:
    m = AnfisModel(["u"], np.array([[0.0, 1.0]]), ["trimf"], [np.array([[0.0, 0.5, 1.0]])],
                   np.array([[1]]), np.array([[1.0, 0.0]]), output_range=np.array([-2.0, 6.0]))
    assert m.evaluate([[5.0]])[0] == 2.0
    assert m.evaluate_one([5.0]) == 2.0


def test_wrong_input_sizes_are_refused() -> None:
    m = genfis_grid(np.random.default_rng(0).uniform(size=(10, 4)), 2)
    with pytest.raises(TrainingDataError, match=r"shape \(N, 4\)"):
        m.evaluate(np.zeros((3, 2)))
    with pytest.raises(TrainingDataError, match="needs 4 inputs"):
        m.evaluate_one([0.0, 1.0])
    with pytest.raises(TrainingDataError, match="constant"):
        genfis_grid(np.ones((5, 2)), 2)
