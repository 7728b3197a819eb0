"""metrics.json, figures and report.md on a small synthetic results tree.

The tree: 4 controllers x 2 tests (impulse_10, noise), 2.5 s bags at 100 Hz. LQR and
TS-LA respond with the same damped sine (TS-LA 0.5 % larger), PID with the cart drifting,
PI diverging. The training and robustness records are produced by the real trainer and
the real study (on a tiny case set), as the experiment produces them.
"""

from __future__ import annotations

import json
import math
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bags import DT, write_run_bag

from tsla_tools.analysis import robustness as rb
from tsla_tools.analysis.strict_json import read_json
from tsla_tools.errors import RecordError
from tsla_tools.experiment.scenario import parse_scenario
from tsla_tools.report.extras import ExtraSection
from tsla_tools.report.fmt import fmt
from tsla_tools.report.markdown import write_report
from tsla_tools.report.metrics_file import (
    ExperimentResult,
    build_metrics,
    read_metrics,
    write_metrics,
)
from tsla_tools.report.summary import split_test
from tsla_tools.training.data import Dataset, SourceStats
from tsla_tools.training.records import TrainingSummary
from tsla_tools.training.trainer import train_from_dataset

N = 250
T_ON = 0.5


def _traj(kind: str, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(N) * DT
    tau = np.clip(t - T_ON, 0.0, None)
    on = t >= T_ON
    rng = np.random.default_rng(seed)
    if kind == "pi":
        phi = np.where(on, math.radians(1.0) * (np.exp(4.0 * tau) - 1.0), 0.0)
        x = np.where(on, 0.1 * tau, 0.0)
    else:
        amp = {"lqr": 3.0, "anfis": 3.015, "pid": 4.0}[kind]
        phi = np.where(on, math.radians(amp) * np.exp(-3.0 * tau) * np.sin(9.0 * tau), 0.0)
        if kind == "pid":
            x = np.where(on, 0.4 * tau, 0.0)
        else:
            x = np.where(on, 0.05 * np.exp(-1.5 * tau) * np.sin(3.0 * tau), 0.0)
    if kind in ("pi", "pid"):
        phi = phi + 1e-4 * rng.standard_normal(N) * on
    states = np.column_stack([x, np.gradient(x, t), phi + math.pi, np.gradient(phi, t)])
    effort = 40.0 * phi + 5.0 * states[:, 3] - 10.0 * x
    return t, states, effort


RAW: dict[str, Any] = {
    "name": "synthetic", "controllers": ["pi", "pid", "lqr", "anfis"],
    "plant": {"rate_hz": 100.0, "actuator.kind": "ideal"},
    "stage1": [{"name": "lqr_run", "duration": 2.5,
                "impulse": {"target": "cart", "magnitude": 10.0, "width": 0.1,
                            "times": [T_ON]}}],
    "training": {"epochs": 5, "train": 200, "check": 40},
    "tests": {"impulse": {"target": "cart", "time": T_ON, "width": 0.1, "magnitudes": [10],
                          "unit": 1.0, "duration": 2.5},
              "noise": {"target": "cart", "power": 0.01, "ts": 0.1, "seed": 23341,
                        "duration": 2.5}},
}
SCENARIO = parse_scenario(RAW, "test scenario")


def _training(root: Path) -> TrainingSummary:
    """A real training record: the trainer on an LQR-like law (what stage 2 returns)."""
    rng = np.random.default_rng(7)
    X = rng.uniform([-0.1, -0.5, -0.1, -0.7], [0.1, 0.5, 0.1, 0.7], size=(300, 4))
    y = -X @ np.array([-34.641, -20.726, 67.034, 13.088])
    data = Dataset(X, y, ("x", "xdot", "phi", "phidot"), "force",
                   (SourceStats(str(root / "stage1" / "lqr_run"), "bag", 300),), "bag")
    return train_from_dataset(data, root / "model" / "anfis.json", epochs=5, n_train=200,
                              n_check=40, teacher="lqr", trained_by="tsla experiment",
                              plot=False).relative_to(root)


def _robustness() -> rb.RobustnessRecord:
    """A real study on a tiny case set (and the graph re-run record the experiment adds)."""
    cases = [c for c in rb.DEFAULT_CASES if c.name in ("nominal", "motor_5V", "delay_2")]
    study = rb.run_study({"lqr": rb.lqr_factory(), "pid": rb.pid_factory()}, cases,
                         duration=3.0)
    n = round(3.0 * study.rate_hz) + 1
    return rb.RobustnessRecord(study, (rb.GraphCheck("nominal", "lqr", n, 3.2e-12, 4.5),), 0.7)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("results")
    for i, ctrl in enumerate(("pi", "pid", "lqr", "anfis")):
        for test in ("impulse_10", "noise"):
            t, states, effort = _traj(ctrl, i)
            dist = ([(T_ON, 10.0, 0.0), (T_ON + 0.1, 0.0, 0.0)] if test.startswith("impulse")
                    else [(T_ON + k * 0.1, 0.3 * math.sin(k + 1.0), 0.0) for k in range(15)])
            write_run_bag(root / "runs" / test / ctrl, t, states, effort, disturbance=dist,
                          tripped_at=None)
    return root


SWEEP = {"name": "tiny_sweep", "mode": "grid", "inertia": "rod",
         "parameters": {"model.pole_mass": {"scale": [0.5, 1.5], "count": 3},
                        "model.pole_length": {"scale": [0.5, 1.5], "count": 3}},
         "controllers": ["lqr", "pid"],
         "disturbance": {"impulse": {"target": "pole", "magnitude": 0.3, "width": 0.1,
                                     "time": 0.5}},
         "duration": 2.0, "track_limit": 1.0, "format": "csv"}


def _beyond(root: Path) -> tuple[tuple[Any, ...], Any, tuple[Any, ...]]:
    """The records of the stages beyond the paper, produced by the real stages: the tests on
    ip02 (offline core, at 200 Hz: ip02's 50 Hz velocity filter needs it), a 3 x 3 sweep with
    TS-LA, and one small GIF per test."""
    import yaml

    from tsla_tools.experiment.beyond_stages import animation_stage, hardware_stage, sweep_stage

    (root / "sweep_spec.yaml").write_text(yaml.safe_dump(SWEEP))
    data = {**RAW, "plant": {"rate_hz": 200.0, "actuator.kind": "ideal"},
            "hardware_tests": {"profiles": ["ip02"]},
            "sweep": {"spec": str(root / "sweep_spec.yaml")},
            "animations": {"controller": "anfis", "before": 0.2, "seconds": 0.5, "fps": 10,
                           "width": 160, "height": 120}}
    scenario = parse_scenario(data, "beyond scenario")
    quiet = lambda _m: None  # noqa: E731
    profiles = hardware_stage(root, scenario, None, quiet)  # type: ignore[arg-type]
    sweep = sweep_stage(root, scenario, quiet)
    return profiles, sweep, animation_stage(root, scenario, profiles, quiet)


EXTRA = ExtraSection("teacher", "## MPC teacher\n\nThe MPC costs 12.5 % less.\n",
                     {"cost_saving_percent": 12.5})


@pytest.fixture(scope="module")
def produced(results: Path) -> tuple[ExperimentResult, Path, Path]:
    training = _training(results)
    profiles, sweep, animations = _beyond(results)
    metrics = build_metrics(results, SCENARIO, training, _robustness(),
                            command="tsla experiment --scenario test.yaml", profiles=profiles,
                            sweep=sweep, animations=animations, extra_sections=(EXTRA,))
    mpath = write_metrics(results / "metrics.json", metrics)
    report = write_report(results, metrics)
    return metrics, mpath, report


def test_split_test() -> None:
    assert split_test("impulse_10") == ("impulse", "10")
    assert split_test("noise") == ("noise", None)


def _strict(text: str) -> Any:
    def bad(name: str) -> Any:
        raise ValueError(f"non-strict JSON constant {name}")
    return json.loads(text, parse_constant=bad)


@pytest.mark.slow
def test_metrics_json_schema(produced: tuple[ExperimentResult, Path, Path]) -> None:
    metrics, mpath, _ = produced
    data = _strict(mpath.read_text(encoding="utf-8"))
    assert data["schema"] == "tsla-metrics/2"
    for key in ("scenario", "definitions", "runs", "summary", "paper", "training",
                "robustness", "comparisons", "encoding", "errata", "produced_by", "timings_s"):
        assert key in data, key
    assert len(data["runs"]) == 8
    assert {(r["test"], r["controller"]) for r in data["runs"]} == {
        (t, c) for t in ("impulse_10", "noise") for c in ("pi", "pid", "lqr", "anfis")}
    assert all(not Path(r["bag"]).is_absolute() for r in data["runs"])
    imp = data["summary"]["impulse"]
    assert imp["pi"]["verdict"] == "diverged"
    assert imp["pid"]["ss_error_x_m"] == "inf" and imp["pid"]["verdict"] == "stable"
    assert imp["lqr"]["per_magnitude"]["10"]["peak_phi_deg"] == pytest.approx(
        imp["lqr"]["peak_phi_deg"])
    assert imp["anfis"]["t0_s"] == pytest.approx(T_ON)
    vs = data["comparisons"]["anfis_vs_lqr"]
    assert vs["metrics"]["peak_phi_deg"]["rel_diff_percent"] == pytest.approx(0.5, abs=0.1)
    assert vs["all_within"] is True
    claims = {c["id"]: c for c in data["comparisons"]["paper_claims"]}
    assert claims["settling_pid"]["paper_table_percent"] == pytest.approx(22.0)
    assert claims["noise_xdot_pi"]["paper_table_percent"] == pytest.approx(95.25)
    assert data["paper"]["table4_impulse"]["pid"]["ss_error_x_m"] == "inf"
    assert data["errata"]["pi_routh"]["stable"] is False
    assert data["errata"]["pi_routh"]["ki_max"] == pytest.approx(4.68, abs=0.05)
    assert data["training"]["model"] == "model/anfis.json"  # relative to the results tree
    assert data["robustness"]["schema"] == "tsla-robustness/1"
    assert [c["name"] for c in data["robustness"]["cases"]] == ["nominal", "motor_5V",
                                                                  "delay_2"]
    assert metrics.summary.value("impulse", "pid", "ss_error_x_m") == math.inf


@pytest.mark.slow
def test_metrics_json_round_trips_through_the_record(
        produced: tuple[ExperimentResult, Path, Path], tmp_path: Path) -> None:
    metrics, mpath, _ = produced
    back = read_metrics(mpath)
    assert back == metrics  # runs, scenario, training, robustness: every record
    assert back.summary.value("impulse", "pid", "ss_error_x_m") == math.inf
    assert back.training == metrics.training and back.robustness == metrics.robustness
    assert back.to_dict() == metrics.to_dict()
    # a file whose stored summary disagrees with its runs is refused, naming the key
    data = read_json(mpath)
    assert isinstance(data, dict)
    data["summary"]["impulse"]["lqr"]["peak_phi_deg"] = 1.0
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(data))
    with pytest.raises(RecordError, match="summary: does not match"):
        read_metrics(edited)
    data = read_json(mpath)
    assert isinstance(data, dict)
    data["runs"][0]["metrics"]["peak_phi_deg"] = "large"
    edited.write_text(json.dumps(data))
    with pytest.raises(RecordError, match=r"runs\[0\]\.metrics\.peak_phi_deg: expected a "
                                          "number"):
        read_metrics(edited)


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@pytest.mark.slow
def test_report_sections_and_figures(produced: tuple[ExperimentResult, Path, Path]) -> None:
    _, _, report = produced
    text = report.read_text(encoding="utf-8")
    for heading in ("# TS-LA reproduction", "## Scenario", "## ANFIS training",
                    "## Impulse test", "## White-noise test", "## Metric definitions",
                    "## Errata", "## Figures", "## Robustness", "## Conclusion",
                    "## The paper's relative claims"):
        assert heading in text, heading
    assert "tsla experiment --scenario test.yaml" in text
    assert "| metric | PI | PID | LQR | TS-LA | paper PI | paper PID | paper TS-LA |" in text
    assert "∞" in text and "diverged" in text
    assert "Routh" in text and "0.006" in text
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(links) >= 8 + 2 + 1
    gifs = [link for link in links if link.endswith(".gif")]
    assert len(gifs) == 2  # one animation per test
    for link in links:
        png = report.parent / link
        assert png.is_file(), link
        if link in gifs:
            head = png.read_bytes()[:10]
            assert head[:6] == b"GIF89a", link
            assert struct.unpack("<HH", head[6:10]) == (160, 120), link
            continue
        w, h = _png_size(png)
        assert w >= 600 and h >= 400 and png.stat().st_size > 20_000, link
    assert (report.parent / "figures" / "impulse_10_overlay.png").is_file()
    assert (report.parent / "figures" / "learning_curve.png").is_file()
    # the robustness section is the real study's table and the graph re-run
    rob = text.split("## Robustness")[1].split("## The paper's tests on")[0]
    assert "| case | lqr | pid |" in rob and "| nominal | stable, Ts " in rob
    assert "| delay_2 |" in rob and "| motor_5V |" in rob
    assert "Graph re-runs" in rob and "3.20e-12" in rob


