"""The robustness study reads the registry: any registered controller (a scaffolded plugin
too) is studied by name, designed on the nominal plant; unknown names are refused with the
nearest known one; the paper's set is the same laws, run for run, as the hand-made
factories (:func:`rb.lqr_factory` and co., which do not use the registry)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from plugins import scaffold, visible

from tsla_controllers.anfis import train_anfis
from tsla_controllers.lqr import PAPER_Q, PAPER_R, lqr_gain
from tsla_plant.params import PendulumParams
from tsla_tools.analysis import robustness as rb

CASES = {c.name: c for c in rb.DEFAULT_CASES}
MINE_Q = (1000.0, 1.0, 200.0, 1.0)
"""The scaffolded law's default state weight (R = 1): ``u = -K x`` on the nominal model."""


@pytest.fixture(scope="module")
def mine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    pkg = scaffold(tmp_path_factory.mktemp("plugins"), "mine")
    with visible(pkg):
        yield pkg


class _Gain:
    """``u = -K x`` by hand (the reference law)."""

    def __init__(self, K: np.ndarray) -> None:
        self.K = K

    def reset(self) -> None:
        pass

    def compute(self, t: float, x: np.ndarray) -> float:
        return float(-(self.K[0] * x[0] + self.K[1] * x[1] + self.K[2] * x[2]
                       + self.K[3] * x[3]))


def test_a_plugin_is_studied_by_name(mine: Path) -> None:
    cases = [CASES["nominal"], CASES["motor_5V"]]
    res = rb.run_study(["lqr", "mine"], cases, duration=2.0)
    assert res.controllers == ("lqr", "mine")
    K = np.asarray(lqr_gain(PendulumParams(), list(MINE_Q), 1.0)).ravel()
    for case in cases:
        ref = rb.run_case(case, lambda: _Gain(K), duration=2.0, controller_name="mine")
        assert res.run(case.name, "mine").metrics == ref.metrics
        assert res.run(case.name, "mine").verdict == ref.verdict == "stable"


def test_unknown_names_and_missing_models_are_refused() -> None:
    with pytest.raises(rb.StudyError, match=r"'lqe' is not a registered controller "
                                            r"\(did you mean 'lqr'\?\); known: .*pid"):
        rb.run_study(["lqe"], [CASES["nominal"]], duration=1.0)
    with pytest.raises(rb.StudyError, match="twice"):
        rb.study_controllers(["lqr", "lqr"])
    with pytest.raises(rb.StudyError, match="needs a trained model"):
        rb.study_controllers(["anfis"])
    with pytest.raises(rb.StudyError, match=r"controller 'lqr': R=-1.0 is invalid"):
        rb.study_controllers(["lqr"], options={"lqr": {"R": -1.0}})


def test_designed_on_the_given_nominal_plant() -> None:
    heavy = PendulumParams(pole_mass=0.3)
    law = rb.study_controllers(["lqr"], nominal=heavy)["lqr"]()
    K = np.asarray(lqr_gain(heavy, list(PAPER_Q), PAPER_R)).ravel()
    x = np.array([0.1, -0.2, 0.05, 0.3])
    assert law.compute(0.0, x) == pytest.approx(-float(K @ x), rel=1e-12)
    assert rb.study_controllers(["lqr"])["lqr"]().compute(0.0, x) != pytest.approx(
        law.compute(0.0, x), rel=1e-6)


def test_the_paper_set_is_the_hand_made_laws_run_for_run() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform([-0.3, -1.0, -0.4, -2.0], [0.3, 1.0, 0.4, 2.0], size=(200, 4))
    model = train_anfis(X, -X @ np.asarray(lqr_gain(PendulumParams(), PAPER_Q, PAPER_R)),
                        epochs=2).model
    new = rb.default_controllers(anfis=model)
    assert list(new) == list(rb.PAPER_CONTROLLERS)
    assert list(rb.default_controllers()) == [n for n in rb.PAPER_CONTROLLERS if n != "anfis"]
    old = {"lqr": rb.lqr_factory(), "pid": rb.pid_factory(), "pi": rb.pi_factory(),
           "anfis": rb.anfis_factory(model)}
    cases = [CASES["nominal"], CASES["delay_2"], CASES["ip02"]]
    a = rb.run_study(new, cases, duration=3.0)
    b = rb.run_study(old, cases, duration=3.0)
    for ra, rb_ in zip(a.runs, b.runs, strict=True):
        assert (ra.case, ra.controller, ra.verdict, ra.pole_verdict, ra.metrics,
                ra.pole_metrics) == (rb_.case, rb_.controller, rb_.verdict, rb_.pole_verdict,
                                     rb_.metrics, rb_.pole_metrics)
