"""What the report says a ``tsla dagger`` student was made by, read from its dagger.json."""

from __future__ import annotations

import json
from pathlib import Path

from tsla_tools.teacher.shortfall import _tried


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
