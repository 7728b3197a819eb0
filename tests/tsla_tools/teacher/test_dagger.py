"""The data-aggregation loop's mechanics, with the LQR (a linear law) as a cheap labeller."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from tsla_controllers.anfis.features import TRIG, features
from tsla_controllers.anfis.io import save_model
from tsla_controllers.anfis.model import genfis_grid
from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.lqr import lqr_gain
from tsla_plant.dynamics import to_deviation
from tsla_plant.params import PendulumParams
from tsla_tools.analysis.roa.core import RoaPlant, trial
from tsla_tools.teacher.dagger import DaggerConfig, DaggerRecord, run_dagger, student_dataset
from tsla_tools.teacher.dagger_runs import RunJob, Start
from tsla_tools.teacher.dagger_runs import run as drive_and_label
from tsla_tools.training.data import load_bags

DURATION = 1.0
RATE = 200.0
STARTS = (Start(math.radians(2.0)), Start(math.radians(3.0), -0.3))


@pytest.fixture(scope="module")
def looped(tmp_path_factory: pytest.TempPathFactory) -> tuple[DaggerRecord, Path]:
    out = tmp_path_factory.mktemp("dagger")
    cfg = DaggerConfig(starts=STARTS, iterations=1, teacher="lqr", duration=DURATION,
                       input_map="state", epochs=3, plant=RoaPlant(rate_hz=RATE))
    return run_dagger(cfg, out, lambda line: None), out


def _bags(rec: DaggerRecord, index: int) -> list[str]:
    return [r.bag for r in rec.iterations[index].runs]


def test_labels_are_the_teachers_law_at_every_visited_state(looped: tuple[DaggerRecord, Path]
                                                            ) -> None:
    rec, _ = looped
    K = lqr_gain(PendulumParams())
    for index in (0, 1):
        data = load_bags(_bags(rec, index), teacher="lqr")
        np.testing.assert_allclose(data.y, -(data.X @ K), rtol=0, atol=1e-9)


def test_after_one_iteration_the_student_reproduces_the_labels_on_its_visited_states(
        looped: tuple[DaggerRecord, Path]) -> None:
    rec, _ = looped
    student = AnfisController.from_file(rec.iterations[1].model)
    data = load_bags(_bags(rec, 1), teacher="lqr")  # the states student 0 visited
    got = np.array([student.compute(0.0, x) for x in data.X])
    np.testing.assert_allclose(got, data.y, rtol=0, atol=1e-3)


def test_the_aggregate_grows_by_exactly_the_visited_states(looped: tuple[DaggerRecord, Path]
                                                           ) -> None:
    rec, _ = looped
    per_run = round(DURATION * RATE) + 1  # samples 0 .. N of an untripped run
    first, second = rec.iterations
    assert [r.samples for r in first.runs + second.runs] == [per_run] * 4
    assert first.new_samples == first.total_samples == 2 * per_run
    assert second.new_samples == 2 * per_run
    assert second.total_samples == first.total_samples + second.new_samples
    both = [Path(b) for b in _bags(rec, 0) + _bags(rec, 1)]
    data, labelled = student_dataset(both, "lqr", "state", mirror=True)
    assert labelled == second.total_samples and data.n == 2 * labelled


def test_bags_round_trip_the_students_run_through_the_bag_reader(
        looped: tuple[DaggerRecord, Path]) -> None:
    rec, _ = looped
    plant = RoaPlant(rate_hz=RATE)
    student = AnfisController.from_file(rec.iterations[0].model)
    for run, start in zip(rec.iterations[1].runs, STARTS):
        tr = trial(plant, student, start.phi0, start.phidot0, DURATION)
        data = load_bags([run.bag], teacher="lqr")
        np.testing.assert_array_equal(data.X, tr.deviation)
        np.testing.assert_allclose(data.y, -(tr.deviation @ lqr_gain(PendulumParams())),
                                   rtol=0, atol=1e-9)


def test_a_trig_model_reads_sin_and_cos_of_phi_and_a_state_model_reads_the_state() -> None:
    rng = np.random.default_rng(1)
    states = rng.uniform(-3, 3, size=(50, 4))
    trig = genfis_grid(features("trig", states), 2, input_names=list(TRIG))
    trig.consequents[:] = rng.normal(size=trig.consequents.shape)
    law = AnfisController(trig)
    assert law.input_map == "trig"
    got = np.array([law.compute(0.0, s) for s in states])
    np.testing.assert_allclose(got, trig.evaluate(features("trig", states)), atol=1e-12)
    plain = genfis_grid(states, 2, input_names=["x", "xdot", "phi", "phidot"])
    plain.consequents[:] = rng.normal(size=plain.consequents.shape)
    old = AnfisController(plain)
    assert old.input_map is None
    assert old.compute(0.0, states[0]) == plain.evaluate_one(states[0])
    other = genfis_grid(rng.normal(size=(20, 3)), 2, input_names=["a", "b", "c"])
    with pytest.raises(ValueError, match="3 inputs"):
        AnfisController(other)


def test_the_grid_evaluation_of_a_trig_model_equals_evaluate_one_to_rounding() -> None:
    from tsla_controllers.anfis.grid_eval import grid_evaluator

    rng = np.random.default_rng(2)
    X = features("trig", rng.uniform(-3, 3, size=(200, 4)))
    model = genfis_grid(X, 2, input_names=list(TRIG))
    model.consequents[:] = rng.normal(size=model.consequents.shape)
    fast = grid_evaluator(model)
    assert fast is not None
    for x in X:
        assert fast(x) == pytest.approx(model.evaluate_one(x), rel=1e-12, abs=1e-12)
    model.mf_types = ["gaussmf"] * 5  # not a gbellmf grid: no fast path
    assert grid_evaluator(model) is None


def test_a_run_mixed_with_beta_one_is_the_teachers_own_run(
        looped: tuple[DaggerRecord, Path], tmp_path: Path) -> None:
    rec, _ = looped
    plant = RoaPlant(rate_hz=RATE)
    own = drive_and_label(RunJob(STARTS[1], tmp_path / "own", plant, DURATION, "lqr"))
    mixed = drive_and_label(RunJob(STARTS[1], tmp_path / "mixed", plant, DURATION, "lqr",
                       student=Path(rec.iterations[0].model), beta=1.0))
    a, b = load_bags([own.bag], teacher="lqr"), load_bags([mixed.bag], teacher="lqr")
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.y, b.y)
    assert (own.driver, mixed.driver) == ("teacher", "student")


def test_continuing_a_result_starts_from_its_aggregate_and_its_student(
        looped: tuple[DaggerRecord, Path], tmp_path: Path) -> None:
    rec, out = looped
    cfg = DaggerConfig(starts=STARTS[:1], iterations=1, teacher="lqr", duration=DURATION,
                       input_map="state", epochs=3, plant=RoaPlant(rate_hz=RATE))
    more = run_dagger(cfg, tmp_path / "more", lambda line: None, previous=out)
    (only,) = more.iterations
    assert only.index == 1 and only.driver == "student"
    assert only.total_samples == rec.iterations[-1].total_samples + only.new_samples
    assert more.previous == str(out)


def test_the_screen_lists_the_lost_starts_and_the_fewest_losses_make_the_result(
        tmp_path: Path) -> None:
    """With a screen every iteration's student is tried from rest at +-phi; student.json is
    the one that loses the fewest (the later on a tie), and each record's lost starts are
    exactly the ones a trial of its model loses."""
    from tsla_tools.analysis.roa.core import Criterion, law_factory, recovered
    from tsla_tools.teacher.dagger_runs import screen

    plant = RoaPlant(rate_hz=RATE)
    phis = (math.radians(1.0), math.radians(30.0))  # 30 deg from rest: beyond any 0.5 m law
    cfg = DaggerConfig(starts=STARTS, iterations=1, teacher="lqr", duration=DURATION,
                       input_map="state", epochs=3, plant=plant, screen=phis)
    rec = run_dagger(cfg, tmp_path, lambda line: None)
    c = Criterion()
    for it in rec.iterations:
        law = law_factory("anfis", plant, {"model": it.model})
        want = [s * p for p in phis for s in (1, -1)
                if not recovered(trial(plant, law(), s * p, 0.0, c.duration), c)]
        assert list(it.lost) == want
        assert math.radians(30.0) in it.lost and -math.radians(30.0) in it.lost
        assert screen(Path(it.model), plant, phis) == it.lost
    fewest = min(len(it.lost) for it in rec.iterations)
    chosen = max(it.index for it in rec.iterations if len(it.lost) == fewest)
    assert rec.chosen == chosen
    model = next(it.model for it in rec.iterations if it.index == chosen)
    assert (tmp_path / "student.json").read_bytes() == Path(model).read_bytes()


def test_without_a_screen_the_result_is_the_last_iterations_student(
        looped: tuple[DaggerRecord, Path]) -> None:
    rec, out = looped
    assert rec.chosen == rec.iterations[-1].index and all(not it.lost for it in rec.iterations)
    assert (out / "student.json").read_bytes() == Path(rec.iterations[-1].model).read_bytes()


def test_on_the_ip02_plant_the_teacher_labels_the_measured_state_every_nth_tick(
        tmp_path: Path) -> None:
    """A student-driven run on the ip02 profile with ``label_every`` 5: the bag's
    ``joint_states`` are the measurement the laws saw (its ``true_state`` the true state of
    the same trial), and exactly the ticks 0, 5, 10, ... carry the teacher's label, its law
    at that measured state."""
    plant = RoaPlant(rate_hz=500.0, substeps=2, hardware="ip02")
    model = tmp_path / "student.json"
    lqr = -lqr_gain(PendulumParams())
    m = genfis_grid(np.random.default_rng(0).uniform(-1, 1, (20, 4)), 2,
                    input_names=["x", "xdot", "phi", "phidot"])
    m.consequents[:] = np.append(lqr, 0.0)  # every rule is the LQR's law
    save_model(m, model, {"teacher": "lqr"})
    start = Start(math.radians(4.0))
    job = RunJob(start, tmp_path / "bag", plant, DURATION, "lqr", student=model,
                 label_every=5)
    result = drive_and_label(job)
    n = round(DURATION * 500.0) + 1
    assert result.samples == n and result.fallbacks == 0
    data = load_bags([result.bag], teacher="lqr")
    assert data.n == len(range(0, n, 5))
    tr = trial(plant, AnfisController.from_file(model), start.phi0, 0.0, DURATION)
    assert tr.measured is not None
    seen = np.array([to_deviation(s) for s in tr.measured])
    np.testing.assert_allclose(data.X, seen[::5], rtol=0, atol=1e-12)
    assert np.max(np.abs(seen - tr.deviation)) > 1e-4  # the sensors act
    np.testing.assert_allclose(data.y, data.X @ lqr, rtol=0, atol=1e-9)
    with AnyReader([Path(result.bag)]) as reader:  # a second reader, for the true state
        conns = [c for c in reader.connections if c.topic == "/true_state"]
        msgs: list[Any] = [reader.deserialize(raw, c.msgtype)
                           for c, _, raw in reader.messages(connections=conns)]
    true = np.array([m.position for m in msgs])
    np.testing.assert_allclose(true, tr.states[:, [0, 2]], rtol=0, atol=1e-12)