@pytest.mark.slow
def test_sections_beyond_the_paper(produced: tuple[ExperimentResult, Path, Path]) -> None:
    import csv

    metrics, mpath, report = produced
    text = report.read_text(encoding="utf-8")
    data = _strict(mpath.read_text(encoding="utf-8"))
    for key in ("profiles", "profile_comparisons", "sweep", "animations", "extra_sections"):
        assert data[key], key
    # the tests on ip02, a second table per family beside the ideal one
    hw = text.split("## The paper's tests on the `ip02` hardware profile")[1]
    hw = hw.split("## Stability region")[0]
    assert "### Impulse test on `ip02`" in hw and "### White-noise test on `ip02`" in hw
    assert hw.count("| metric | PI | PID | LQR | TS-LA |") == 2
    assert "`actuator.kind` | dc_motor" in hw and "true state" in hw
    prof, cmp = metrics.profiles[0], metrics.profile_comparisons[0]
    assert prof.runner == "offline" and len(prof.runs) == 8
    assert all(r.bag is None and r.metrics is not None and r.metrics.state_source ==
               "true_state" for r in prof.runs)
    # the change from ideal, recomputed here from the two summaries
    n = 0
    for fam, ctrls in cmp.changes.items():
        for ctrl, changes in ctrls.items():
            for key, ch in changes.items():
                a, b = metrics.summary.value(fam, ctrl, key), prof.summary.value(fam, ctrl, key)
                assert (ch.ideal, ch.profile) == (a, b)
                if isinstance(a, float) and isinstance(b, float) and math.isfinite(a + b) \
                        and a != 0:
                    assert ch.change_percent == pytest.approx(100 * (b - a) / a)
                    n += 1
    assert n > 5
    stable_everywhere = {c for c in ("pi", "pid", "lqr", "anfis") if all(
        r.metrics is not None and r.metrics.response.verdict == "stable"
        for r in prof.runs if r.controller == c)}
    assert set(cmp.survivors) == stable_everywhere and "lqr" in stable_everywhere
    assert "survive the realistic loop" in hw
    # the sweep, its comparison recomputed from the case table
    sw = metrics.sweep
    assert sw is not None
    with open(report.parent / "sweep" / "cases.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    stable = {c: sum(1 for r in rows if r["controller"] == c and r["verdict"] == "stable")
              for c in ("lqr", "pid", "anfis")}
    assert len(rows) == 27
    for v in sw.versus():
        assert (v.tsla_stable, v.other_stable, v.cases) == (stable["anfis"],
                                                            stable[v.controller], 9)
        want = ("larger" if stable["anfis"] > stable[v.controller] else "equal"
                if stable["anfis"] == stable[v.controller] else "smaller")
        assert v.relation == want
        same = sum(1 for a in rows for b in rows if a["case"] == b["case"] and
                   a["controller"] == "anfis" and b["controller"] == v.controller and
                   a["verdict"] == b["verdict"])
        assert v.same_verdict == same
    assert "TS-LA's stable region is" in text and "sweep/figures/" in text
    # one GIF per test; an extra study's slot: the extra section and its record
    assert [a.test for a in metrics.animations] == ["impulse_10", "noise"]
    assert all(a.frames == 6 and (report.parent / a.path).is_file() for a in metrics.animations)
    assert "## MPC teacher" in text.split("## Conclusion")[0]
    assert data["extra_sections"][0]["record"] == {"cost_saving_percent": 12.5}
    assert "LQR is stable on `ip02`" in text.split("## Conclusion")[1]


