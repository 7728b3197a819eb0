"""``tsla teacher`` writes the report section, its figures and study.json (offline stage 1)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from teacher_data import EPISODES, SCENARIO, write_scenario

from tsla_tools.analysis.strict_json import read_json
from tsla_tools.cli.main import main
from tsla_tools.teacher.records import StudyRecord

pytestmark = pytest.mark.slow


def test_the_command_writes_section_figures_and_record(tmp_path: Path) -> None:
    teacher = {**SCENARIO["teachers"][0],  # type: ignore[index]
               "episodes": [e for e in EPISODES if e["name"] in
                            ("phip2", "phin1", "xp1", "knockp", "mixed1", "held_mixed",
                             "held_phi")]}
    scenario = write_scenario(tmp_path / "s.yaml", teachers=[teacher],
                              training={"epochs": 3, "mfs": 2, "train": 1000, "check": 200},
                              comparison={"duration": 2.0, "bisection_steps": 2,
                                          "knock_max": 1.0},
                              regions={"phi_max_deg": 30, "steps": 1, "duration": 1.0,
                                       "map": {"phi_max_deg": 20, "n_phi": 2, "n_phidot": 1}},
                              timing={"duration": 0.2},
                              realtime={"student": "v5", "seconds": 1.0})
    out = tmp_path / "out"
    assert main(["teacher", str(scenario), "--out", str(out), "--offline",
                 "--no-realtime"]) == 0
    rec = StudyRecord.from_dict(read_json(out / "study.json"))  # type: ignore[arg-type]
    assert [c.controller for c in rec.teachers[0].controllers] == ["lqr", "mpc", "anfis"]
    assert rec.stage1_source == "on the offline loop" and rec.horizon == 40
    mpc = rec.teachers[0].result("mpc")
    assert mpc.compute.n > 0 and math.isfinite(mpc.roa_phi)
    text = (out / "teacher.md").read_text()
    for name in ("comparison", "trajectories", "coverage"):
        png = out / "figures" / f"teacher_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/teacher_{name}.png" in text
    assert "| ±5 V | MPC" in text and "held-out RMSE" in text
    # the stages: every controller's regions and decision time, the realtime one skipped
    st = rec.stages
    assert st is not None and st.regions is not None and st.realtime is None
    assert [e.member.name for e in st.regions.entries] == ["lqr", "mpc", "anfis"]
    assert [d.timing.n for d in st.timing] == [40, 40, 40]  # 0.2 s at 200 Hz, each
    for name in ("regions", "regions_map"):
        png = out / "figures" / f"teacher_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/teacher_{name}.png" in text
    assert "### Regions of attraction" in text and "### Time per decision" in text
    assert "teacher_swingup.png" not in text  # no swing-up section: no figure
    # a non-empty results directory is not overwritten silently
    assert main(["teacher", str(scenario), "--out", str(out), "--offline"]) == 2


def test_the_experiment_stage_puts_the_section_in_the_results(tmp_path: Path) -> None:
    """``tsla experiment --teacher``: the study lands in out/teacher and its section's figure
    links resolve from the experiment's results directory."""
    from tsla_tools.analysis.strict_json import Fields, jsonable
    from tsla_tools.experiment.teacher_stage import TeacherStage
    from tsla_tools.report.extras import ExtraSection

    def read_back(obj: object) -> object:
        return json.loads(json.dumps(jsonable(obj)))

    teacher = {**SCENARIO["teachers"][0],  # type: ignore[index]
               "episodes": [e for e in EPISODES if e["name"] in
                            ("phip2", "phin1", "xp1", "knockp", "held_mixed", "held_phi")]}
    scenario = write_scenario(tmp_path / "s.yaml", teachers=[teacher],
                              training={"epochs": 2, "mfs": 2, "train": 600, "check": 100},
                              comparison={"duration": 2.0, "bisection_steps": 2,
                                          "knock_max": 1.0})
    out = tmp_path / "results"
    out.mkdir()
    lines: list[str] = []
    section = TeacherStage.load(scenario, "offline").run(out, out / "model" / "anfis.json",
                                                          lines.append)
    assert section.name == "teacher" and lines
    links = [w.split("](")[1].rstrip(")") for w in section.markdown.split()
             if "](teacher/" in w]
    assert len(links) == 3
    for link in links:
        assert (out / link).read_bytes()[:4] == b"\x89PNG"
    again = ExtraSection.read(Fields(read_back(section.to_dict()), "extra"))
    assert again.to_dict() == read_back(section.to_dict())
    assert again.markdown == section.markdown
    rec = StudyRecord.from_dict(section.record)
    assert rec.teachers[0].result("mpc").compute.n > 0
