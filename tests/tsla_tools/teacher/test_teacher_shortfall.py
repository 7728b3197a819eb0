"""What the report says a ``tsla dagger`` student was made by, read from its dagger.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

from tsla_tools.analysis.roa import certify_report
from tsla_tools.analysis.roa.certify import Region, certify
from tsla_tools.analysis.roa.core import Criterion, RoaPlant
from tsla_tools.teacher.shortfall import _tried, certificates
from tsla_tools.teacher.stages import ExtraStudent


def test_a_screened_dagger_result_names_its_chosen_iteration_and_teacher_parameters(
        tmp_path: Path) -> None:
    record = {"config": {"teacher": "nmpc", "starts": [{}] * 24, "mix": 0.5, "epochs": 40,
                         "teacher_options": {"track_margin": 0.35, "recovery_margin": 0.05},
                         "screen_deg": [0.5 * k for k in range(1, 61)]},
              "iterations": [{"index": 0, "total_samples": 100, "screen_lost_deg": [5.0]},
                             {"index": 1, "total_samples": 300, "screen_lost_deg": []},
                             {"index": 2, "total_samples": 500,
                              "screen_lost_deg": [1.0, -1.0]}],
              "chosen": 1, "previous": None}
    (tmp_path / "dagger.json").write_text(json.dumps(record))
    text = _tried(tmp_path / "student.json")
    assert text.startswith(f"DAgger (3 iteration(s) in {tmp_path}, teacher nmpc, 24 starts")
    assert "500 labelled states aggregated" in text
    assert "(recovery_margin 0.05, track_margin 0.35)" in text
    assert "iteration 1's, the fewest losses (0 of 120) on a screen from rest up to 30 deg" in text


def test_a_result_without_a_screen_or_a_record_says_no_more_than_it_knows(
        tmp_path: Path) -> None:
    assert _tried(tmp_path / "student.json") == ""
    record = {"config": {"teacher": "nmpc", "starts": [{}], "mix": 0.0, "epochs": 3},
              "iterations": [{"index": 0, "total_samples": 10}], "previous": "old"}
    (tmp_path / "dagger.json").write_text(json.dumps(record))
    assert _tried(tmp_path / "student.json") == (
        f"DAgger (1 iteration(s) in {tmp_path}, teacher nmpc, 1 starts, mix 0, 3 epochs each; "
        "10 labelled states aggregated; continuing old)")


def test_a_quoted_certificate_names_the_plant_of_its_trials(tmp_path: Path) -> None:
    """The report's quote of a ``tsla roa certify`` folder says at which rate and with
    which sensing its trials ran (a certificate holds for that plant only)."""
    for folder, plant in (("exact", RoaPlant()),
                          ("ip02", RoaPlant(rate_hz=500.0, substeps=2, hardware="ip02"))):
        cert = certify("lqr", Region(math.radians(5.0), 0.0), 2, 1, plant=plant,
                       criterion=Criterion(duration=1.0))
        certify_report.write(cert, tmp_path / folder)
    student = ExtraStudent("s", "s.json", "nmpc", 5.0, None,
                           (str(tmp_path / "exact"), str(tmp_path / "ip02"), "missing"))
    notes, lines = certificates([student], {"s": "key"})
    assert [n.plant for n in notes] == [
        "200 Hz, exact sensors", "500 Hz, the ip02 hardware profile (encoders, filtered "
        "velocities, DAC, a tick of command delay, dry friction)"]
    assert [n.successes for n in notes] == [2, 2] and notes[0].key == "key"
    assert len(lines) == 1 and "certificate missing of s: not read" in lines[0]
