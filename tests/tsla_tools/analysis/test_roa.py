"""Regions of attraction: the bisection against hand-checkable cases, the success criterion
(a trip or an end stop loses), the LQR's region against the figure measured by the teacher
study, the record's round trip, and the command's refusals."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tsla_plant.integrate import Trajectory
from tsla_tools.analysis.roa import report
from tsla_tools.analysis.roa.core import (
    TRACK_END_MARGIN,
    Bisection,
    Criterion,
    RoaPlant,
    largest_phi0,
    law_factory,
    predicate,
    recovered,
    region_map,
    trial,
)
from tsla_tools.analysis.roa.study import Grid, RoaRecord, measure
from tsla_tools.analysis.strict_json import dumps
from tsla_tools.cli.main import main

SHORT = Criterion(duration=3.0)


class Constant:
    """A law that always commands ``force`` [N]."""

    def __init__(self, force: float) -> None:
        self.force = force

    def compute(self, t: float, state: np.ndarray) -> float:
        return self.force


@pytest.mark.parametrize("edge", [0.3, 0.0123, 0.999])
def test_bisection_brackets_a_known_edge_to_its_resolution(edge: float) -> None:
    b = largest_phi0(lambda p: p <= edge, 1.0, 8)
    assert b.value is not None and b.value <= edge < b.value + b.resolution
    assert b.resolution == pytest.approx(1.0 / 2**8)
    assert [p for p, _ in b.points[:2]] == [1.0, 0.0] and len(b.points) == 10


def test_bisection_of_a_region_that_reaches_phi_max_or_is_empty() -> None:
    assert largest_phi0(lambda p: True, 2.0, 8) == Bisection(2.0, 0.0, 2.0, ((2.0, True),))
    none = largest_phi0(lambda p: False, 2.0, 8)
    assert none.value is None and len(none.points) == 2
    with pytest.raises(ValueError, match="phi_max"):
        largest_phi0(lambda p: True, 0.0, 3)


def test_no_control_keeps_only_the_equilibrium_and_a_runaway_law_loses_it() -> None:
    """Zero force: phi0 = 0 is the upright equilibrium (recovered), every phi0 > 0 falls; a
    law that always pushes 20 N trips the track even from upright."""
    plant = RoaPlant(v_max=5.0)
    still = predicate(plant, lambda: Constant(0.0), SHORT)  # type: ignore[arg-type,return-value]
    b = largest_phi0(lambda p: still(p, 0.0), 1.0, 6)
    assert b.value == 0.0 and b.resolution == pytest.approx(1.0 / 64)
    runaway = predicate(plant, lambda: Constant(20.0), SHORT)  # type: ignore[arg-type,return-value]
    assert largest_phi0(lambda p: runaway(p, 0.0), 1.0, 6).value is None


def test_lqr_from_rest_at_5_volts_matches_the_teacher_studys_figure() -> None:
    """``make teacher`` measured the LQR's region from rest at ±5 V with the 0.5 m track as
    18.4 deg (its own bisection and criterion, |phi| < 90 deg throughout)."""
    plant = RoaPlant(v_max=5.0)
    ok = predicate(plant, law_factory("lqr", plant), Criterion())
    b = largest_phi0(lambda p: ok(p, 0.0), math.radians(90.0), 10)
    assert b.value is not None and 18.3 < math.degrees(b.value) < 18.6


def test_a_cart_that_reaches_an_end_stop_stays_there_and_the_trial_is_lost() -> None:
    """A law that always pushes 20 N, with the trip far away (10 m) and the stops at 0.3 m:
    no trip, but the cart ends on the stop, and the trial counts as lost."""
    plant = RoaPlant(v_max=5.0, track_limit=10.0, track_end=0.3)
    tr = trial(plant, Constant(20.0), 0.0, 0.0, SHORT.duration)  # type: ignore[arg-type]
    assert tr.tripped_at is None and tr.end_at is not None
    assert np.max(np.abs(tr.states[:, 0])) == 0.3 and tr.states[-1, 0] == 0.3
    assert not recovered(tr, SHORT)


def test_the_end_stops_default_to_just_beyond_the_trip_and_old_records_had_none() -> None:
    assert RoaPlant().track_end == 0.5 + TRACK_END_MARGIN
    assert RoaPlant(track_limit=0.4).track_end == 0.4 + TRACK_END_MARGIN
    old = RoaPlant().to_dict()
    del old["track_end"]
    assert RoaPlant.from_dict(old).track_end == math.inf
    with pytest.raises(ValueError, match="track_end"):
        RoaPlant(track_end=0.0)


def _traj(theta_end: float, tripped: float | None = None, x_end: float = 0.0) -> Trajectory:
    t = np.linspace(0.0, 3.0, 601)
    states = np.zeros((601, 4))
    states[:, 2] = np.linspace(math.pi + 0.4, theta_end, 601)
    states[-150:, 2] = theta_end
    states[-150:, 0] = x_end
    return Trajectory(t, states, np.zeros(600), np.zeros(600), np.zeros((600, 2)), tripped)


def test_recovered_counts_any_upright_and_refuses_a_trip_a_fall_or_a_far_cart() -> None:
    assert recovered(_traj(math.pi), SHORT) and recovered(_traj(3 * math.pi + 0.03), SHORT)
    assert recovered(_traj(-math.pi), SHORT)
    assert not recovered(_traj(math.pi, tripped=1.0), SHORT)
    at_stop = _traj(math.pi)
    at_stop.end_at = 1.0
    assert not recovered(at_stop, SHORT)
    assert not recovered(_traj(0.0), SHORT)  # hanging
    assert not recovered(_traj(math.pi + 0.06), SHORT)  # outside the 0.05 rad band
    assert not recovered(_traj(math.pi, x_end=0.3), SHORT)
    assert not recovered(_traj(math.pi), Criterion(duration=5.0))  # ended early


def test_region_map_puts_phidot_on_rows_and_phi_on_columns() -> None:
    grid = region_map(lambda p, w: p + w < 1.0, [0.0, 0.5, 1.0], [-0.5, 0.5])
    np.testing.assert_array_equal(grid, [[1, 1, 1], [1, 0, 0]])


def test_record_round_trips_through_its_json_and_files(tmp_path: Path) -> None:
    grid = Grid(phi_max=math.radians(30.0), n_phi=2, phidot_max=1.0, n_phidot=2)
    rec = measure(["lqr"], [5.0, 10.0], criterion=Criterion(duration=1.0), plant=RoaPlant(),
                  phi_max=0.5, steps=2, grid=grid)
    assert [r.v_max for r in rec.results] == [5.0, 10.0]
    again = RoaRecord.from_dict(json.loads(dumps(rec.to_dict())))
    assert again == rec
    paths = report.write(rec, tmp_path)
    assert {p.name for p in paths} == {"roa.json", "roa.md", "roa_map_5V.png",
                                       "roa_map_10V.png"}
    assert report.read(tmp_path) == rec
    assert "| LQR | 5 |" in (tmp_path / "roa.md").read_text()
    assert rec.merged(again).results == rec.results
    with pytest.raises(ValueError, match="criteria"):
        rec.merged(RoaRecord(Criterion(), 2, ()))
    on_ip02 = replace(rec, results=tuple(replace(r, plant=replace(r.plant, hardware="ip02"))
                                         for r in rec.results))
    with pytest.raises(ValueError, match="hardware profiles"):
        rec.merged(on_ip02)


def test_the_command_refuses_an_unknown_controller_naming_the_nearest(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["roa", "--controllers", "lqr,nmcp", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'nmcp' is not a registered controller" in err and "did you mean 'nmpc'" in err
    assert main(["roa", "--controllers", "lqr", "--set", "mpc:horizon=5", "--out",
                 str(tmp_path)]) == 2
    assert "not among --controllers" in capsys.readouterr().err
    assert main(["roa", "--controllers", "lqr", "--set", "lqr:R=-1", "--no-map", "--out",
                 str(tmp_path)]) == 2
    assert "R=-1" in capsys.readouterr().err
    assert not (tmp_path / "roa.json").exists()


def test_the_command_writes_the_record_table_and_figures(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    assert main(["roa", "--controllers", "lqr", "--v-max", "5", "--duration", "1",
                 "--steps", "2", "--map-n-phi", "2", "--map-n-phidot", "1", "--out",
                 str(tmp_path)]) == 0
    out = capsys.readouterr()
    assert "| LQR | 5 |" in out.out and "lqr @ ±5 V" in out.err
    assert report.read(tmp_path / "roa.json").results[0].controller == "lqr"


def test_an_ip02_trial_runs_the_plant_of_the_graph_with_that_profile() -> None:
    """The trial on the ``ip02`` profile equals the offline run of the plant node's own
    parameters with ``hardware.profile: ip02`` (the path the lockstep graph is tested equal
    to), and differs from the ideal trial: the sensors, DAC, delay and friction act."""
    from tsla_tools.experiment.offline import simulate_run

    phi0 = math.radians(10.0)
    plant = RoaPlant(v_max=5.0, rate_hz=500.0, substeps=2, hardware="ip02")
    tr = trial(plant, law_factory("lqr", plant)(), phi0, 0.0, 2.0)
    flat = {"hardware.profile": "ip02", "actuator.v_max": 5.0, "rate_hz": 500.0,
            "substeps": 2, "track_limit": 0.5, "initial_state": [0.0, 0.0, math.pi + phi0, 0.0]}
    ref = simulate_run(flat, "lqr", 2.0, {})
    np.testing.assert_allclose(tr.states, ref.states, rtol=0, atol=1e-12)
    assert ref.measured is not None and tr.measured is not None
    ideal = trial(RoaPlant(v_max=5.0, rate_hz=500.0, substeps=2),
                  law_factory("lqr", plant)(), phi0, 0.0, 2.0)
    assert np.max(np.abs(ideal.states - tr.states)) > 1e-3
    assert plant.physics().model.coulomb_friction == 0.1
    assert RoaPlant.from_dict(plant.to_dict()) == plant
    old = RoaPlant().to_dict()
    del old["hardware"]  # a record of before profiles: the exact state
    assert RoaPlant.from_dict(old).hardware == "ideal"
    with pytest.raises(ValueError, match=r"hardware\.profile"):
        RoaPlant(hardware="ip03")
