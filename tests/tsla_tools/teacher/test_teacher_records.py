"""study.json round trip and the report section built from a record (hand-made numbers)."""

from __future__ import annotations

import json
import math

from tsla_controllers.mpc import SolveTiming
from tsla_tools.analysis.strict_json import jsonable
from tsla_tools.teacher.records import (
    ControllerResult,
    Coverage,
    InputRange,
    StudentRecord,
    StudyRecord,
    TeacherResult,
)
from tsla_tools.teacher.report import comparison_table, section


def record() -> StudyRecord:
    cov = Coverage(1000, tuple(InputRange(n, -0.4, -0.2, 0.2, 0.4)
                               for n in ("x", "xdot", "phi", "phidot")), 0.2, 0.3)
    st = StudentRecord("model/v5.json", 16, 2, 800, 100, 0.2, 0.3, 2.0, ("held",), 400, 0.5,
                       3.0, (-8.6, 8.6), 1.5)
    fast = SolveTiming(100, 2e-6, 3e-6, 5e-6, 9e-6)
    slow = SolveTiming(50, 4e-4, 2e-3, 8e-3, 2e-2)
    ctrl = (ControllerResult("lqr", 0.32, 0.41, 0.5, 10.0, 5.0, fast),
            ControllerResult("mpc", 0.33, 0.45, 0.6, 9.0, 4.0, slow, fallbacks=2),
            ControllerResult("anfis", 0.30, 0.43, 0.55, math.inf, 4.5, fast))
    t = TeacherResult("v5", 5.0, ("stage1/v5/a",), cov, st, ctrl, 0.0)
    return StudyRecord("s", 200.0, 100, 0.5, (t,), {"cost": "J = ..."},
                       {"stage1": 10.0, "training": 2.0, "comparison": 30.0}, (1.0, 2.0),
                       "on the offline loop")


def test_study_record_round_trips_through_strict_json() -> None:
    rec = record()
    text = json.dumps(jsonable(rec.to_dict()), allow_nan=False)
    assert StudyRecord.from_dict(json.loads(text)) == rec


def test_section_states_the_numbers_and_the_realtime_verdict() -> None:
    rec = record()
    table = comparison_table(rec)
    assert "| ±5 V | MPC (2 LQR fallbacks) | 18.9 |" in table  # 0.33 rad = 18.9 deg
    assert "**no** |" in table.splitlines()[3]  # MPC: p99 8 ms > 1 ms
    assert table.splitlines()[2].endswith("| yes |")  # LQR: p99 5 us
    text = section(rec, {"comparison": "figures/teacher_comparison.png"})
    assert text.startswith("## ") and "![" in text and "figures/teacher_comparison.png" in text
    assert "∞ (not recovered)" in text  # the ANFIS's cost case 1
    assert "91 % of MPC's" in text  # 0.30 / 0.33 along phi
    assert "does not fit" in text and "J = ..." in text
