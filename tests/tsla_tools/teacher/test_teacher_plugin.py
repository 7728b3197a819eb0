"""A controller of the user's own as the teacher: a scaffolded plugin (``mine``) is named in
the scenario, records stage 1 on the offline loop, its student is trained and compared.

The scaffolded law is ``u = -K x`` with K the LQR gain of its own weights on the nominal
model; the references here rebuild that law by hand from :func:`tsla_controllers.lqr.
lqr_gain` and run it on :func:`tsla_plant.integrate.integrate`, never through the teacher
package."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from plugins import scaffold, visible
from teacher_data import SCENARIO, write_scenario

from tsla_controllers.lqr import PAPER_Q, PAPER_R, lqr_gain
from tsla_plant.config import PlantConfig
from tsla_plant.integrate import integrate
from tsla_tools.errors import ScenarioError
from tsla_tools.teacher.scenario import load_scenario

MINE_Q = (1000.0, 1.0, 200.0, 1.0)
"""The scaffolded law's default state weight (its R is 1)."""
EPISODES = [{"name": "phi", "duration": 1.0, "initial": [0.0, 0.0, 0.15, 0.0]},
            {"name": "x", "duration": 1.0, "initial": [0.2, 0.0, 0.0, 0.0]},
            {"name": "held", "duration": 1.0, "initial": [0.0, 0.0, -0.1, 0.0]}]


@pytest.fixture(scope="module")
def mine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    pkg = scaffold(tmp_path_factory.mktemp("plugins"), "mine")
    with visible(pkg):
        yield pkg


def _scenario(tmp_path: Path, **teacher: object) -> Path:
    t = {"name": "v5", "v_max": 5.0, "heldout": ["held"], "episodes": EPISODES, **teacher}
    return write_scenario(tmp_path / "s.yaml", teachers=[t],
                          training={"epochs": 2, "mfs": 2, "train": 300, "check": 60},
                          comparison={"duration": 1.5, "bisection_steps": 1,
                                      "knock_max": 0.5, "cost_initial": [0.0, 0.0, 0.1, 0.0],
                                      "settle_phi": 0.05, "settle_x": 0.3})


def _gain(q: tuple[float, ...], r: float) -> np.ndarray:
    from tsla_plant.params import PendulumParams

    return np.asarray(lqr_gain(PendulumParams(), list(q), r), dtype=float).ravel()


class _Law:
    """``u = -K x``: the reference law, by hand."""

    def __init__(self, K: np.ndarray) -> None:
        self.K = K

    def reset(self) -> None:
        pass

    def compute(self, t: float, x: np.ndarray) -> float:
        return float(-self.K @ x)


def test_a_plugin_teaches_its_student_and_is_compared(tmp_path: Path, mine: Path) -> None:
    from tsla_controllers import registry
    from tsla_tools.teacher.study import run_study
    from tsla_tools.training.data import load_bags

    sc = load_scenario(_scenario(tmp_path, controller="mine"))
    assert sc.teachers[0].controller == "mine"
    out = tmp_path / "out"
    rec = run_study(sc, out, stage1="offline", progress=lambda _m: None)
    t = rec.teachers[0]
    assert t.teacher == "mine" and t.khz is None  # not an MPC: no 1 kHz benchmark
    assert [c.controller for c in t.controllers] == ["lqr", "mine", "anfis"]
    # stage 1: the bags hold the plugin's own commands, -K x of its weights, sample by sample
    data = load_bags([str(out / "stage1" / "v5" / "phi")], teacher="mine")
    assert data.n == 201
    np.testing.assert_allclose(data.y, -data.X @ _gain(MINE_Q, 1.0), rtol=1e-9, atol=1e-9)
    # the comparison ran the plugin on the scenario's plant (dc_motor at 5 V): its cost case
    # equals the hand-made law's on the same loop
    plant = PlantConfig.from_flat({**SCENARIO["plant"], "actuator.v_max": 5.0})  # type: ignore[dict-item]
    tr = integrate(1.5, plant.model, (0.0, 0.0, math.pi + 0.1, 0.0), _Law(_gain(MINE_Q, 1.0)),
                   None, plant.actuator, rate_hz=plant.rate_hz, substeps=plant.substeps,
                   track_limit=plant.track_limit, stop_on_trip=True)
    J = float(np.sum(tr.deviation[:-1] ** 2 @ np.asarray(PAPER_Q) + PAPER_R * tr.applied**2)
              / plant.rate_hz)
    assert t.result("mine").cost_initial == pytest.approx(J, rel=1e-9)
    assert t.result("lqr").cost_initial != pytest.approx(J, rel=1e-3)  # another law
    text = (out / "teacher.md").read_text()
    shown = registry.display("mine")
    assert f"## Beyond the paper: {shown} as the teacher" in text
    assert f"| ±5 V | {shown} |" in text and f"ANFIS ({shown}-trained)" in text
    assert (out / "model" / "v5.teacher.json").read_text().count('"teacher": "mine"') == 1


def test_teacher_and_compared_names_are_checked(tmp_path: Path, mine: Path) -> None:
    with pytest.raises(ScenarioError, match=r"'mpcc'.*did you mean 'mpc'"):
        load_scenario(_scenario(tmp_path, controller="mpcc"))
    with pytest.raises(ScenarioError, match=r"set plant\.model\.pole_mass"):
        load_scenario(_scenario(tmp_path, controller="mine",
                                params={"model.pole_mass": 0.3}))
    with pytest.raises(ScenarioError,
                       match=r"teachers\[0\]\.params\.horizon: mine has no parameter 'horizon'"):
        load_scenario(_scenario(tmp_path, controller="mine", params={"horizon": 10}))
    with pytest.raises(ScenarioError, match=r"teachers\[0\]\.params\.R: R=-1\.0 is invalid"):
        load_scenario(_scenario(tmp_path, controller="mine", params={"R": -1.0}))
    sc = load_scenario(_scenario(tmp_path, controller="mine", params={"R": 2.0}))
    assert sc.teacher_params(sc.teachers[0]) == {"R": 2.0}  # it declares no plant parameter
    doc = write_scenario(tmp_path / "c.yaml", comparison={"controllers": ["lqr", "mien"]})
    with pytest.raises(ScenarioError, match=r"controllers\[1\]: 'mien'.*did you mean 'mine'"):
        load_scenario(doc)
    doc = write_scenario(tmp_path / "a.yaml", comparison={"controllers": ["anfis"]})
    with pytest.raises(ScenarioError, match="needs a trained model"):
        load_scenario(doc)
    sc = load_scenario(write_scenario(tmp_path / "m.yaml",
                                      comparison={"controllers": {"mine": {"R": 3.0}}}))
    assert sc.compared(sc.teachers[0]) == ("mine", "mpc", "anfis")
    assert sc.comparison.options == {"mine": {"R": 3.0}}
