"""The scenario schema: every problem at once, with its key path, before anything runs."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from tsla_plant.config import PlantConfig
from tsla_tools.cli.main import main
from tsla_tools.errors import ScenarioError, SchemaError, ToolError
from tsla_tools.experiment.lockstep import inside
from tsla_tools.experiment.runner import run_experiment
from tsla_tools.experiment.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[3]
TINY = ROOT / "tests" / "scenarios" / "tiny.yaml"
PAPER = ROOT / "scenarios" / "paper.yaml"


def base() -> dict[str, object]:
    """tiny.yaml as a dict, to edit."""
    data = yaml.safe_load(TINY.read_text())
    assert isinstance(data, dict)
    return data


def write(tmp_path: Path, data: object, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return p


def problems(tmp_path: Path, data: object) -> list[str]:
    with pytest.raises(SchemaError) as exc:
        load_scenario(write(tmp_path, data))
    return [f"{path}: {msg}" if path else msg for path, msg in exc.value.problems]


def edit(path: str, value: object, delete: bool = False) -> dict[str, object]:
    """tiny.yaml with ``path`` (dotted, ``[i]`` for list items) set or deleted."""
    data = base()
    node: object = data
    if path.startswith("plant."):  # plant parameters are flat names with dots
        keys: list[str | int] = ["plant", path.removeprefix("plant.")]
    else:
        keys = [int(k) if k.isdigit() else k for k in path.replace("[", ".").replace("]", "")
                .split(".")]
    for k in keys[:-1]:
        node = node[k]  # type: ignore[index]
    if delete:
        del node[keys[-1]]  # type: ignore[attr-defined]
    else:
        node[keys[-1]] = value  # type: ignore[index]
    return data


CASES = [
    # (key path, value or DELETE, expected message, with its key path)
    ("tests.impulse.width", "DELETE", "tests.impulse.width: missing"),
    ("training.epochs", "many", "training.epochs: 'many' is not an integer"),
    ("training.epochs", 5.0, "training.epochs: 5.0 is not an integer"),
    ("training.epochs", 0, "training.epochs: 0 is out of range"),
    ("training.mf", "gbell", "training.mf: 'gbell' is not one of gbellmf, gaussmf, trimf "
                             "(did you mean 'gbellmf'?)"),
    ("controllers", 5, "controllers: expected a non-empty list of controller names"),
    ("controllers", ["lqr", "fuzzy"], "controllers[1]: 'fuzzy' is not one of pi, pid, lqr, "
                                      "anfis"),
    ("controllers", ["lqr", "lqr"], "controllers[1]: 'lqr' is listed twice"),
    ("trainig", {"epochs": 3}, "trainig: unknown key (did you mean 'training'?)"),
    ("tests.impuls", {"target": "pole"}, "tests.impuls: unknown key (did you mean 'impulse'?)"),
    ("tests.impulse.magnitude", [30], "tests.impulse.magnitude: unknown key (did you mean "
                                      "'magnitudes'?)"),
    ("stage1[0].duration", "1e12", "stage1[0].duration: 1e12 is out of range; "
                                   "use 0 < value <= 3600 [s]"),
    ("stage1[0].duration", math.nan, "stage1[0].duration: NaN is not allowed"),
    ("stage1[0].duration", math.inf, "stage1[0].duration: inf is out of range"),
    ("stage1[0].duration", True, "stage1[0].duration: True is not a number"),
    ("stage1[0].duration", "5", "stage1[0].duration: '5' is not a number"),
    ("tests.impulse.time", 40.0, "tests.impulse.time: 40.0 is out of range; use 0 <= value "
                                 "< 5 [s, inside the run]"),
    ("tests.impulse.magnitudes", [10, 10.0], "tests.impulse.magnitudes[1]: 10 repeats an "
                                             "earlier magnitude (test 'impulse_10')"),
    ("tests.impulse.magnitudes", [], "tests.impulse.magnitudes: needs at least 1 value"),
    ("tests.impulse.target", "hinge", "tests.impulse.target: 'hinge' is not one of pole, cart"),
    ("stage1[0].impulse.times", [1.0, 9.0], "stage1[0].impulse.times[1]: 9.0 is out of range"),
    ("stage1[0].noise.seed", -1, "stage1[0].noise.seed: -1 is out of range"),
    ("stage1[0].name", "../escape", "stage1[0].name: '../escape' cannot name a folder"),
    ("stage1[0].name", "/tmp/abs", "stage1[0].name: '/tmp/abs' cannot name a folder"),
    ("stage1[0].name", "a/b", "stage1[0].name: 'a/b' cannot name a folder"),
    ("stage1[0].name", "..", "stage1[0].name: '..' cannot name a folder"),
    ("stage1[0].name", ".", "stage1[0].name: '.' cannot name a folder"),
    ("stage1[0].name", 7, "stage1[0].name: 7 is not a string"),
    ("stage1", [], "stage1: expected a non-empty list of LQR runs"),
    ("plant.model.pole_mas", 0.2, "plant.model.pole_mas: unknown plant parameter (did you "
                                  "mean 'model.pole_mass'?)"),
    ("plant.model.pole_mass", -1, "plant.model.pole_mass: -1.0 is invalid: it must be "),
    ("plant.rate_hz", "fast", "plant.rate_hz: 'fast' is not a number"),
    ("plant.substeps", 2.5, "plant.substeps: 2.5 is not an integer"),
    ("plant.actuator.kind", "hydraulic", "plant.actuator.kind: 'hydraulic' is not one of "
                                         "ideal, dc_motor"),
    ("plant.mode", "realtime", "plant.mode: is set by the experiment"),
    ("plant.initial_state", [0, 0, 3.1], "plant.initial_state: needs 4 numbers"),
    ("metrics.settling_fraction", 2.0, "metrics.settling_fraction: 2.0 is out of range"),
    ("metrics.u_source", "cmd", "metrics.u_source: 'cmd' is not one of applied, command"),
    ("robustness.graph_check", -1, "robustness.graph_check: -1 is out of range"),
    ("robustness.impulse", {"time": 20.0}, "robustness.impulse.time: 20.0 is out of range"),
    ("plant.hardware", "ip03", "plant.hardware: 'ip03' is not one of ideal, ip02"),
    ("plant.velocity.cutoff_hz", -5.0, "plant.velocity.cutoff_hz: -5.0 is "
                                       "invalid: it must be"),
    ("plant.encoder.cart_resolutoin", 1e-5, "plant.encoder.cart_resolutoin: unknown plant "
                                            "parameter (did you mean 'encoder.cart_resolution'?)"),
    ("hardware_tests", {"profiles": ["ip03"]}, "hardware_tests.profiles[0]: 'ip03' is not one "
                                               "of ideal, ip02"),
    ("hardware_tests", {"profiles": ["ideal"]}, "hardware_tests.profiles[0]: 'ideal' is the "
                                                "main runs' profile (plant.hardware) already"),
    ("hardware_tests", {"profiles": []}, "hardware_tests.profiles: expected a non-empty list"),
    ("hardware_tests", {"runner": "offline"}, "hardware_tests.profiles: missing"),
    ("hardware_tests", {"profiles": ["ip02"], "runner": "cloud"},
     "hardware_tests.runner: 'cloud' is not one of offline, graph"),
    ("hardware_tests", {"profiles": ["ip02"], "graph_check": ["noise/lqr"]},
     "hardware_tests.graph_check[0]: 'noise/lqr' is not test/controller of this scenario "
     "(tests: impulse_30; controllers: lqr, anfis)"),
    ("hardware_tests", {"profiles": ["ip02"], "runner": "graph",
                        "graph_check": ["impulse_30/lqr"]},
     "hardware_tests.graph_check: needs runner: offline"),
    ("sweep", {"spec": "missing.yaml"}, "sweep.spec: 'missing.yaml': no such file"),
    ("sweep", {"spec": "x.yaml", "controllers": ["lqr", "fuzzy"]},
     "sweep.controllers[1]: 'fuzzy' is not one of pi, pid, lqr, anfis"),
    ("sweep", {"controllers": ["lqr"]}, "sweep.spec: missing"),
    ("animations", {"fps": 0}, "animations.fps: 0 is out of range"),
    ("animations", {"controller": "pid"}, "animations.controller: 'pid' is not one of lqr, "
                                          "anfis"),
    ("animations", {"width": 10}, "animations.width: 10 is out of range"),
]


@pytest.mark.parametrize("path, value, message", CASES, ids=[f"{c[0]}={c[1]!r}" for c in CASES])
def test_each_problem_names_its_key_path(tmp_path: Path, path: str, value: object,
                                         message: str) -> None:
    found = problems(tmp_path, edit(path, None, delete=True) if value == "DELETE"
                     else edit(path, value))
    assert any(p.startswith(message) for p in found), found


def test_every_problem_is_reported_at_once(tmp_path: Path) -> None:
    data = edit("training.epochs", "many")
    data["trainig"] = {}
    del data["tests"]["impulse"]["width"]  # type: ignore[index]
    data["stage1"][0]["name"] = "../x"  # type: ignore[index]
    with pytest.raises(ScenarioError) as exc:
        load_scenario(write(tmp_path, data))
    text = str(exc.value)
    assert text.splitlines()[0].endswith("4 problems (nothing was run):")
    for part in ("training.epochs: 'many'", "trainig: unknown key", "tests.impulse.width: "
                 "missing", "stage1[0].name: '../x'"):
        assert part in text, part


def test_hostile_and_broken_files(tmp_path: Path) -> None:
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
        for p, c in zip("abcdefg", "bcdefgh", strict=True))
    with pytest.raises(ScenarioError, match="alias bomb"):
        load_scenario(write(tmp_path, bomb, "bomb.yaml"))
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(write(tmp_path, "controllers: [lqr\n", "broken.yaml"))
    with pytest.raises(ScenarioError, match="expected a mapping"):
        load_scenario(write(tmp_path, "- 1\n- 2\n", "list.yaml"))
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.yaml")


def test_the_shipped_scenarios_are_valid_and_round_trip() -> None:
    for path in (PAPER, TINY):
        s = load_scenario(path)
        assert Scenario.from_dict(s.to_dict()) == s  # the metrics.json copy reads back
    s = load_scenario(PAPER)
    runs = {r.name: r for r in s.test_runs()}
    assert sorted(runs) == ["impulse_10", "impulse_20", "impulse_30", "noise"]
    assert runs["impulse_20"].disturbance["impulse.magnitude"] == pytest.approx(0.02)
    assert runs["impulse_10"].disturbance["impulse.times"] == [20.0]
    assert runs["noise"].duration == 30.0
    assert s.controllers == ("pi", "pid", "lqr", "anfis")
    assert s.training.epochs == 50 and s.training.train == 500
    assert s.robustness.impulse.magnitude == 0.3 and s.robustness.graph_check == 4
    assert s.stage1[0].disturbance_params()["impulse.times"] == [2.0, 9.0, 16.0, 23.0]
    # beyond the paper: ip02 re-runs (offline, one graph check), the sweep, the GIFs
    assert s.hardware_tests is not None and s.hardware_tests.profiles == ("ip02",)
    assert s.hardware_tests.runner == "offline"
    assert s.hardware_tests.graph_check == ("noise/lqr",)
    assert s.sweep is not None and s.sweep.path(s.path).is_file()
    assert s.animations is not None and (s.animations.fps, s.animations.width) == (15.0, 480)
    assert "hardware.profile" not in s.plant  # the paper's own runs stay ideal


def test_plant_hardware_picks_the_profile_and_sensor_names_are_plant_keys(
        tmp_path: Path) -> None:
    data = base()
    data["plant"] = {"hardware": "ip02", "velocity.cutoff_hz": 40.0,
                     "sensor_noise.pole_std": 1e-3}
    s = load_scenario(write(tmp_path, data))
    assert s.plant == {"hardware.profile": "ip02", "velocity.cutoff_hz": 40.0,
                       "sensor_noise.pole_std": 1e-3}
    assert Scenario.from_dict(s.to_dict()) == s
    cfg = PlantConfig.from_flat(s.plant)
    assert cfg.actuator.kind.value == "dc_motor" and cfg.sensors.velocity_cutoff_hz == 40.0
    data["plant"] = {"hardware": "ip02", "hardware.profile": "ideal"}
    assert any("is given twice" in p for p in problems(tmp_path, data))


def test_a_sweep_file_with_problems_is_refused_before_anything_runs(tmp_path: Path) -> None:
    write(tmp_path, {"name": "bad", "mode": "grid", "parameters": {}}, "bad_sweep.yaml")
    data = base()
    data["sweep"] = {"spec": "bad_sweep.yaml"}
    found = problems(tmp_path, data)
    assert len(found) == 1 and found[0].startswith("sweep.spec: ") and "bad_sweep.yaml" in found[0]


def test_cli_refuses_a_bad_scenario_with_exit_2_and_starts_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path, edit("tests.impulse.width", None, delete=True))
    out = tmp_path / "out"
    assert main(["experiment", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "tsla experiment: error:" in err and "tests.impulse.width: missing" in err
    assert not out.exists()


EVIL_NAMES = ["../../escape", "/tmp/tsla-escape", "a/../../b", "..", "~/x", "a\\b", "",
              "x\ny"]


@pytest.mark.parametrize("name", EVIL_NAMES)
def test_no_file_is_created_outside_out_for_any_name(tmp_path: Path, name: str) -> None:
    data = edit("stage1[0].name", name)
    scenario = write(tmp_path, data)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(ScenarioError, match=r"stage1\[0\]\.name"):
        run_experiment(scenario, tmp_path / "work" / "out")
    assert sorted(tmp_path.rglob("*")) == before  # not even --out was created
    assert not Path("/tmp/tsla-escape").exists()


def test_paths_are_checked_where_bags_are_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert inside(out, out / "stage1" / "run", "the bag") == (out / "stage1" / "run").resolve()
    with pytest.raises(ToolError, match="outside the results directory"):
        inside(out, out / "stage1" / ".." / ".." / "x", "the bag")
    with pytest.raises(ToolError, match="outside the results directory"):
        inside(out, Path("/tmp") / "x", "the bag")
