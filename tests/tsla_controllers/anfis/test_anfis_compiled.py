"""The compiled training loop (anfis/_cepoch.c via anfis/compiled.py) against the numpy loop.

The numpy loop is itself checked against a loop of the readable reference functions
(test_anfis_kernel.py, whose gbellmf cases now run compiled too) and the references against
finite differences and lstsq. Here: the same results to rounding over the compiled loop's
scope (MF types, orders, rule bases with don't-care entries, sample counts that are not a
multiple of the vector width), its first consequents against lstsq directly, and what it
hands back to the numpy loop (a row no rule fires, out-of-scope models, a missing library,
a callback that raises).
"""

from __future__ import annotations

import numpy as np
import pytest

from tsla_controllers.anfis import AnfisError, AnfisModel, compiled, genfis_grid, train_anfis
from tsla_controllers.anfis.lsq import least_squares_consequents
from tsla_controllers.anfis.model import forward


def data(rng: np.random.Generator, n: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    X = rng.uniform(-1, 1, (rows, n))
    y = np.sin(2 * X[:, 0]) + 0.5 * X[:, -1] ** 2 + 0.02 * rng.standard_normal(rows)
    return X, y


def same_training(a: object, b: object, rtol: float = 1e-7) -> None:
    """Two TrainResults equal to rounding (the sums run in another order)."""
    np.testing.assert_allclose(a.train_rmse, b.train_rmse, rtol=rtol)  # type: ignore[attr-defined]
    np.testing.assert_allclose(a.check_rmse, b.check_rmse, rtol=rtol)  # type: ignore[attr-defined]
    assert a.step_sizes == b.step_sizes  # type: ignore[attr-defined]
    assert (a.best_epoch, a.best_train_epoch, a.stop_reason) == (  # type: ignore[attr-defined]
        b.best_epoch, b.best_train_epoch, b.stop_reason)  # type: ignore[attr-defined]
    for pa, pb in zip(a.model.mf_params, b.model.mf_params):  # type: ignore[attr-defined]
        np.testing.assert_allclose(pa, pb, rtol=rtol, atol=1e-12)
    np.testing.assert_allclose(a.model.consequents, b.model.consequents,  # type: ignore
                               rtol=1e-5, atol=1e-9)


def test_the_library_is_built() -> None:
    assert compiled.available(), (
        f"{compiled.LIBRARY} is missing or does not load: `make setup` builds it (gcc)")


@pytest.mark.parametrize("case", [
    {"n": 4, "rows": 500, "n_mfs": 2, "mf": "gbellmf"},
    {"n": 3, "rows": 203, "n_mfs": [2, 3, 2], "mf": "gaussmf"},
    {"n": 3, "rows": 157, "n_mfs": 2, "mf": ["gbellmf", "gaussmf", "gbellmf"]},
    {"n": 2, "rows": 121, "n_mfs": 3, "mf": "gbellmf", "order": 0},
    {"n": 1, "rows": 41, "n_mfs": 4, "mf": "gbellmf"},
])
def test_compiled_loop_equals_the_numpy_loop(case: dict[str, object]) -> None:
    kw = dict(case)
    n, rows = int(kw.pop("n")), int(kw.pop("rows"))  # type: ignore[call-overload]
    rng = np.random.default_rng(rows)
    X, y = data(rng, n, rows)
    Xc, yc = data(rng, n, rows // 3 + 1)
    runs = {k: train_anfis(X, y, epochs=30, check=(Xc, yc), kernel=k, **kw)  # type: ignore
            for k in ("compiled", "numpy")}
    assert runs["compiled"].options["kernel"] == "compiled"
    assert runs["numpy"].options["kernel"] == "numpy"
    same_training(runs["compiled"], runs["numpy"])


def test_a_rule_base_with_dont_care_entries_and_no_checking_data() -> None:
    rng = np.random.default_rng(5)
    X, y = data(rng, 3, 90)
    base = genfis_grid(X, 2, "gbellmf", y)
    rules = base.rules.copy()
    rules[1, 2] = 0
    rules[4, 0] = 0
    start = AnfisModel(base.input_names, base.input_ranges, base.mf_types,
                       [p + 0.05 * rng.normal(size=p.shape) for p in base.mf_params], rules,
                       base.consequents, output_range=base.output_range)
    runs = {k: train_anfis(X, y, epochs=20, initial=start, kernel=k)
            for k in ("compiled", "numpy")}
    assert runs["compiled"].check_rmse == []
    same_training(runs["compiled"], runs["numpy"])


def test_first_epoch_consequents_are_the_least_squares_solution() -> None:
    rng = np.random.default_rng(3)
    X, y = data(rng, 4, 300)
    res = train_anfis(X, y, epochs=1, kernel="compiled")
    m = res.model
    fw = forward(X, m.mf_types, m.mf_params, m.rules, None, m.consequents)
    ref = least_squares_consequents(X, y, fw.wbar, 1)  # numpy.linalg.lstsq (SVD)
    np.testing.assert_allclose(m.consequents, ref, rtol=1e-8, atol=1e-10)


def test_error_goal_stops_both_loops_at_the_same_epoch() -> None:
    rng = np.random.default_rng(8)
    X, y = data(rng, 2, 150)
    full = train_anfis(X, y, epochs=15, kernel="numpy")
    goal = full.train_rmse[6] * (1 + 1e-9)
    runs = {k: train_anfis(X, y, epochs=15, error_goal=goal, kernel=k)
            for k in ("compiled", "numpy")}
    assert runs["compiled"].stop_reason == "error_goal"
    same_training(runs["compiled"], runs["numpy"])


def test_callback_sees_every_epoch_and_its_exception_stops_training() -> None:
    rng = np.random.default_rng(2)
    X, y = data(rng, 2, 80)
    seen: list[tuple[int, float, float, float]] = []
    res = train_anfis(X, y, epochs=6, check=(X[:20], y[:20]), kernel="compiled",
                      callback=lambda *a: seen.append(a))
    assert [s[0] for s in seen] == [1, 2, 3, 4, 5, 6]
    assert [s[1] for s in seen] == res.train_rmse
    assert [s[3] for s in seen] == res.step_sizes

    class StopError(Exception):
        pass

    def stop_at_three(epoch: int, *_: float) -> None:
        if epoch == 3:
            raise StopError(f"stopped at {epoch}")

    with pytest.raises(StopError, match="stopped at 3"):
        train_anfis(X, y, epochs=6, kernel="compiled", callback=stop_at_three)


def test_a_row_no_rule_fires_restarts_on_the_numpy_loop() -> None:
    rng = np.random.default_rng(4)
    X, y = data(rng, 2, 60)
    X[7] = [40.0, -40.0]  # far outside narrow gaussians: every firing strength underflows to 0
    base = genfis_grid(X[X[:, 0] < 2], 2, "gaussmf", y)
    start = AnfisModel(base.input_names, base.input_ranges, base.mf_types,
                       [np.column_stack([p[:, 0] * 0.3, p[:, 1]]) for p in base.mf_params],
                       base.rules, base.consequents, output_range=base.output_range)
    assert forward(X, start.mf_types, start.mf_params, start.rules, None,
                   start.consequents).dead[7]
    seen: list[int] = []
    auto = train_anfis(X, y, epochs=5, initial=start, callback=lambda e, *a: seen.append(e))
    ref = train_anfis(X, y, epochs=5, initial=start, kernel="numpy")
    assert auto.options["kernel"].startswith("numpy (epoch 1 needs the numpy loop")
    assert seen == [1, 2, 3, 4, 5]  # the restart reports no epoch twice
    assert auto.train_rmse == ref.train_rmse  # the numpy loop's own result


def test_out_of_scope_models_and_a_missing_library(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(6)
    X, y = data(rng, 2, 50)
    with pytest.raises(AnfisError, match=r"method='backprop'"):
        train_anfis(X, y, epochs=2, method="backprop", kernel="compiled")
    with pytest.raises(AnfisError, match=r"trimf"):
        train_anfis(X, y, epochs=2, mf="trimf", kernel="compiled")
    assert train_anfis(X, y, epochs=2, mf="trimf").options["kernel"] == "numpy"
    with pytest.raises(AnfisError, match=r"kernel='fast' is invalid"):
        train_anfis(X, y, epochs=2, kernel="fast")
    monkeypatch.setattr(compiled, "_library", lambda: None)
    assert train_anfis(X, y, epochs=2).options["kernel"] == "numpy"
    with pytest.raises(AnfisError, match=r"not built \(run `make setup`\)"):
        train_anfis(X, y, epochs=2, kernel="compiled")
