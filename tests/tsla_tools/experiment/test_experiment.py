"""The two-stage pipeline end to end on the graph: stage 1 bags -> ANFIS -> stage 2 runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from tsla_tools.errors import ToolError
from tsla_tools.experiment.runner import metrics_digest, run_experiment
from tsla_tools.report.metrics_file import ExperimentResult, read_metrics
from tsla_tools.training.records import read_training

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TINY = Path(__file__).resolve().parents[2] / "scenarios" / "tiny.yaml"


SWEEP = {"name": "tiny_sweep", "mode": "grid", "inertia": "rod",
         "parameters": {"model.pole_mass": {"scale": [0.5, 1.5], "count": 2},
                        "model.pole_length": {"scale": [0.5, 1.5], "count": 2}},
         "controllers": ["lqr"],
         "disturbance": {"impulse": {"target": "pole", "magnitude": 0.3, "width": 0.1,
                                     "time": 0.5}},
         "duration": 1.0, "track_limit": 1.0, "format": "csv"}


def beyond_scenario(folder: Path) -> Path:
    """tiny.yaml with the sections beyond the paper: the tests on ip02 (offline, one graph
    check), a 2 x 2 sweep with TS-LA, one small GIF per test."""
    folder.mkdir(parents=True)
    (folder / "sweep.yaml").write_text(yaml.safe_dump(SWEEP))
    data = yaml.safe_load(TINY.read_text())
    data["hardware_tests"] = {"profiles": ["ip02"], "graph_check": ["impulse_30/lqr"]}
    data["sweep"] = {"spec": "sweep.yaml"}
    data["animations"] = {"controller": "anfis", "seconds": 1.0, "fps": 5, "width": 160,
                          "height": 120}
    path = folder / "beyond.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_two_runs_agree_and_anfis_matches_its_teacher(tmp_path: Path) -> None:
    lines: list[str] = []
    beyond = beyond_scenario(tmp_path / "scenario")
    # the first with its test runs side by side (two workers, a ROS domain each), the
    # second one at a time: the same samples
    first = run_experiment(beyond, tmp_path / "a", progress=lines.append, jobs=2)
    second = run_experiment(TINY, tmp_path / "b", progress=lambda _l: None)
    # every file the two experiments wrote is inside their --out
    assert {p.relative_to(tmp_path).parts[0] for p in tmp_path.rglob("*")} == {
        "a", "b", "scenario"}
    # deterministic: lockstep graph, seeded disturbances, seeded data draw (the sections
    # beyond the paper leave the paper's runs as they are)
    assert metrics_digest(first) == metrics_digest(second)
    # progress was shown for every stage and run
    assert lines[0].startswith("[1/7] stage 1") and any(
        line.startswith("[7/7] ") for line in lines)
    assert any("epoch" in line for line in lines)
    assert any("run 2/2" in line for line in lines)
    assert any("2 at a time" in line for line in lines)
    _check_beyond(first, tmp_path / "a", lines)
    out = tmp_path / "a"
    for rel in ("report.md", "metrics.json", "model/anfis.json", "model/anfis_learning.png",
                "runs/impulse_30/lqr/metadata.yaml", "runs/impulse_30/anfis/metadata.yaml",
                "stage1/lqr_knocks_noise/metadata.yaml"):
        assert (out / rel).exists(), rel
    data = read_metrics(out / "metrics.json")  # read back through the record
    assert data == first
    json.loads((out / "metrics.json").read_text())  # strict JSON
    by = {(r.test, r.controller): r.metrics for r in data.runs}
    lqr, anfis = by[("impulse_30", "lqr")], by[("impulse_30", "anfis")]
    assert lqr is not None and anfis is not None
    assert anfis.response.verdict == "stable"
    for key in ("settling_time_s", "peak_phi_deg"):
        assert anfis.get(key) == pytest.approx(lqr.get(key), rel=0.02), key
    # the ANFIS learned the teacher: checking RMSE below 0.1 % of the command range
    assert data.training is not None and data.training.error_percent < 0.1
    assert data.training.excitation.identifiable
    assert data.training.sources[0].path == "stage1/lqr_knocks_noise"
    # the model file's metadata is the same training record
    assert read_training(out / "model" / "anfis.json").relative_to(out) == data.training


def test_existing_results_are_not_overwritten(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("user data")
    with pytest.raises(ToolError, match="was not written by tsla experiment"):
        run_experiment(TINY, tmp_path)
    assert (tmp_path / "keep.txt").read_text() == "user data"


def _check_beyond(m: ExperimentResult, out: Path, lines: list[str]) -> None:
    """The stages beyond the paper: ip02 re-runs with their graph check, sweep, GIFs."""
    (prof,) = m.profiles
    assert prof.profile == "ip02" and len(prof.runs) == 2
    (check,) = prof.checks
    assert (check.test, check.controller) == ("impulse_30", "lqr")
    assert (out / check.bag / "metadata.yaml").is_file()
    # the offline core is the graph: true states within rounding, the same metrics
    assert check.samples == 1001 and check.max_abs_state_difference <= 1e-9
    assert check.metrics_identical and check.graph_metrics.state_source == "true_state"
    assert any("graph check ip02 impulse_30/lqr" in line for line in lines)
    assert m.sweep is not None and m.sweep.summary.n_cases == 4
    assert [c.name for c in m.sweep.summary.controllers] == ["lqr", "anfis"]
    assert (out / "sweep" / "cases.csv").is_file()
    # one GIF per test, and one of the profile's graph check (its bag has true_state)
    assert [(a.test, a.label) for a in m.animations] == [
        ("impulse_30", "anfis, ideal"), ("impulse_30", "lqr, ip02 (graph)")]
    assert all((out / a.path).is_file() and a.frames == 6 for a in m.animations)
    text = (out / "report.md").read_text(encoding="utf-8")
    for heading in ("## The paper's tests on the `ip02` hardware profile",
                    "## Stability region over the sweep `tiny_sweep`",
                    "## Animations"):
        assert heading in text, heading
    assert read_metrics(out / "metrics.json") == m
    assert {"hardware", "sweep", "animations"} <= set(m.timings_s)
