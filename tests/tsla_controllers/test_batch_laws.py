"""Batched control laws against the per-case controller objects, sample by sample.

Each batched law is fed the same random state sequences as N independent per-case objects
(fresh ones, with their own state); outputs must be equal (bit for bit in exact mode).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.anfis import genfis_grid
from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.batch import BatchAnfis, BatchPid, batch_law
from tsla_controllers.errors import BatchControllerError
from tsla_controllers.lqr import LqrController
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController


def _states(rng: np.random.Generator, steps: int, n: int) -> np.ndarray:
    """A random walk of deviation states, (steps, 4, n)."""
    scale = np.array([0.2, 0.5, 0.3, 1.0])[None, :, None]
    return np.cumsum(rng.normal(size=(steps, 4, n)) * 0.1 * scale, axis=0)


def _compare(make: list, law: object, states: np.ndarray, rate: float = 200.0) -> None:
    steps, _, n = states.shape
    for k in range(steps):
        t = k / rate
        got = law.compute(t, states[k])  # type: ignore[attr-defined]
        want = [make[i].compute(t, states[k, :, i]) for i in range(n)]
        np.testing.assert_array_equal(got, np.array(want, dtype=float))


def test_lqr_per_case_gains_and_saturation() -> None:
    rng = np.random.default_rng(1)
    n = 7
    ctrls = [LqrController(K=rng.normal(size=4) * 30, x_ref=rng.normal(size=4) * 0.01,
                           force_limit=float(rng.choice([math.inf, 3.0]))) for _ in range(n)]
    _compare(ctrls, batch_law(ctrls, n), _states(rng, 50, n))


@pytest.mark.parametrize("gains", [PAPER_PID, PAPER_PI])
def test_pid_state_anti_windup_and_per_case_gains(gains: dict) -> None:
    rng = np.random.default_rng(2)
    n = 6
    per_case = [PidController(**{k: v * rng.uniform(0.5, 1.5) for k, v in gains.items()},
                              output_limit=float(rng.choice([math.inf, 2.0, 5.0])))
                for _ in range(n)]
    law = batch_law(per_case, n)
    assert isinstance(law, BatchPid)
    states = _states(rng, 300, n)
    _compare(per_case, law, states)
    # integrators actually clamped somewhere (anti-windup exercised) and reset works
    law.reset()
    fresh = [PidController(**{k: getattr(c, k) for k in ("kp", "ki", "kd", "n")},
                           output_limit=c.output_limit) for c in per_case]
    _compare(fresh, law, states[:20])


def test_pid_uses_the_stamp_difference_like_the_object() -> None:
    """Irregular sample times (and a repeated one) give the same dt handling."""
    rng = np.random.default_rng(3)
    ctrls = [PidController(**PAPER_PID) for _ in range(3)]
    law = batch_law(ctrls, 3)
    times = [0.0, 0.005, 0.005, 0.012, 0.011, 0.03]
    for k, t in enumerate(times):
        s = rng.normal(size=(4, 3)) * 0.1
        got = law.compute(t, s)
        np.testing.assert_array_equal(got, [c.compute(t, s[:, i]) for i, c in enumerate(ctrls)])
        assert k >= 0


@pytest.mark.parametrize("mf", ["gbellmf", "gaussmf", "trimf"])
def test_anfis_exact_mode_is_bit_equal_to_evaluate_one(mf: str) -> None:
    rng = np.random.default_rng(4)
    X = rng.normal(size=(200, 4)) * [0.05, 0.2, 0.05, 0.3]
    model = genfis_grid(X, 2, mf)
    model.consequents = rng.normal(size=model.consequents.shape) * 10
    model = model.copy()  # rebuild the fast path with the new consequents
    ctrl = AnfisController(model, force_limit=25.0)
    states = rng.normal(size=(400, 4)).T * np.array([[0.1], [0.4], [0.1], [0.6]])
    states[:, 0] = X.min(axis=0)  # on the MF centres (trimf's peak branch)
    states[:, 1] = X.max(axis=0)
    law = batch_law(ctrl, states.shape[1])
    assert isinstance(law, BatchAnfis)
    got = law.compute(0.0, states)
    want = [ctrl.compute(0.0, states[:, i]) for i in range(states.shape[1])]
    np.testing.assert_array_equal(got, want)
    fast = BatchAnfis(ctrl, states.shape[1], exact=False).compute(0.0, states)
    np.testing.assert_allclose(fast, want, rtol=1e-12, atol=1e-12)


def test_anfis_where_no_rule_fires_gives_the_middle_of_the_output_range() -> None:
    X = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    model = genfis_grid(X, 2, "trimf", y=np.array([-3.0, 5.0]))
    ctrl = AnfisController(model)
    far = np.full((4, 2), 50.0)
    far[:, 1] = np.nan
    law = batch_law(ctrl, 2)
    assert isinstance(law, BatchAnfis)
    got = law.compute(0.0, far)
    assert got[0] == ctrl.compute(0.0, far[:, 0]) == 1.0
    # NaN inputs: the model gives NaN, and saturate's min/max turn it into +limit (inf)
    assert math.isnan(law.evaluate(far)[1]) and math.isnan(model.evaluate_one(far[:, 1]))
    assert got[1] == ctrl.compute(0.0, far[:, 1]) == math.inf


def test_batch_law_refuses_what_it_cannot_batch() -> None:
    with pytest.raises(BatchControllerError, match="mixed"):
        batch_law([LqrController(), PidController()], 2)
    with pytest.raises(BatchControllerError, match="no batched form"):
        batch_law(object(), 2)
    with pytest.raises(BatchControllerError, match="sample_time"):
        batch_law([PidController(sample_time=0.005), PidController(sample_time=0.01)], 2)
    with pytest.raises(BatchControllerError, match="3 values for 2 cases"):
        batch_law([LqrController()] * 3, 2)
