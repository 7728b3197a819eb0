"""The regions, timing and swing-up stages on the offline core, checked against the core's own
trial and recovery test run independently (tiny grids, short runs)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from teacher_data import write_scenario

from tsla_tools.analysis.roa.core import Criterion, law_factory, recovered, trial
from tsla_tools.analysis.roa.study import Grid
from tsla_tools.teacher.lineup import Member, roa_plant
from tsla_tools.teacher.regions import measure_member, missing_model, run_regions
from tsla_tools.teacher.scenario import TeacherScenario, load_scenario
from tsla_tools.teacher.stages import RegionsConfig, SwingupConfig, TimingConfig
from tsla_tools.teacher.swingup import run_swingup
from tsla_tools.teacher.timing import time_member

LQR = Member("LQR", "lqr", 5.0, "compared")
CRIT = Criterion(duration=2.0, settle_window=0.5, settle_phi=0.05, settle_x=0.25)


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> TeacherScenario:
    return load_scenario(write_scenario(tmp_path_factory.mktemp("s") / "s.yaml"))


def test_the_largest_phi0_from_rest_is_recovered_and_one_resolution_above_is_lost(
        scenario: TeacherScenario) -> None:
    cfg = RegionsConfig(True, math.radians(40.0), 4, Grid(math.radians(30.0), 2, 1.0, 1),
                        CRIT)
    r = measure_member(scenario, cfg, LQR)
    b = r.from_rest
    assert b.value is not None and 0 < b.value < cfg.phi_max
    assert b.resolution == pytest.approx(cfg.phi_max / 2**cfg.steps)
    plant = roa_plant(scenario, 5.0)
    law = law_factory("lqr", plant)
    assert recovered(trial(plant, law(), b.value, 0.0, CRIT.duration), CRIT)
    assert not recovered(trial(plant, law(), b.value + b.resolution, 0.0, CRIT.duration), CRIT)
    # the map's single row (phidot0 = 0) at phi0 = 0 and 30 deg, by the same trial
    expect = [float(recovered(trial(plant, law(), p, 0.0, CRIT.duration), CRIT))
              for p in (0.0, math.radians(30.0))]
    assert r.map == (tuple(expect),) and r.phidots == (0.0,)
    assert r.plant.track_end == pytest.approx(0.55)  # the end stops 5 cm beyond the trip


def test_a_student_without_its_model_is_skipped_with_one_line(scenario: TeacherScenario,
                                                              tmp_path: Path) -> None:
    ghost = Member("ANFIS ghost", "anfis", 5.0, "student", {"model": str(tmp_path / "no.json")})
    lines: list[str] = []
    rec = run_regions(scenario, RegionsConfig(True, 0.2, 0, None, CRIT), (ghost,), lines.append)
    assert rec.entries == () and len(rec.skipped) == 1 and "does not exist" in rec.skipped[0]
    assert missing_model(LQR) is None


def test_every_decision_of_a_run_is_timed(scenario: TeacherScenario) -> None:
    d = time_member(scenario, TimingConfig(True, math.radians(5.0), 0.5), LQR)
    assert d.timing.n == round(0.5 * scenario.rate_hz)  # one decision per tick
    assert 0 < d.timing.p50 <= d.timing.p99 <= d.timing.max
    assert d.fits(1000.0)  # a gain times a state


@pytest.mark.slow
def test_the_nmpc_swings_up_from_hanging_within_the_bounds_figures(
        scenario: TeacherScenario) -> None:
    cfg = SwingupConfig(True, "nmpc", {"track_margin": 0.2, "interval": 0.1}, 5.0, 4.0)
    result, tr = run_swingup(scenario, cfg)
    assert tr.states[0, 2] == 0.0 and tr.tripped_at is None and tr.end_at is None
    # upright to the end, checked on the trajectory itself: the last second within the
    # band of the nearest upright (theta = pi + 2 pi j)
    tail = tr.states[tr.t >= tr.t[-1] - 1.0, 2]
    assert np.all(np.abs(np.angle(np.exp(1j * (tail - math.pi)))) <= cfg.band)
    assert result.time_to_upright <= min(cfg.bound_time, tr.t[-1] - 1.0)
    assert result.peak_x == np.max(np.abs(tr.states[:, 0])) <= cfg.bound_peak_x
    assert result.within_bound
