"""The realtime stage on a real graph: a student (an ANFIS that is the LQR's law exactly)
alone in the realtime graph on the ip02 profile, started held at its claimed angle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from teacher_data import write_scenario

from tsla_controllers.anfis.io import save_model
from tsla_controllers.anfis.model import genfis_grid
from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.lqr import LqrController
from tsla_tools.teacher.lineup import Member
from tsla_tools.teacher.realtime import run_realtime
from tsla_tools.teacher.scenario import load_scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def lqr_as_anfis(path: Path) -> Path:
    """A first-order ANFIS whose every rule is the LQR's law: it is that law exactly."""
    lqr = LqrController()
    k = -np.array([lqr.compute(0.0, np.eye(4)[i]) for i in range(4)])
    model = genfis_grid(np.random.default_rng(0).uniform(-1, 1, (20, 4)), 2,
                        input_names=["x", "xdot", "phi", "phidot"])
    model.consequents[:] = np.append(-k, 0.0)
    state = np.array([0.1, -0.2, 0.05, 0.3])
    assert AnfisController(model).compute(0.0, state) == pytest.approx(lqr.compute(0.0, state))
    return save_model(model, path, {"teacher": "lqr"})


def test_a_student_held_at_its_angle_is_released_and_recovers_in_the_realtime_graph(
        tmp_path: Path) -> None:
    model = lqr_as_anfis(tmp_path / "student.json")
    sc = load_scenario(write_scenario(tmp_path / "s.yaml", realtime={
        "student": "v5", "rate_hz": 200.0, "profile": "ip02", "seconds": 3.0}))
    member = Member("ANFIS (LQR)", "anfis", 5.0, "student", {"model": str(model)}, "lqr")
    lines: list[str] = []
    crit = sc.stages.regions.criterion
    r = run_realtime(sc, sc.stages.realtime, member, math.radians(5.0), crit, tmp_path,
                     lines.append)
    assert r.skipped == "", r.skipped
    assert r.ticks > 0 and r.deadline_misses <= r.ticks
    # the first window holds the released start: |phi| of about 5 deg, then it settles
    assert 4.0 <= r.max_phi_deg <= 10.0
    assert r.recovered and not r.fallen and not r.tripped
    assert (tmp_path / "logs" / "realtime" / "plant.log").is_file()
