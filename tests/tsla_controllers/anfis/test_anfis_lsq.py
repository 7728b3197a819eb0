"""The consequents' fast least squares (:mod:`.lsq`) and the kernel's product tree.

Every solution is checked against ``numpy.linalg.lstsq`` on a design matrix written out
here column by column (``A[s, j q + l] = wbar_sj xa_sl``), independently of
``consequent_regressor``; the normal matrix against ``A^T A`` of that design; the product
tree against ``numpy.prod`` of the gathered rows.
"""

from __future__ import annotations

import numpy as np
import pytest

from tsla_controllers.anfis import AnfisModel, genfis_grid
from tsla_controllers.anfis.kernel import ProductTree
from tsla_controllers.anfis.lsq import ConsequentSolver, rule_pair_classes

EPS = np.finfo(float).eps


def design(X: np.ndarray, wbar: np.ndarray, order: int) -> np.ndarray:
    """The consequents' design matrix, one column at a time."""
    N, n = X.shape
    cols = []
    for j in range(wbar.shape[1]):
        for l_ in range(n + 1 if order == 1 else 1):
            xl = X[:, l_] if (order == 1 and l_ < n) else np.ones(N)
            cols.append(wbar[:, j] * xl)
    return np.column_stack(cols)


def lstsq_consequents(X: np.ndarray, y: np.ndarray, wbar: np.ndarray, order: int
                      ) -> np.ndarray:
    """``numpy.linalg.lstsq`` on :func:`design`, as ``(R, n + 1)`` consequents."""
    theta = np.linalg.lstsq(design(X, wbar, order), y, rcond=None)[0]
    R, n = wbar.shape[1], X.shape[1]
    if order == 1:
        return theta.reshape(R, n + 1)
    out = np.zeros((R, n + 1))
    out[:, n] = theta
    return out


def scaled_cond(A: np.ndarray) -> float:
    return float(np.linalg.cond(A / np.linalg.norm(A, axis=0)))


def perturbed(m: AnfisModel, rng: np.random.Generator, scale: float = 0.05) -> AnfisModel:
    m = m.copy()
    m.mf_params = [p * (1 + scale * rng.standard_normal(p.shape)) for p in m.mf_params]
    m.mf_params = [np.sort(p, axis=1) if t == "trimf" else p
                   for t, p in zip(m.mf_types, m.mf_params)]
    m.__post_init__()
    return m


def odd_model(rng: np.random.Generator, X: np.ndarray, duplicate: bool = False
              ) -> AnfisModel:
    """Not a grid: a don't-care rule, rule weights (and a repeated rule: rank deficient).

    (No trimf: hat functions reproduce linear functions, ``x = sum_k c_k mu_k(x)``, so the
    first-order design of a trimf grid is rank deficient.)
    """
    base = genfis_grid(X, [3, 2, 2], ["gaussmf", "gbellmf", "gaussmf"])
    rules = base.rules.copy()
    rules[2, 1] = 0
    if duplicate:
        rules[5] = rules[4]
    return AnfisModel(base.input_names, base.input_ranges, base.mf_types, base.mf_params,
                      rules, np.zeros(base.consequents.shape),
                      rule_weights=rng.uniform(0.5, 1.5, base.n_rules))


def cases(rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray, AnfisModel]]:
    out = []
    X = rng.uniform(-1, 1, (300, 4)) + np.array([3.0, -2.0, 0.0, 10.0])  # off-centre
    y = np.sin(X[:, 0]) + X[:, 3] ** 2 + 0.01 * rng.standard_normal(300)
    out.append((X, y, perturbed(genfis_grid(X, 2), rng)))
    X3 = rng.uniform(-1, 1, (250, 3))
    y3 = np.cos(2 * X3[:, 0]) * X3[:, 1] - X3[:, 2]
    out.append((X3, y3, perturbed(genfis_grid(X3, [3, 2, 2], "gaussmf"), rng)))
    out.append((X3, y3, odd_model(rng, X3)))
    return out


@pytest.mark.parametrize("order", [1, 0])
def test_normal_matrix_is_the_gram_of_the_design(order: int) -> None:
    rng = np.random.default_rng(11)
    for X, y, m in cases(rng):
        wbar = m.forward(X).wbar
        for rules, weights in ((None, None), (m.rules, m.rule_weights)):
            solver = ConsequentSolver(X, y, m.n_rules, order, rules, weights)
            A = design(X - solver.xm, wbar, order)
            want = A.T @ A
            if rules is not None:  # the unweighted matrix (module docstring)
                q = 1 if order == 0 else X.shape[1] + 1
                iw = np.repeat(1.0 / np.asarray(weights), q)
                want = want * iw[:, None] * iw[None, :]
            got = solver.normal_matrix(np.ascontiguousarray(wbar.T))
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14 * np.abs(want).max())


@pytest.mark.parametrize("order", [1, 0])
def test_fast_solution_equals_lstsq_on_well_conditioned_designs(order: int) -> None:
    rng = np.random.default_rng(12)
    for X, y, m in cases(rng):
        wbar = m.forward(X).wbar
        A = design(X, wbar, order)
        assert scaled_cond(A) < 1e5
        want = lstsq_consequents(X, y, wbar, order)
        solver = ConsequentSolver(X, y, m.n_rules, order, m.rules, m.rule_weights)
        got = solver.solve(np.ascontiguousarray(wbar.T))
        assert solver.fallbacks == 0 and solver.refinements >= 1
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
        centred = solver.solve_centred(np.ascontiguousarray(wbar.T))
        np.testing.assert_allclose(solver.uncentre(centred), want, rtol=1e-10,
                                   atol=1e-10 * np.abs(want).max())


