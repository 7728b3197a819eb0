"""The fast training path against the readable references it replaces.

- :class:`Kernel` against :func:`model.forward` and the reference ``premise_gradient``
  (itself checked against finite differences in test_anfis_training.py);
- :class:`ConsequentSolver` against ``numpy.linalg.lstsq`` (``least_squares_consequents``);
- ``train_anfis`` against a plain loop written from the reference functions only;
- ``blas_threads``: one BLAS thread during training, the setting restored after it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import threadpoolctl

from tsla_controllers.anfis import AnfisModel, genfis_grid, train_anfis, update_step_size
from tsla_controllers.anfis.kernel import Kernel
from tsla_controllers.anfis.lsq import ConsequentSolver, least_squares_consequents
from tsla_controllers.anfis.model import forward
from tsla_controllers.anfis.threads import blas_threads
from tsla_controllers.anfis.training import premise_gradient


def odd_model(rng: np.random.Generator, X: np.ndarray) -> AnfisModel:
    """Mixed MF types, a don't-care rule, rule weights, perturbed parameters."""
    base = genfis_grid(X, [3, 2, 2], ["trimf", "gbellmf", "gaussmf"])
    params = [p + 0.03 * rng.normal(size=p.shape) for p in base.mf_params]
    params[0] = np.sort(params[0], axis=1)
    rules = base.rules.copy()
    rules[2, 1] = 0
    rules[5, 0] = 0
    return AnfisModel(base.input_names, base.input_ranges, base.mf_types, params, rules,
                      rng.normal(size=base.consequents.shape),
                      rule_weights=rng.uniform(0.5, 1.5, base.n_rules),
                      output_range=np.array([-1.0, 2.0]))


def models(rng: np.random.Generator, X: np.ndarray) -> list[AnfisModel]:
    out = []
    for mf in ("gbellmf", "gaussmf", "trimf"):
        m = genfis_grid(X, 3 if mf == "trimf" else 2, mf)
        m.mf_params = [p + 0.02 * rng.normal(size=p.shape) for p in m.mf_params]
        if mf == "trimf":
            m.mf_params = [np.sort(p, axis=1) for p in m.mf_params]
        m.consequents = rng.normal(size=m.consequents.shape)
        m.__post_init__()
        out.append(m)
    out.append(odd_model(rng, X))
    return out


def test_kernel_forward_and_gradient_equal_the_references() -> None:
    rng = np.random.default_rng(21)
    X0 = rng.uniform(-1, 1, (150, 3))
    y = np.sin(2 * X0[:, 0]) + X0[:, 1] * X0[:, 2]
    for m in models(rng, X0):
        X = X0.copy()
        for i, t in enumerate(m.mf_types):
            if t == "gbellmf":  # a sample exactly on a centre: t = 0 in the derivatives
                X[7, i] = m.mf_params[i][0, 2]
        n_grad = 110
        kern = Kernel(m.mf_types, m.n_mfs, m.rules, m.rule_weights, X, n_grad)
        packed = kern.pack(m.mf_params)
        params = m.mf_params
        fp = kern.forward(packed, grad=True)
        ref = forward(X, m.mf_types, params, m.rules, m.rule_weights, m.consequents)
        np.testing.assert_allclose(fp.w.T, ref.w, rtol=1e-13, atol=1e-300)
        np.testing.assert_allclose(fp.wbar.T, ref.wbar, rtol=1e-12, atol=1e-15)
        f = (m.consequents[:, :-1] @ X.T + m.consequents[:, -1:])[:, :n_grad]
        yhat = np.einsum("rn,rn->n", fp.wbar, m.consequents[:, :-1] @ X.T
                         + m.consequents[:, -1:])[:n_grad]
        np.testing.assert_allclose(yhat, ref.y[:n_grad], rtol=1e-12, atol=1e-13)
        dEdy = -2.0 * (y[:n_grad] - yhat)
        got = kern.unpack(kern.premise_gradient(fp, packed, dEdy, f, yhat))
        want = premise_gradient(X[:n_grad], y[:n_grad], m, params, m.consequents)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12 * np.abs(w).max())


def test_pack_and_unpack_round_trip() -> None:
    rng = np.random.default_rng(2)
    m = odd_model(rng, rng.uniform(-1, 1, (40, 3)))
    kern = Kernel(m.mf_types, m.n_mfs, m.rules, m.rule_weights, np.zeros((3, 3)))
    assert [b.kind for b in kern.blocks] == ["gbellmf", "gaussmf", "trimf"]
    for a, b in zip(kern.unpack(kern.pack(m.mf_params)), m.mf_params):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("order", [1, 0])
