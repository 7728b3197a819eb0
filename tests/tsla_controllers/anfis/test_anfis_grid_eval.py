"""The grid-partition ANFIS evaluation in C equals the Python one and evaluate_one to
rounding, on ordinary inputs and at the edges (no rule firing, NaN, powers past the float
range), and the controller uses it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.anfis.features import TRIG, features
from tsla_controllers.anfis.grid_eval import compiled_evaluator, grid_evaluator
from tsla_controllers.anfis.model import AnfisModel, genfis_grid
from tsla_controllers.anfis_controller import AnfisController
from tsla_msgs_py.types import FloatArray


def _model(mfs: int, seed: int) -> tuple[AnfisModel, FloatArray]:
    rng = np.random.default_rng(seed)
    X = features("trig", rng.uniform(-3, 3, size=(300, 4)))
    model = genfis_grid(X, mfs, input_names=list(TRIG))
    model.consequents[:] = rng.normal(size=model.consequents.shape)
    return model, X


@pytest.mark.parametrize("mfs", [2, 3])
def test_the_c_evaluation_equals_the_python_one_and_evaluate_one(mfs: int) -> None:
    model, X = _model(mfs, mfs)
    fast, slow = compiled_evaluator(model), grid_evaluator(model, compiled=False)
    assert fast is not None and slow is not None, "make setup builds the C library"
    used = grid_evaluator(model)
    assert used is not None and used.__qualname__.startswith("compiled_evaluator")
    for x in X:
        ref = model.evaluate_one(x)
        assert fast(x) == pytest.approx(ref, rel=1e-12, abs=1e-12)
        assert fast(x) == pytest.approx(slow(x), rel=1e-12, abs=1e-12)


def test_the_c_evaluation_agrees_at_the_edges() -> None:
    model, _ = _model(2, 7)
    fast, slow = compiled_evaluator(model), grid_evaluator(model, compiled=False)
    assert fast is not None and slow is not None
    far = [1e300] * 5  # every power past the float range: no rule fires, the midpoint
    assert fast(far) == slow(far) and math.isfinite(fast(far))
    assert math.isnan(fast([math.nan] * 5)) and math.isnan(slow([math.nan] * 5))
    assert math.isnan(fast([0.0, 0.0, math.nan, 1.0, 0.0]))
    with pytest.raises(ValueError, match="needs 5 inputs"):
        fast([0.0] * 4)


def test_the_controller_of_a_trig_model_decides_with_the_c_evaluation() -> None:
    model, _ = _model(2, 3)
    ctrl = AnfisController(model)
    state = np.array([0.1, -0.2, 0.3, 0.4])
    x = features("trig", state[None, :])[0]
    assert ctrl.compute(0.0, state) == pytest.approx(model.evaluate_one(x),
                                                     rel=1e-12, abs=1e-12)
    assert ctrl._evaluate is not None
    assert ctrl._evaluate.__qualname__.startswith("compiled_evaluator")
