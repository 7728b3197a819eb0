"""The stages after the comparison: their scenario sections, the study's lineup of
controllers, and the pure parts (time to upright, the realtime summary, the lost band)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from teacher_data import write_scenario

from tsla_plant.integrate import Trajectory
from tsla_tools.analysis.roa.core import Bisection, Criterion
from tsla_tools.analysis.roa.study import RoaResult
from tsla_tools.errors import ScenarioError
from tsla_tools.teacher.lineup import Member, lineup, roa_plant, student_of
from tsla_tools.teacher.realtime import RealtimeResult, plant_params, summarise
from tsla_tools.teacher.regions import RegionEntry
from tsla_tools.teacher.scenario import load_scenario
from tsla_tools.teacher.shortfall import lost_band
from tsla_tools.teacher.swingup import time_to_upright

ROOT = Path(__file__).resolve().parents[3]
STUDENT = {"name": "dagger", "model": "elsewhere/student.json", "teacher": "nmpc",
           "v_max": 5.0, "claimed_phi_deg": 16.5}


def test_the_shipped_scenario_enables_every_stage_with_the_nmpc_at_both_limits() -> None:
    sc = load_scenario(ROOT / "scenarios" / "mpc_teacher.yaml")
    st = sc.stages
    assert st.regions.enabled and st.timing.enabled and st.realtime.enabled
    assert st.swingup.enabled and st.swingup.controller == "nmpc"
    assert st.realtime.rate_hz == 1000.0 and st.realtime.profile == "ip02"
    assert st.regions.grid is not None and st.regions.criterion.settle_phi == pytest.approx(
        0.05, rel=1e-4)
    members = lineup(sc, Path("out"))
    assert {(m.name, m.v_max) for m in members if m.name == "nmpc"} == {("nmpc", 5.0),
                                                                          ("nmpc", 10.0)}


def test_the_lineup_is_every_compared_controller_teacher_and_student(tmp_path: Path) -> None:
    sc = load_scenario(write_scenario(tmp_path / "s.yaml", students=[STUDENT],
                                      regions={"controllers": {"nmpc": {"v_max": [5.0]}}}))
    members = lineup(sc, tmp_path / "out")
    assert [(m.name, m.role) for m in members] == [
        ("lqr", "compared"), ("mpc", "teacher"), ("anfis", "student"), ("nmpc", "extra"),
        ("anfis", "student")]
    mpc = members[1]
    assert mpc.options["horizon"] == 40 and mpc.options["track_margin"] == 0.05
    assert not any(k.startswith("model.") or k == "actuator.v_max" for k in mpc.options)
    assert members[2].options == {"model": str(tmp_path / "out" / "model" / "v5.json")}
    assert members[2].taught_by == "mpc" and members[4].taught_by == "nmpc"
    assert members[4].claimed_phi == pytest.approx(math.radians(16.5))
    assert student_of(sc, tmp_path / "out", "dagger") == members[4]
    with pytest.raises(KeyError):
        student_of(sc, tmp_path, "nobody")


def test_the_regions_plant_is_the_scenarios() -> None:
    sc = load_scenario(ROOT / "scenarios" / "mpc_teacher.yaml")
    p = roa_plant(sc, 10.0)
    assert (p.v_max, p.track_limit, p.rate_hz, p.substeps) == (10.0, 0.5, 200.0, 5)
    assert p.track_end == pytest.approx(0.55)


@pytest.mark.parametrize("changes, match", [
    ({"realtime": {"student": "nobody"}}, "realtime.student: 'nobody'"),
    ({"realtime": {"student": "v5", "profile": "bench"}}, "realtime.profile"),
    ({"regions": {"map": {"n_phi": 1}}}, "regions.map.n_phi: 1 is out of range"),
    ({"regions": {"controllers": {"nmpc": {"params": {"horizon": 1}}}}}, "horizon"),
    ({"regions": {"controllers": {"nmcp": {}}}}, "did you mean 'nmpc'"),
    ({"swingup": {"params": {"bogus": 1}}}, "swingup.params.bogus: nmpc has no parameter 'bogus'"),
    ({"swingup": {"enabled": "yes"}}, "swingup.enabled: 'yes'"),
    ({"students": [STUDENT, STUDENT]}, "duplicate names"),
    ({"students": [{**STUDENT, "certificates": "cert"}]}, "certificates: 'cert'"),
    ({"timing": {"phi0_deg": -1}}, "timing.phi0_deg: -1 is out of range"),
])
def test_stage_mistakes_are_refused_with_the_key(tmp_path: Path, changes: dict, match: str
                                                 ) -> None:
    with pytest.raises(ScenarioError, match=match):
        load_scenario(write_scenario(tmp_path / "s.yaml", **changes))


def _trajectory(phis_deg: list[float], xs: list[float]) -> Trajectory:
    n = len(phis_deg)
    states = np.zeros((n, 4))
    states[:, 0] = xs
    states[:, 2] = math.pi + np.radians(phis_deg)
    t = np.arange(n, dtype=np.float64) * 0.5
    return Trajectory(t, states, np.zeros(n - 1), np.zeros(n - 1), np.zeros((n - 1, 2)))


def test_time_to_upright_is_when_the_pendulum_enters_the_band_for_good() -> None:
    # phi from upright, deg, every 0.5 s: out, in, out, in to the end (a swing-up that ends
    # at theta = 3 pi: 360 deg past upright counts as upright)
    tr = _trajectory([-180.0, 10.0, 40.0, 370.0, 365.0], [0.0] * 5)
    assert time_to_upright(tr, math.radians(15.0)) == 1.5
    assert time_to_upright(_trajectory([5.0, 5.0], [0.0, 0.0]), math.radians(15.0)) == 0.0
    assert time_to_upright(_trajectory([5.0, 90.0], [0.0, 0.0]), math.radians(15.0)) == math.inf


def test_the_realtime_summary_counts_ticks_misses_and_the_last_window() -> None:
    base = RealtimeResult("s", "m.json", 5.0, "ip02", 1000.0, 0.2, 3.0)
    crit = Criterion()

    def row(ticks: int, misses: int, phi: float, x: float) -> dict[str, str]:
        return {"ticks": str(ticks), "deadline_misses": str(misses), "fallen": "False",
                "tripped": "False", "max_abs_phi_deg_window": str(phi),
                "max_abs_x_m_window": str(x), "watchdog_trips": str(misses // 3)}
    rows = [(10.0, row(100, 1, 16.0, 0.1)), (11.0, row(1099, 3, 4.0, 0.3)),
            (12.0, row(2097, 6, 0.5, 0.02))]
    r = summarise(rows, base, crit)
    assert r.ticks == 1997 and r.deadline_misses == 5 and r.watchdog_trips == 2
    assert r.achieved_hz == pytest.approx(998.5) and r.miss_fraction == pytest.approx(5 / 1997)
    assert (r.max_phi_deg, r.last_phi_deg, r.max_x) == (16.0, 0.5, 0.3) and r.recovered
    rows[-1][1]["max_abs_phi_deg_window"] = "3.5"  # beyond 0.05 rad = 2.86 deg
    assert not summarise(rows, base, crit).recovered
    # a swing through the bottom that ends at the next upright counts, as in the regions
    rows[-1][1]["max_abs_phi_deg_window"] = "0.5"
    rows[1][1]["fallen"] = rows[2][1]["fallen"] = "True"
    through = summarise(rows, base, crit)
    assert through.recovered and through.fallen
    rows[2][1]["tripped"] = "True"
    assert not summarise(rows, base, crit).recovered
    assert "did not run" in summarise(rows[:1], base, crit).skipped


def test_the_realtime_plant_starts_held_at_the_claimed_angle(tmp_path: Path) -> None:
    sc = load_scenario(write_scenario(tmp_path / "s.yaml", realtime={"student": "v5"}))
    p = plant_params(sc, sc.stages.realtime, 5.0, 0.25)
    assert p["initial_state"] == [0.0, 0.0, math.pi + 0.25, 0.0]
    assert p["hold_until_command"] is True and p["actuator.v_max"] == 5.0
    assert (p["rate_hz"], p["substeps"], p["track_limit"]) == (1000.0, 1, 0.5)


def test_a_bisection_that_loses_a_start_below_a_recovered_one_names_the_band() -> None:
    def entry(points: tuple[tuple[float, bool], ...]) -> RegionEntry:
        from tsla_tools.analysis.roa.core import RoaPlant

        b = Bisection(max(p for p, ok in points if ok), 0.1, 1.6, points)
        return RegionEntry(Member("s", "anfis", 5.0, "student"),
                           RoaResult("anfis", RoaPlant(), {}, b))
    # 1.6 lost, 0 ok, 0.8 lost, 0.4 ok: an interval so far
    assert lost_band(entry(((1.6, False), (0.0, True), (0.8, False), (0.4, True)))) is None
    # 0.8 lost but 1.2 recovered above it
    band = lost_band(entry(((1.6, False), (0.0, True), (0.8, True), (1.2, True),
                            (1.4, False), (0.3, False))))
    assert band == (0.3, 1.2)


def test_the_shipped_scenarios_nmpc_is_the_teacher_of_the_dagger_preset_it_measures() -> None:
    from tsla_tools.teacher.dagger import PRESETS

    sc = load_scenario(ROOT / "scenarios" / "mpc_teacher.yaml")
    student, bench = sc.stages.students
    preset = PRESETS["swing"]
    assert (student.teacher, student.model) == (preset.teacher, "results-dagger/student.json")
    assert student.claimed_phi == pytest.approx(math.radians(26.0))
    assert student.certificates == ("results-dagger/cert26",)
    # the bench's student (make dagger-ip02) runs first in the realtime stage
    assert (bench.teacher, bench.model) == (preset.teacher, "results-dagger-ip02/student.json")
    assert bench.certificates == ("results-dagger-ip02/cert26",)
    assert sc.stages.realtime.students[0] == bench.name
    (nmpc,) = sc.stages.regions.controllers
    assert nmpc.name == preset.teacher and dict(nmpc.params) == preset.teacher_options