def test_solver_equals_lstsq(order: int) -> None:
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (300, 4)) + np.array([3.0, -2.0, 0.0, 10.0])  # off-centre
    m = genfis_grid(X, 2)
    wbar = m.forward(X).wbar
    y = np.sin(X[:, 0]) + X[:, 3] ** 2 + 0.01 * rng.standard_normal(300)
    solver = ConsequentSolver(X, y, m.n_rules, order)
    got = solver.solve(np.ascontiguousarray(wbar.T))
    want = least_squares_consequents(X, y, wbar, order)
    assert solver.fallbacks == 0 and solver.refinements >= 1
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    if order == 0:
        assert np.all(got[:, :-1] == 0.0)


def test_solver_falls_back_to_the_minimum_norm_lstsq_solution() -> None:
    rng = np.random.default_rng(6)
    X = rng.uniform(-1, 1, (120, 2))
    m = genfis_grid(X, 3, "trimf")
    wbar = m.forward(X).wbar
    wbar[:, 4] = 0.0  # a rule that never fires: its consequents are undetermined
    s = wbar.sum(axis=1, keepdims=True)
    wbar = np.divide(wbar, s, out=np.zeros_like(wbar), where=s > 0)
    y = X[:, 0] - X[:, 1] ** 2
    solver = ConsequentSolver(X, y, m.n_rules, 1)
    got = solver.solve(np.ascontiguousarray(wbar.T))
    assert solver.fallbacks == 1
    np.testing.assert_array_equal(got, least_squares_consequents(X, y, wbar, 1))
    np.testing.assert_allclose(got[4], 0.0, atol=1e-12)  # minimum norm: the silent rule


def reference_train(X: np.ndarray, y: np.ndarray, Xc: np.ndarray, yc: np.ndarray,
                    epochs: int, method: str = "hybrid", order: int = 1, ss: float = 0.01,
                    **grid: object) -> tuple[list[float], list[float], AnfisModel]:
    """The hybrid / backprop loop from the reference functions only (module docstring
    of training.py), returning the curves and the minimum-checking-error model."""
    m = genfis_grid(X, y=y, order=order, **grid)  # type: ignore[arg-type]
    params, cons = [p.copy() for p in m.mf_params], m.consequents.copy()
    dead_out = float(np.mean(m.output_range))  # type: ignore[arg-type]
    tr: list[float] = []
    ck: list[float] = []
    best = (math.inf, m)
    ld = li = 0
    for epoch in range(1, epochs + 1):
        fw = forward(X, m.mf_types, params, m.rules, m.rule_weights, cons, dead_out)
        if method == "hybrid":
            cons = least_squares_consequents(X, y, fw.wbar, order)
            fw = forward(X, m.mf_types, params, m.rules, m.rule_weights, cons, dead_out)
        tr.append(math.sqrt(float(np.mean((y - fw.y) ** 2))))
        fc = forward(Xc, m.mf_types, params, m.rules, m.rule_weights, cons, dead_out)
        ck.append(math.sqrt(float(np.mean((yc - fc.y) ** 2))))
        if ck[-1] < best[0]:
            snap = m.copy()
            snap.mf_params, snap.consequents = [p.copy() for p in params], cons.copy()
            snap.__post_init__()
            best = (ck[-1], snap)
        if epoch == epochs:
            break
        g = premise_gradient(X, y, m, params, cons, fw)
        flat = [v.ravel() for v in g]
        if method == "backprop":
            e = np.where(fw.dead, 0.0, -2.0 * (y - fw.y))
            gc = (fw.wbar * e[:, None]).T @ np.hstack([X, np.ones((len(y), 1))])
            if order == 0:
                gc[:, :-1] = 0.0
            flat.append(gc.ravel())
        norm = math.sqrt(sum(float(v @ v) for v in flat))
        for p, gi in zip(params, g):
            p -= ss * gi / norm
        if method == "backprop":
            cons = cons - ss * gc / norm
        for t, p in zip(m.mf_types, params):
            if t == "trimf":
                p.sort(axis=1)
        ss, ld, li, _ = update_step_size(tr, ss, ld, li)
    return tr, ck, best[1]


