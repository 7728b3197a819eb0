"""Stage 2: train the ANFIS on the teacher's bags, measure what it saw.

:func:`train_student` calls the project's trainer (:func:`tsla_tools.training.trainer.
train_from_dataset`, MATLAB ``anfis`` semantics; the same as ``tsla train BAG...
--teacher <controller>``, e.g. ``--teacher mpc``) on the training episodes, then measures
the model on the held-out episodes' pairs. :func:`coverage` says which part of the state
space the bags cover. :func:`load_student` refuses a missing, corrupt or incompatible model file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.mpc import MpcConfig
from tsla_tools.errors import StudentError
from tsla_tools.teacher.records import Coverage, InputRange, StudentRecord
from tsla_tools.teacher.scenario import DEFAULT_TEACHER, Teacher, TeacherScenario
from tsla_tools.training.data import STATE_INPUTS, Dataset, load_bags
from tsla_tools.types import Progress


def sidecar(model: Path) -> Path:
    """``<model>.teacher.json``: the setup the student was trained for."""
    return model.with_name(model.stem + ".teacher.json")


def coverage(data: Dataset, mpc: MpcConfig) -> Coverage:
    """Input ranges of ``data``, and the share of its commands on the amplifier's limit and
    away from the saturated discrete LQR's (module :mod:`.records`); ``mpc`` is the
    scenario's MPC on the same plant (its force band and its discrete LQR)."""
    from tsla_controllers.mpc import MpcController

    law = MpcController(mpc)
    band = law.qp.band
    X, y = data.X, data.y
    ranges = tuple(InputRange(n, float(np.min(X[:, i])), float(np.percentile(X[:, i], 5)),
                              float(np.percentile(X[:, i], 95)), float(np.max(X[:, i])))
                   for i, n in enumerate(data.input_names))
    if band.bounded:
        sat = np.abs(y + band.damping * X[:, 1]) >= 0.99 * band.limit
    else:
        sat = np.zeros(len(y), dtype=bool)
    lqr = np.array([law.lqr_force(x) for x in X])
    return Coverage(len(y), ranges, float(np.mean(sat)),
                    float(np.mean(np.abs(y - lqr) > 0.1)))


def load_student(path: str | Path, teacher: Teacher | None = None) -> AnfisController:
    """The ANFIS controller of a model file trained on ``teacher``'s controller (without
    ``teacher``: on the default teacher, the MPC).

    Raises
    ------
    StudentError
        The file is missing or unreadable, the model does not have the 4 state inputs,
        its training record names another teacher, or its setup file (``.teacher.json``)
        names another ``v_max`` than ``teacher``'s.
    """
    from tsla_controllers import registry
    from tsla_controllers.anfis import AnfisError, read_model

    name = DEFAULT_TEACHER if teacher is None else teacher.controller
    shown = registry.display(name)
    p = Path(path)
    if not p.is_file():
        raise StudentError(f"student model {p} does not exist: train it first (tsla teacher "
                           f"..., or tsla train BAG... --teacher {name})")
    try:
        mf = read_model(p)
    except (AnfisError, OSError, ValueError) as exc:
        raise StudentError(f"student model {p} cannot be read: {exc}") from None
    if mf.model.n_inputs != 4:
        raise StudentError(f"student model {p} has {mf.model.n_inputs} inputs; the controller "
                           f"needs the 4 state inputs {list(STATE_INPUTS)}")
    trained_on = mf.metadata.get("teacher")
    if mf.metadata and trained_on != name:
        raise StudentError(f"student model {p} was trained on teacher {trained_on!r}, not "
                           f"{name!r}: train it from the {shown}'s bags (--teacher {name})")
    side = sidecar(p)
    if teacher is not None and side.is_file():
        try:
            setup = json.loads(side.read_text())
            v = float(setup["v_max"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise StudentError(f"{side} cannot be read: {exc}") from None
        if not math.isclose(v, teacher.v_max):
            raise StudentError(f"student model {p} was trained on the {shown} at v_max = {v:g} V; "
                               f"this comparison is at {teacher.v_max:g} V: use the model of "
                               "that teacher")
    return AnfisController(mf.model)


def _rmse(model: AnfisController, data: Dataset) -> tuple[float, float]:
    pred = np.asarray(model.model.evaluate(data.X), dtype=float)
    err = pred - data.y
    return float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))


def train_command(bags: Sequence[Path], out: Path, scenario: TeacherScenario,
                  controller: str = DEFAULT_TEACHER) -> str:
    """The ``tsla train`` command line that trains the same model."""
    t = scenario.training
    return (f"tsla train {' '.join(str(b) for b in bags)} --teacher {controller} --epochs "
            f"{t.epochs} --mfs {t.mfs} --mf {t.mf} --train {t.train} --check {t.check} "
            f"--seed {t.seed} -o {out}")


def train_student(scenario: TeacherScenario, teacher: Teacher, bags: dict[str, Path],
                  out: Path, mpc: MpcConfig, progress: Progress | None = None
                  ) -> tuple[StudentRecord, Coverage]:
    """Train on the training episodes' bags, evaluate on the held-out ones (module doc)."""
    from tsla_tools.training.trainer import train_from_dataset

    t = scenario.training
    train_bags = [bags[e.name] for e in teacher.training_episodes()]
    held_bags = [bags[name] for name in teacher.heldout]
    name = teacher.controller
    data = load_bags([str(b) for b in train_bags], teacher=name)
    held = load_bags([str(b) for b in held_bags], teacher=name)

    def on_epoch(epoch: int, train: float, check: float, step: float) -> None:
        if progress and (epoch == 1 or epoch % 10 == 0 or epoch == t.epochs):
            progress(f"      epoch {epoch:3d}/{t.epochs}: train RMSE {train:.4f} N, check "
                     f"RMSE {check:.4f} N")

    summary = train_from_dataset(data, out, epochs=t.epochs, n_mfs=t.mfs, mf=t.mf,
                                 n_train=t.train, n_check=t.check, seed=t.seed,
                                 teacher=name, trained_by="tsla teacher", plot=True,
                                 progress=on_epoch)
    sidecar(out).write_text(json.dumps({
        "teacher": name, "v_max": teacher.v_max, "rate_hz": mpc.rate_hz,
        "horizon": mpc.horizon, "track_limit": mpc.track_limit
        if math.isfinite(mpc.track_limit) else "inf",
        "command": train_command(train_bags, out, scenario, name)}, indent=2) + "\n")
    student = load_student(out, teacher)
    rmse, worst = _rmse(student, held)
    record = StudentRecord(
        model=str(out), rules=summary.rules, n_mfs=summary.n_mfs, n_train=summary.n_train,
        n_check=summary.n_check, train_rmse=summary.best_train_rmse,
        check_rmse=(summary.best_check_rmse if summary.best_check_rmse is not None
                    else math.nan),
        error_percent=summary.error_percent, heldout_episodes=teacher.heldout,
        heldout_samples=held.n, heldout_rmse=rmse, heldout_max=worst,
        force_range=summary.force_range, training_seconds=summary.training_seconds)
    return record, coverage(data, mpc)
