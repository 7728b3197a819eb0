"""Hybrid / back-propagation learning against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.anfis import AnfisError, genfis_grid, train_anfis, update_step_size
from tsla_controllers.anfis.model import forward
from tsla_controllers.anfis.training import consequent_gradient, premise_gradient

K_LQR = np.array([-34.641, -20.726, 67.034, 13.088])


def lqr_like_data(n: int, seed: int = 0, noise: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform([-0.5, -1.0, -0.3, -1.5], [0.5, 1.0, 0.3, 1.5], size=(n, 4))
    return X, -X @ K_LQR + noise * rng.standard_normal(n)


def test_recovers_a_known_first_order_sugeno_system() -> None:
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (300, 3))
    truth = genfis_grid(X, 2, "gbellmf")  # same data range -> same initial premise
    truth.consequents = rng.normal(size=truth.consequents.shape)
    truth.__post_init__()
    y = truth.evaluate(X)
    res = train_anfis(X, y, epochs=5)
    assert res.train_rmse[0] < 1e-6
    assert res.best_train_rmse < 1e-6
    np.testing.assert_allclose(res.train_model.consequents, truth.consequents, atol=1e-6)
    Xn = rng.uniform(-1, 1, (100, 3))
    np.testing.assert_allclose(res.model.evaluate(Xn), truth.evaluate(Xn), atol=1e-6)


def test_recovers_a_linear_map() -> None:
    X, _ = lqr_like_data(400, noise=0.0)
    y = -X @ K_LQR + 1.5
    res = train_anfis(X, y, epochs=3)
    assert res.best_train_rmse < 1e-6
    Xn, _ = lqr_like_data(50, seed=9, noise=0.0)
    np.testing.assert_allclose(res.model.evaluate(Xn), -Xn @ K_LQR + 1.5, atol=1e-6)


@pytest.mark.parametrize("mf", ["gbellmf", "gaussmf", "trimf"])
def test_premise_gradient_matches_finite_differences(mf: str) -> None:
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (120, 3))
    y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2]
    model = genfis_grid(X, 3 if mf == "trimf" else 2, mf)
    params = [p + 0.05 * rng.normal(size=p.shape) for p in model.mf_params]
    if mf == "trimf":
        params = [np.sort(p, axis=1) for p in params]
    cons = rng.normal(size=model.consequents.shape)

    def sse(ps: list[np.ndarray]) -> float:
        fw = forward(X, model.mf_types, ps, model.rules, model.rule_weights, cons)
        return float(np.sum((y - fw.y) ** 2))

    grads = premise_gradient(X, y, model, params, cons)
    h = 1e-6
    for i, p in enumerate(params):
        for k in range(p.shape[0]):
            for j in range(p.shape[1]):
                pp = [q.copy() for q in params]
                pm = [q.copy() for q in params]
                pp[i][k, j] += h
                pm[i][k, j] -= h
                fd = (sse(pp) - sse(pm)) / (2 * h)
                assert grads[i][k, j] == pytest.approx(fd, rel=1e-4, abs=1e-6), (i, k, j)


def test_consequent_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (80, 2))
    y = X[:, 0] ** 2 - X[:, 1]
    m = genfis_grid(X, 2)
    cons = rng.normal(size=m.consequents.shape)

    def sse(c: np.ndarray) -> float:
        return float(np.sum((y - forward(X, m.mf_types, m.mf_params, m.rules, None, c).y) ** 2))

    g = consequent_gradient(X, y, forward(X, m.mf_types, m.mf_params, m.rules, None, cons), 1)
    h = 1e-6
    for idx in np.ndindex(cons.shape):
        cp, cm = cons.copy(), cons.copy()
        cp[idx] += h
        cm[idx] -= h
        assert g[idx] == pytest.approx((sse(cp) - sse(cm)) / (2 * h), rel=1e-5, abs=1e-7)


def run_rule(errors: list[float], shared: bool = True, dec: float = 0.9,
             inc: float = 1.1) -> tuple[list[float], list[str]]:
    ss, ld, li = 1.0, 0, 0
    steps, changes = [], []
    for i in range(len(errors)):
        ss, ld, li, ch = update_step_size(errors[: i + 1], ss, ld, li, decrease_rate=dec,
                                          increase_rate=inc, shared=shared)
        steps.append(ss)
        changes.append(ch)
    return steps, changes


def test_step_size_increases_after_four_decreases_not_within_four_epochs() -> None:
    steps, changes = run_rule([10.0 - i for i in range(10)])
    assert [i for i, c in enumerate(changes) if c] == [4, 8]
    assert all(c in ("", "increase") for c in changes)
    assert steps[-1] == pytest.approx(1.1 ** 2)


def test_step_size_decreases_after_two_alternations() -> None:
    steps, changes = run_rule([1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0])
    assert [i for i, c in enumerate(changes) if c] == [4, 8]
    assert {changes[4], changes[8]} == {"decrease"}
    assert steps[-1] == pytest.approx(0.81)
    # flat or mixed sequences leave the step alone
    assert set(run_rule([1.0] * 8)[1]) == {""}
    assert set(run_rule([3.0, 2.0, 2.5, 2.4, 2.6, 2.7, 2.0])[1]) == {""}


def test_step_size_shared_rule_versus_matlab_separate_counters() -> None:
    errors = [1.0, 3.0, 2.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.5]
    _, shared = run_rule(errors, shared=True)
    _, matlab = run_rule(errors, shared=False)
    assert shared[4] == matlab[4] == "decrease"
    assert shared[7] == "" and shared[8] == "increase"  # blocked until 4 epochs after
    assert matlab[7] == "increase"  # MATLAB: increases counted separately
    # a rate of exactly 1 disables that direction
    assert set(run_rule([10.0 - i for i in range(8)], inc=1.0)[1]) == {""}


def test_training_is_deterministic() -> None:
    X, y = lqr_like_data(200)
    Xc, yc = lqr_like_data(40, seed=1)
    a = train_anfis(X, y, epochs=8, check=(Xc, yc), seed=7)
    b = train_anfis(X, y, epochs=8, check=(Xc, yc), seed=7)
    assert a.train_rmse == b.train_rmse and a.check_rmse == b.check_rmse
    for pa, pb in zip(a.model.mf_params, b.model.mf_params):
        np.testing.assert_array_equal(pa, pb)
    np.testing.assert_array_equal(a.model.consequents, b.model.consequents)


def test_checking_data_selects_the_minimum_checking_error_model() -> None:
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, (60, 2))
    y = np.sin(3 * X[:, 0]) * np.cos(2 * X[:, 1]) + 0.3 * rng.standard_normal(60)
    Xc = rng.uniform(-1, 1, (40, 2))
    yc = np.sin(3 * Xc[:, 0]) * np.cos(2 * Xc[:, 1])
    calls: list[tuple[int, float, float, float]] = []
    res = train_anfis(X, y, n_mfs=3, epochs=15, step_size=0.1, check=(Xc, yc),
                      callback=lambda *a: calls.append(a))
    assert len(res.train_rmse) == len(res.check_rmse) == len(res.step_sizes) == 15
    best = int(np.argmin(res.check_rmse))
    assert res.best_epoch == best + 1
    rmse = math.sqrt(float(np.mean((res.model.evaluate(Xc) - yc) ** 2)))
    assert rmse == pytest.approx(res.check_rmse[best], rel=1e-12)
    trm = math.sqrt(float(np.mean((res.train_model.evaluate(X) - y) ** 2)))
    assert trm == pytest.approx(min(res.train_rmse), rel=1e-12)
    assert [c[0] for c in calls] == list(range(1, 16))
    assert calls[3][1:] == (res.train_rmse[3], res.check_rmse[3], res.step_sizes[3])
    assert res.train_rmse[-1] < res.train_rmse[0]  # premise learning helps


def test_error_goal_stops_training() -> None:
    X, y = lqr_like_data(100)
    res = train_anfis(X, y, epochs=50, error_goal=1.0)
    assert res.epochs_run == 1 and res.stop_reason == "error_goal"


def test_backprop_reduces_the_error() -> None:
    X, _ = lqr_like_data(150, noise=0.0)
    y = np.tanh(X[:, 2] * 3) + X[:, 0]
    res = train_anfis(X, y, epochs=30, step_size=0.05, method="backprop")
    assert res.train_rmse[0] == pytest.approx(math.sqrt(np.mean(y ** 2)))  # consequents 0
    assert res.best_train_rmse < 0.9 * res.train_rmse[0]
    zero = train_anfis(X, y, epochs=3, order=0)
    assert np.all(zero.model.consequents[:, :4] == 0.0)


def test_invalid_options_are_refused() -> None:
    X, y = lqr_like_data(20)
    with pytest.raises(AnfisError, match="method='newton'"):
        train_anfis(X, y, method="newton")
    with pytest.raises(AnfisError, match="epochs=0"):
        train_anfis(X, y, epochs=0)
    with pytest.raises(AnfisError, match="20 input rows but 19 targets"):
        train_anfis(X, y[:-1])
    with pytest.raises(AnfisError, match="NaN"):
        train_anfis(np.vstack([X, [math.nan] * 4]), np.append(y, 0.0))
    with pytest.raises(AnfisError, match="checking inputs have 3 columns"):
        train_anfis(X, y, check=(X[:, :3], y))


def test_paper_configuration_fit() -> None:
    """4 inputs, 2 gbellmf, 16 rules, 50 epochs, 500 training / 91 checking points.

    (Its training time is a benchmark figure: benchmarks/run.py, not an assertion.)"""
    X, y = lqr_like_data(591, seed=11)
    res = train_anfis(X[:500], y[:500], epochs=50, check=(X[500:], y[500:]))
    assert res.model.n_rules == 16 and len(res.train_rmse) == 50
    assert res.best_check_rmse < 0.03  # noise std 0.01, mostly linear target