@pytest.mark.parametrize("case", [
    {"n_mfs": 2, "mf": "gbellmf"},
    {"n_mfs": [3, 2, 2], "mf": ["trimf", "gbellmf", "gaussmf"]},
    {"n_mfs": 2, "mf": "gaussmf", "method": "backprop", "ss": 0.05},
    {"n_mfs": 2, "mf": "gbellmf", "order": 0},
])
def test_training_equals_a_loop_of_the_reference_functions(case: dict[str, object]) -> None:
    rng = np.random.default_rng(9)
    X = rng.uniform(-1, 1, (160, 3))
    y = np.sin(2 * X[:, 0]) * np.cos(X[:, 1]) + 0.5 * X[:, 2] + 0.05 * rng.standard_normal(160)
    Xc = rng.uniform(-1, 1, (60, 3))
    yc = np.sin(2 * Xc[:, 0]) * np.cos(Xc[:, 1]) + 0.5 * Xc[:, 2]
    kw = dict(case)
    method, order, ss = str(kw.pop("method", "hybrid")), int(kw.pop("order", 1)), \
        float(kw.pop("ss", 0.01))  # type: ignore[arg-type]
    tr, ck, model = reference_train(X, y, Xc, yc, 25, method, order, ss, **kw)
    res = train_anfis(X, y, epochs=25, check=(Xc, yc), method=method, order=order,
                      step_size=ss, **kw)  # type: ignore[arg-type]
    np.testing.assert_allclose(res.train_rmse, tr, rtol=1e-9)
    np.testing.assert_allclose(res.check_rmse, ck, rtol=1e-9)
    assert res.best_epoch == int(np.argmin(ck)) + 1
    for a, b in zip(res.model.mf_params, model.mf_params):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.model.evaluate(Xc), model.evaluate(Xc), atol=1e-9)


def blas_thread_counts() -> list[int]:
    return [int(i["num_threads"]) for i in threadpoolctl.threadpool_info()
            if i["user_api"] == "blas"]


def test_training_pins_blas_to_one_thread_and_restores_it() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (80, 2))
    y = X[:, 0] * X[:, 1]
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        before = blas_thread_counts()
        seen: list[list[int]] = []
        train_anfis(X, y, epochs=2, callback=lambda *a: seen.append(blas_thread_counts()))
        assert seen and all(c == [1] * len(c) for c in seen)
        assert blas_thread_counts() == before
        seen.clear()
        train_anfis(X, y, epochs=2, blas_threads=None,
                    callback=lambda *a: seen.append(blas_thread_counts()))
        assert seen == [before, before]


def test_blas_threads_refuses_bad_limits() -> None:
    with pytest.raises(ValueError, match="limit 0"):
        with blas_threads(0):
            pass
    with blas_threads(None):
        pass


def test_gradient_where_the_bell_overflows_matches_finite_differences() -> None:
    """``u = |t|^(2b)`` overflows to inf (``mu = 0``): the reference's ``mu^2 u`` is NaN
    there, the kernel's ``u / (1 + u) = 1`` is not; checked by central differences."""
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (120, 2))
    y = np.sin(2 * X[:, 0]) + X[:, 1]
    m = genfis_grid(X, 2, "gbellmf", y)
    m.mf_params[0][0] = [0.1, 200.0, -1.0]  # |t| up to 20: t^400 overflows for |t| > 5.9
    m.consequents = rng.normal(size=m.consequents.shape)
    m.__post_init__()
    kern = Kernel(m.mf_types, m.n_mfs, m.rules, m.rule_weights, X, X.shape[0])
    packed = kern.pack(m.mf_params)
    fp = kern.forward(packed)
    assert np.count_nonzero(fp.mu[1] == 0.0) > 10
    f = m.consequents[:, :-1] @ X.T + m.consequents[:, -1:]
    yhat = np.einsum("rn,rn->n", fp.wbar, f)
    got = kern.unpack(kern.premise_gradient(fp, packed, -2.0 * (y - yhat), f, yhat))

    def E(params: list[np.ndarray]) -> float:
        with np.errstate(over="ignore"):
            fw = forward(X, m.mf_types, params, m.rules, None, m.consequents)
        return float(np.sum((y - fw.y) ** 2))

    for i, g in enumerate(got):
        assert np.all(np.isfinite(g))
        fd = np.zeros_like(g)
        for a in range(g.shape[0]):
            for b in range(g.shape[1]):
                h = 1e-6 * max(1.0, abs(m.mf_params[i][a, b]))
                plus = [p.copy() for p in m.mf_params]
                minus = [p.copy() for p in m.mf_params]
                plus[i][a, b] += h
                minus[i][a, b] -= h
                fd[a, b] = (E(plus) - E(minus)) / (2 * h)
        np.testing.assert_allclose(g, fd, atol=1e-6 * np.abs(fd).max())
