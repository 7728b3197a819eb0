"""The stages' records round-trip through strict JSON, alone and inside study.json, and the
report states their numbers (hand-made records)."""

from __future__ import annotations

import dataclasses
import json
import math

from test_teacher_records import record as study_record

from tsla_tools.analysis.roa.core import Bisection, Criterion, RoaPlant
from tsla_tools.analysis.roa.study import RoaResult, Timing
from tsla_tools.analysis.strict_json import jsonable
from tsla_tools.teacher.lineup import Member
from tsla_tools.teacher.realtime import RealtimeResult
from tsla_tools.teacher.records import StudyRecord
from tsla_tools.teacher.regions import RegionEntry, RegionsRecord
from tsla_tools.teacher.report import section
from tsla_tools.teacher.shortfall import CertificateNote, StudentShape
from tsla_tools.teacher.stage_run import StagesRecord
from tsla_tools.teacher.swingup import SwingupResult
from tsla_tools.teacher.timing import DecisionTime

NMPC = Member("NMPC", "nmpc", 5.0, "extra", {"track_margin": 0.2})
DAGGER = Member("ANFIS dagger (NMPC-trained)", "anfis", 5.0, "student",
                {"model": "d/student.json"}, "nmpc", math.radians(16.5))
PLANT = RoaPlant(v_max=5.0)


def _entry(m: Member, points: tuple[tuple[float, bool], ...], cells: tuple[float, ...]
           ) -> RegionEntry:
    ok = [p for p, good in points if good]
    b = Bisection(max(ok) if ok else None, 0.05, 1.6, points)
    return RegionEntry(m, RoaResult(m.name, PLANT, dict(m.options), b, (0.0, 0.5, 1.0),
                                    (0.0,), (cells,), Timing(10, 1e-5, 2e-5, 3e-5), 12.0))


def stages() -> StagesRecord:
    regions = RegionsRecord(Criterion(), 6, (
        _entry(NMPC, ((1.6, True),), (1.0, 1.0, 1.0)),
        _entry(DAGGER, ((1.6, False), (0.0, True), (0.8, True), (1.2, False), (1.0, True),
                        (0.3, False)), (1.0, 0.0, 1.0))),
        ("ANFIS other @ ±5 V: skipped, its model x does not exist",))
    timing = (DecisionTime(NMPC, 0.17, 2.0, Timing(400, 0.0175, 0.035, 0.08), 1.2),
              DecisionTime(DAGGER, 0.17, 2.0, Timing(400, 1.75e-5, 3e-5, 9e-5), 1.3))
    rt = RealtimeResult(DAGGER.label, "d/student.json", 5.0, "ip02", 1000.0,
                        math.radians(16.5), 10.0, 999.4, 9994, 4, 16.6, 0.3, 0.12,
                        recovered=True)
    sw = SwingupResult("nmpc", {"track_margin": 0.2, "interval": 0.1}, 5.0, 8.0,
                       math.radians(15.0), 2.92, 0.285, -math.pi, "theta = -3.142 rad", 5.0,
                       0.3, 40.0)
    shape = StudentShape(DAGGER.key, 32, ("x", "xdot", "sin_phi", "cos_phi", "phidot"), 2,
                         "DAgger (4 iterations)")
    cert = CertificateNote(DAGGER.key, "cert30", math.radians(30.0), 0.0, 1000, 969, 0.01,
                           0.921, "1000 Hz, the ip02 hardware profile")
    return StagesRecord(regions, timing, rt, sw, (shape,), (cert,), ("a note",))


def _through_json(obj: object) -> object:
    return json.loads(json.dumps(jsonable(obj), allow_nan=False))


def test_the_stages_record_round_trips_through_strict_json() -> None:
    rec = stages()
    again = StagesRecord.from_dict(_through_json(rec.to_dict()))
    assert jsonable(again.to_dict()) == jsonable(rec.to_dict())
    assert again.realtime == rec.realtime and again.swingup == rec.swingup
    assert again.students == rec.students and again.certificates == rec.certificates
    assert again.regions is not None and again.regions.entries[1].member == DAGGER
    assert rec.realtime is not None
    empty = StagesRecord(realtime=dataclasses.replace(rec.realtime, achieved_hz=math.nan,
                                                      skipped="no ROS"))
    back = StagesRecord.from_dict(_through_json(empty.to_dict()))
    assert back.realtime is not None and math.isnan(back.realtime.achieved_hz)
    assert back.regions is None and back.swingup is None


def test_a_swing_up_that_never_comes_up_round_trips_as_infinity() -> None:
    came_up = stages().swingup
    assert came_up is not None
    sw = dataclasses.replace(came_up, time_to_upright=math.inf)
    back = SwingupResult.from_dict(_through_json(sw.to_dict()))
    assert back == sw and not back.upright and not back.within_bound


def test_the_study_record_carries_the_stages_through_study_json() -> None:
    rec = dataclasses.replace(study_record(), stages=stages())
    back = StudyRecord.from_dict(_through_json(rec.to_dict()))  # type: ignore[arg-type]
    assert jsonable(back.to_dict()) == jsonable(rec.to_dict())
    old = study_record().to_dict()
    del old["stages"]  # a study.json written before the stages
    assert StudyRecord.from_dict(_through_json(old)).stages is None  # type: ignore[arg-type]


def test_the_section_states_the_stages_numbers() -> None:
    rec = dataclasses.replace(study_record(), stages=stages())
    text = section(rec, {"regions": "figures/r.png", "regions_map": "figures/m.png",
                         "swingup": "figures/s.png"})
    assert "| NMPC | 91.7 | 3/3 |" in text  # 1.6 rad, every map cell
    assert "| ANFIS dagger (NMPC-trained) | 57.3 | 2/3 |" in text  # its bisection: 1.0 rad
    assert "| NMPC | ±5 V | 400 | 17.50 ms | 35.00 ms | 80.00 ms | **no** | 1.2 |" in text
    assert "999.4 Hz achieved, 4 deadline misses in 9994 ticks (0.040 %), 0 watchdog" in text
    assert "the NMPC at ±5 V: p99 decision time 35.0 ms" in text and "recovered." in text
    assert "at 2.92 s, peak |x| 0.285 m" in text and "within the bound's figures" in text
    # the shortfall: the bisection lost 17.2 deg below the recovered 57.3 deg
    assert "lost 17.2° and recovered 57.3° above it" in text
    assert "32 first-order rules over (x, xdot, sin_phi, cos_phi, phidot)" in text
    assert "48 rules" in text and "243" in text  # one more MF on one input; on all five
    assert ("on the plant at 1000 Hz, the ip02 hardware profile: 969 of 1000 recovered, "
            "Hoeffding lower bound 0.921 at 99 %") in text
    assert "1000× faster than the NMPC" in text  # 17.5 ms / 17.5 us
    for fig in ("figures/r.png", "figures/m.png", "figures/s.png"):
        assert f"]({fig})" in text
    assert "skipped, its model x does not exist" in text and "- a note" in text
