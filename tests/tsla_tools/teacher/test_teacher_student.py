"""Stage 2 with the MPC as teacher: the ANFIS trained on MPC bags reproduces the MPC on
held-out episodes; incompatible student models are refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from teacher_data import write_scenario

from tsla_controllers.anfis import genfis_grid, save_model
from tsla_controllers.mpc_spec import MPC_SPEC, mpc_config
from tsla_tools.errors import StudentError
from tsla_tools.teacher.record import record_offline
from tsla_tools.teacher.scenario import load_scenario
from tsla_tools.teacher.student import load_student, sidecar, train_student
from tsla_tools.training.data import load_bags

HELDOUT_RMSE = 1.0
"""The stated bound [N] on the held-out RMSE (about 6 % of the ±8.6 N range at 5 V)."""


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    out = tmp_path_factory.mktemp("teacher")
    sc = load_scenario(write_scenario(out / "s.yaml"))
    teacher = sc.teachers[0]
    cfg = mpc_config(MPC_SPEC.validate(sc.mpc_params(teacher)))
    bags = record_offline(out, sc, teacher, cfg, lambda _msg: None)
    student, cov = train_student(sc, teacher, bags, out / "model" / "v5.json", cfg)
    return sc, teacher, cfg, bags, student, cov, out


@pytest.mark.slow
def test_the_student_reproduces_the_mpc_on_held_out_states(trained: tuple) -> None:
    _sc, teacher, _cfg, bags, student, cov, out = trained
    assert student.heldout_samples == 2 * 401 and student.rules == 16
    # recomputed here from the bags, independently of train_student's own figure
    held = load_bags([str(bags[n]) for n in teacher.heldout], teacher="mpc")
    model = load_student(out / "model" / "v5.json", teacher)
    err = model.model.evaluate(held.X) - held.y
    rmse = float(np.sqrt(np.mean(err**2)))
    assert rmse == pytest.approx(student.heldout_rmse, rel=1e-9)
    assert rmse < HELDOUT_RMSE
    # the data reach into the saturating region, and there the MPC is not always the
    # saturated discrete LQR
    assert cov.saturated_fraction > 0.02 and cov.outside_lqr_fraction > 0.0
    assert json.loads(sidecar(out / "model" / "v5.json").read_text())["v_max"] == 5.0


@pytest.mark.slow
def test_a_student_of_another_voltage_is_refused(trained: tuple) -> None:
    _sc, teacher, *_rest, out = trained
    from dataclasses import replace

    with pytest.raises(StudentError, match="v_max = 5 V"):
        load_student(out / "model" / "v5.json", replace(teacher, v_max=10.0))


def test_missing_and_foreign_models_are_refused(tmp_path: Path) -> None:
    with pytest.raises(StudentError, match="does not exist"):
        load_student(tmp_path / "nope.json")
    X = np.random.default_rng(0).normal(size=(50, 4))
    lqr_model = save_model(genfis_grid(X, 2), tmp_path / "lqr.json", metadata={"teacher": "lqr"})
    with pytest.raises(StudentError, match="teacher 'lqr'"):
        load_student(lqr_model)
    three = save_model(genfis_grid(X[:, :3], 2), tmp_path / "three.json",
                       metadata={"teacher": "mpc"})
    with pytest.raises(StudentError, match="3 inputs"):
        load_student(three)
    corrupt = tmp_path / "bad.json"
    corrupt.write_text('{"format": "tsla-anfis", "version": 1, "inputs": [')
    with pytest.raises(StudentError, match="cannot be read"):
        load_student(corrupt)