def collinear(rng: np.random.Generator, noise: float) -> tuple[np.ndarray, np.ndarray]:
    """Inputs with ``x2 = 2 x1 + noise``: the design's conditioning is set by ``noise``."""
    X = rng.uniform(-1, 1, (400, 3))
    X[:, 1] = 2 * X[:, 0] + noise * rng.standard_normal(400)
    return X, np.sin(X[:, 0]) + X[:, 2] ** 2 + 0.01 * rng.standard_normal(400)


def test_ill_conditioned_design_is_refined_to_the_lstsq_accuracy() -> None:
    rng = np.random.default_rng(13)
    X, y = collinear(rng, 3e-3)
    m = genfis_grid(X, 2)
    wbar = m.forward(X).wbar
    cond = scaled_cond(design(X, wbar, 1))
    assert 1e5 < cond < 1e6
    want = lstsq_consequents(X, y, wbar, 1)
    solver = ConsequentSolver(X, y, m.n_rules, 1, m.rules)
    got = solver.solve(np.ascontiguousarray(wbar.T))
    assert solver.fallbacks == 0 and solver.refinements >= 2  # the first solve was not enough
    # two backward-stable solutions differ by about cond(A) eps
    np.testing.assert_allclose(got, want, atol=10 * cond * EPS * np.abs(want).max())


@pytest.mark.parametrize("noise", [3e-4, 0.0])
def test_nearly_and_exactly_rank_deficient_designs_fall_back_to_lstsq(noise: float) -> None:
    rng = np.random.default_rng(14)
    X, y = collinear(rng, noise)
    m = genfis_grid(X, 2)
    wbar = m.forward(X).wbar
    assert scaled_cond(design(X, wbar, 1)) > 1e7
    solver = ConsequentSolver(X, y, m.n_rules, 1, m.rules)
    got = solver.solve(np.ascontiguousarray(wbar.T))
    assert solver.fallbacks == 1
    want = lstsq_consequents(X, y, wbar, 1)  # the minimum-norm solution
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())


def test_repeated_rule_falls_back() -> None:
    rng = np.random.default_rng(18)
    X = rng.uniform(-1, 1, (250, 3))
    y = np.cos(2 * X[:, 0]) * X[:, 1] - X[:, 2]
    m = odd_model(rng, X, duplicate=True)
    wbar = m.forward(X).wbar
    solver = ConsequentSolver(X, y, m.n_rules, 1, m.rules, m.rule_weights)
    got = solver.solve(np.ascontiguousarray(wbar.T))
    assert solver.fallbacks == 1
    want = lstsq_consequents(X, y, wbar, 1)
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())


def test_zero_weight_rule_falls_back() -> None:
    rng = np.random.default_rng(15)
    X = rng.uniform(-1, 1, (100, 2))
    m = genfis_grid(X, 2)
    m.rule_weights = np.array([1.0, 0.0, 1.0, 1.0])
    wbar = m.forward(X).wbar
    y = X[:, 0] * X[:, 1]
    solver = ConsequentSolver(X, y, m.n_rules, 1, m.rules, m.rule_weights)
    got = solver.solve(np.ascontiguousarray(wbar.T))
    assert solver.fallbacks == 1
    np.testing.assert_allclose(got, lstsq_consequents(X, y, wbar, 1), atol=1e-12)


def test_rule_pair_classes_share_one_product() -> None:
    rng = np.random.default_rng(16)
    X = rng.uniform(-1, 1, (50, 4))
    m = perturbed(genfis_grid(X, 2), rng)
    cls, jrep, krep, scale = rule_pair_classes(m.n_rules, m.rules)
    assert jrep.size == 3 ** 4 and scale is None  # (m (m + 1) / 2)^n distinct products
    assert np.array_equal(cls, cls.T)
    wbar = m.forward(X).wbar
    for j in range(m.n_rules):
        for k in range(m.n_rules):
            c = cls[j, k]
            np.testing.assert_allclose(wbar[:, j] * wbar[:, k], wbar[:, jrep[c]] * wbar[:, krep[c]],
                                       rtol=1e-14)
    # without the rules every unordered pair is its own class
    assert rule_pair_classes(m.n_rules)[1].size == m.n_rules * (m.n_rules + 1) // 2


def test_product_tree_equals_the_direct_products() -> None:
    rng = np.random.default_rng(17)
    F = rng.uniform(0.1, 1.0, (8, 30))
    F[0] = 1.0
    grid = np.array([[1 + a, 3 + b, 5 + c] for a in range(2) for b in range(2)
                     for c in range(3)]).T  # full product of rows 1-2, 3-4, 5-7 in order
    tree = ProductTree(grid, [(1, 2), (3, 2), (5, 3)], F.shape[1])
    assert all(level[0] for level in tree.levels) and tree.leaf is None  # broadcast path
    other = grid[:, rng.permutation(grid.shape[1])][:, :9].copy()
    other[1, 2] = 0  # a "don't care" (row of ones)
    other[:, 5] = other[:, 4]  # a repeated product
    for idx in (grid, other):
        t = ProductTree(idx, [(1, 2), (3, 2), (5, 3)], F.shape[1])
        got = t.evaluate(F, np.empty((idx.shape[1], F.shape[1])))
        np.testing.assert_allclose(got, np.prod(F[idx], axis=0), rtol=1e-15)
    single = ProductTree(np.array([[1, 2]]), [(1, 2)], F.shape[1])
    np.testing.assert_array_equal(single.evaluate(F, np.empty((2, 30))), F[1:3])