REFERENCE = re.compile(r"(?:Tables?|Figs?\.|eq\.|section)\s*[0-9][0-9.,–\- ]*")
NUMBER = re.compile(r"(?<![\w.])−?-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _json_numbers(obj: Any, out: list[float], tokens: set[str]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            tokens.update(NUMBER.findall(str(k)))
            _json_numbers(v, out, tokens)
    elif isinstance(obj, list):
        for v in obj:
            _json_numbers(v, out, tokens)
    elif isinstance(obj, bool) or obj is None:
        return
    elif isinstance(obj, (int, float)):
        out.append(float(obj))
    elif isinstance(obj, str):
        tokens.update(NUMBER.findall(obj))


def _traceable(token: str, numbers: list[float], tokens: set[str]) -> bool:
    """Documented rounding: the token is some JSON number rounded to the printed digits."""
    if token in tokens:
        return True
    value = float(token.replace("−", "-"))
    if "e" in token:
        mant = token.split("e")[0]
        dec = len(mant.split(".")[1]) if "." in mant else 0
        return any(n != 0 and fmt(n) == token for n in numbers) or any(
            abs(n - value) <= 0.5 * 10 ** (-dec) * abs(value) for n in numbers)
    dec = len(token.split(".")[1]) if "." in token else 0
    tol = 0.5 * 10 ** (-dec) * (1 + 1e-9) + 1e-12
    return any(abs(n - value) <= tol for n in numbers)


@pytest.mark.slow
def test_report_numbers_traceable(produced: tuple[ExperimentResult, Path, Path]) -> None:
    _, mpath, report = produced
    data = _strict(mpath.read_text(encoding="utf-8"))
    numbers: list[float] = []
    tokens: set[str] = set()
    _json_numbers(data, numbers, tokens)
    text = report.read_text(encoding="utf-8")
    text = re.sub(r"!\[[^\]]*\]\([^)]*\)", "", text)  # figure links (file names)
    text = re.sub(r"`[^`]*`", "", text)  # code spans: commands, keys, paths
    text = REFERENCE.sub("", text)  # the paper's table/figure/equation numbers
    found = NUMBER.findall(text)
    assert len(found) > 100
    missing = sorted({tok for tok in found if not _traceable(tok, numbers, tokens)})
    assert not missing, f"numbers in report.md not in metrics.json: {missing}"


@pytest.mark.slow
def test_report_without_figures_or_optional_parts(results: Path, tmp_path: Path) -> None:
    metrics = build_metrics(results)
    out = write_report(results, metrics, figures=False)
    text = out.read_text(encoding="utf-8")
    assert "No training record was passed in." in text
    assert "## Robustness" not in text and "## Conclusion" in text
    write_metrics(tmp_path / "m.json", metrics)
    _strict((tmp_path / "m.json").read_text(encoding="utf-8"))
