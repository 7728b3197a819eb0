"""Bad files and parameters: one clear line, exit code 2, no traceback.

Every case runs the real ``tsla`` command (or a node) as a subprocess, as a user would,
and checks: exit code 2, exactly one line on stderr, no ``Traceback``, and the words that
name the file, key or value; or, where the issue asks for it, the correct behaviour.
Case 13 (a replay into a running recorder) is ``tests/tsla_tools/nodes/
test_replay_into_recorder.py``.
"""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from bags import write_run_bag, write_teacher_bag

ROOT = Path(__file__).resolve().parents[3]
TSLA = ROOT / ".venv" / "bin" / "tsla"
TINY = ROOT / "tests" / "scenarios" / "tiny.yaml"
pytestmark = pytest.mark.slow  # about 70 real tsla processes (1-3 s each)
BOMB = "".join(["a: &a [x, x, x, x, x, x, x, x, x, x]\n"] + [
    f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi",
                                                                    strict=True)])
"""A billion-laughs document: 10^9 scalars once expanded (each alias names the line above)."""


def run(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def tsla(*args: object, cwd: Path) -> subprocess.CompletedProcess[str]:
    return run(str(TSLA), *[str(a) for a in args], cwd=cwd)


def refused(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    """Exit code 2, one line on stderr naming ``words``, no traceback; returns the line."""
    err = proc.stderr
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 2, (proc.returncode, err, proc.stdout)
    assert "Traceback" not in err + proc.stdout, err
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def refused_file(proc: subprocess.CompletedProcess[str], *words: str, problems: int = 1
                 ) -> list[str]:
    """Exit code 2, no traceback, a file refused in the validation kit's format: a first
    line naming the file and its count of problems, then one line per problem; every one
    of ``words`` is in a line. Returns the lines."""
    err = proc.stderr
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 2, (proc.returncode, err, proc.stdout)
    assert "Traceback" not in err + proc.stdout, err
    count = f"{problems} problem{'' if problems == 1 else 's'}"
    assert lines[0].endswith(f": {count} (nothing was run):"), lines
    assert len(lines) == 1 + problems and all(ln.startswith("  ") for ln in lines[1:]), lines
    for w in words:
        assert any(w in ln for ln in lines), (w, lines)
    return lines


def tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def scenario(tmp_path: Path, edit: dict[str, object] | None = None, *, text: str = "",
             name: str = "s.yaml") -> Path:
    """tiny.yaml with top-level keys replaced (``edit``), or ``text`` verbatim."""
    if not text:
        data = yaml.safe_load(TINY.read_text())
        data.update(edit or {})
        text = yaml.safe_dump(data, sort_keys=False)
    p = tmp_path / name
    p.write_text(text)
    return p


def tiny() -> dict[str, object]:
    data = yaml.safe_load(TINY.read_text())
    assert isinstance(data, dict)
    return data


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    t = np.arange(200) * 0.01
    states = np.column_stack([0.01 * t, np.zeros(200), np.pi + 0.01 * np.sin(t),
                              np.zeros(200)])
    return write_run_bag(tmp_path / "run", t, states, np.zeros(200), cmd=np.zeros(200))


BAG_COMMANDS = (("bag", "info"), ("metrics",), ("bag", "export", "--csv", "csv"))


def bag_commands(bag: Path, tmp_path: Path) -> list[subprocess.CompletedProcess[str]]:
    out = []
    for cmd in BAG_COMMANDS:
        args = [*cmd[:2], bag, *cmd[2:]] if cmd[0] == "bag" else [*cmd, bag]
        out.append(tsla(*args, cwd=tmp_path))
    return out


# -- path traversal from a scenario ---------------------------------------------------
def test_a_stage_name_that_leaves_out_is_refused(tmp_path: Path) -> None:
    data = tiny()
    data["stage1"][0]["name"] = "../../escaped_stage1"  # type: ignore[index]
    proc = tsla("experiment", scenario(tmp_path, data), "--out", tmp_path / "a" / "out",
                cwd=tmp_path)
    refused_file(proc, "stage1[0].name: '../../escaped_stage1'", "stays inside --out")
    assert not (tmp_path / "a").exists()


def test_a_stage_name_too_long_for_a_folder_is_refused_before_anything_is_made(
        tmp_path: Path) -> None:
    data = tiny()
    data["stage1"][0]["name"] = "s" * 300  # type: ignore[index]
    proc = tsla("experiment", scenario(tmp_path, data), "--out", tmp_path / "a" / "out",
                cwd=tmp_path)
    refused_file(proc, "stage1[0].name: ", "is 300 characters long", "at most 100")
    assert not (tmp_path / "a").exists()


EVIL = ["../../escaped", "/tmp/tsla-escape-{uid}", "a/../../b", "..", "~/x", "a\\b", "",
        "x\ny"]


@pytest.mark.parametrize("evil", EVIL, ids=range(len(EVIL)))
def test_no_file_is_created_outside_out_for_any_name(tmp_path: Path, evil: str) -> None:
    """Every scenario value that becomes a path component (stage names, test names from
    the magnitudes, controller names) gets the same evil value; the whole sandbox
    (scenario, --out's parent and siblings) is listed before and after."""
    uid = uuid.uuid4().hex
    evil = evil.format(uid=uid)
    sandbox = tmp_path / "sandbox"
    (sandbox / "work").mkdir(parents=True)
    data = tiny()
    run0 = dict(data["stage1"][0])  # type: ignore[index]
    data["stage1"] = [{**run0, "name": evil}, {**run0, "name": evil}]
    data["controllers"] = [evil, "lqr"]
    data["tests"]["impulse"]["magnitudes"] = [evil]  # type: ignore[index]
    data["tests"]["noise"] = {"target": "pole", "power": 1e-4, "ts": 0.01,  # type: ignore
                              "seed": 2, "duration": 5.0}
    path = scenario(sandbox, data)
    before = tree(tmp_path)
    proc = tsla("experiment", path, "--out", sandbox / "work" / "out", cwd=sandbox / "work")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    for key in ("stage1[0].name", "stage1[1].name", "controllers[0]",
                "tests.impulse.magnitudes[0]"):
        assert key in proc.stderr, (key, proc.stderr)
    assert "nothing was run" in proc.stderr
    assert tree(tmp_path) == before  # not even --out was created
    assert not Path(f"/tmp/tsla-escape-{uid}").exists()


# -- metadata that points outside the bag --------------------------------------------
@pytest.mark.parametrize("target", ["../../../../etc/passwd", "/etc/passwd", "../run2/x.mcap"])
def test_metadata_pointing_outside_the_bag_is_refused(bag: Path, tmp_path: Path,
                                                         target: str) -> None:
    (bag / "metadata.yaml").write_text(
        f"rosbag2_bagfile_information:\n  version: 9\n  relative_file_paths: ['{target}']\n")
    for proc in bag_commands(bag, tmp_path):
        refused(proc, "metadata.yaml", "relative_file_paths", repr(target),
                "inside the bag directory", "regenerate")
    assert not (tmp_path / "csv").exists()


# -- alias bombs in every YAML a user hands us ---------------------------------------
def test_alias_bombs_are_refused_everywhere(bag: Path, tmp_path: Path) -> None:
    scen = scenario(tmp_path, text=BOMB + "description: *i\n" + TINY.read_text().replace(
        "name: tiny", ""), name="bomb.yaml")
    refused(tsla("experiment", scen, "--out", tmp_path / "out", cwd=tmp_path),
            "scenario", "bomb.yaml", "alias bomb")
    params = tmp_path / "params.yaml"
    params.write_text(BOMB + "plant:\n  ros__parameters:\n    model.pole_mass: 0.2\n")
    refused(tsla("model", "--params", params, cwd=tmp_path), "parameter file", "params.yaml",
            "alias bomb")
    refused(tsla("up", "--params", params, cwd=tmp_path), "parameter file", "alias bomb")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n" + "".join(
        "  " + line + "\n" for line in BOMB.splitlines()))
    for proc in bag_commands(bag, tmp_path):
        refused(proc, "metadata.yaml", "alias bomb")
    # a few aliases of one long string: few nodes, gigabytes of text
    long = tmp_path / "long.yaml"
    long.write_text(f"a: &a \"{'x' * 1_000_000}\"\nb: [{', '.join(['*a'] * 100)}]\n")
    refused(tsla("model", "--params", long, cwd=tmp_path), "long.yaml", "characters of text")
    assert not (tmp_path / "out").exists()


# -- metadata.yaml of the wrong shape -------------------------------------------------
SHAPES = {
    "integer": ("5\n", "rosbag2_bagfile_information"),
    "list": ("- 1\n- 2\n", "rosbag2_bagfile_information"),
    "paths_int": ("rosbag2_bagfile_information:\n  relative_file_paths: 5\n",
                  "relative_file_paths must be a list of file names, got 5"),
    "paths_nested": ("rosbag2_bagfile_information:\n  relative_file_paths: [[a.mcap], [b]]\n",
                     "relative_file_paths must be a list of file names"),
}


@pytest.mark.parametrize("case", sorted(SHAPES))
def test_metadata_of_the_wrong_shape_is_refused(bag: Path, tmp_path: Path,
                                                   case: str) -> None:
    text, words = SHAPES[case]
    (bag / "metadata.yaml").write_text(text)
    for proc in bag_commands(bag, tmp_path):
        refused(proc, "metadata.yaml", words)


def test_metrics_of_several_bags_reports_each(bag: Path, tmp_path: Path) -> None:
    """One good and one bad bag: the table has both rows, exit 1 (a partial result)."""
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("5\n")
    proc = tsla("metrics", bag, bad, cwd=tmp_path)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "stable" in proc.stdout and "error: bag metadata" in proc.stdout


# -- experiment: wrong shapes are caught before anything runs -------------------------
def test_bad_controllers_and_tests_are_refused_before_stage_1(tmp_path: Path) -> None:
    out = tmp_path / "out"
    refused_file(tsla("experiment", scenario(tmp_path, {"controllers": 5}), "--out", out,
                      cwd=tmp_path), "controllers:", "non-empty list", "got an integer")
    proc = tsla("experiment", scenario(tmp_path, {"tests": {"impulse": {
        "target": "pole", "magnitudes": [10]}}}), "--out", out, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    for key in ("tests.impulse.width: missing", "tests.impulse.time: missing",
                "tests.impulse.duration: missing", "nothing was run"):
        assert key in proc.stderr, (key, proc.stderr)
    assert "KeyError" not in proc.stderr and not out.exists()


# -- tsla model --params with a mistyped mass ------------------------------------------
@pytest.mark.parametrize("body, words", [
    ("plant:\n  ros__parameters:\n    model.pole_mass: [1, 2]\n",
     ("model.pole_mass=[1, 2]", "finite number in (0, 1e+06] [kg]")),
    ("/**:\n  ros__parameters:\n    model: {cart_mass: '0.5'}\n", ("model.cart_mass='0.5'",)),
    ("plant:\n  ros__parameters: [1, 2]\n", ("plant.ros__parameters: must be a mapping",)),
    ("lqr:\n  ros__parameters:\n    Q: [1, 2]\n", ("Q=[1, 2]", "4 or 16 values")),
    ("plant: 5\n", ("plant: this section lacks ros__parameters",)),
])
def test_params_file_values_are_checked(tmp_path: Path, body: str,
                                           words: tuple[str, ...]) -> None:
    f = tmp_path / "p.yaml"
    f.write_text(body)
    refused_file(tsla("model", "--params", f, cwd=tmp_path), "parameter file", "p.yaml",
                 *words)


# -- ANFIS model nested deeply ---------------------------------------------------------
@pytest.fixture
def deep_model(tmp_path: Path) -> Path:
    p = tmp_path / "deep.json"
    p.write_text("[" * 200_000 + "]" * 200_000)  # 400 KB
    return p


@pytest.mark.ros
def test_the_anfis_node_refuses_a_deeply_nested_model(tmp_path: Path,
                                                         deep_model: Path) -> None:
    proc = run(sys.executable, "-m", "tsla_controllers.nodes.controller_node", "anfis",
               "--ros-args", "-p", f"model:={deep_model}", cwd=tmp_path)
    line = refused(proc, "refusing to start", "deep.json", "nesting deeper than")
    assert "RecursionError" not in line


def test_tsla_up_checks_the_model_before_starting_nodes(tmp_path: Path,
                                                           deep_model: Path) -> None:
    refused(tsla("up", "--anfis-model", deep_model, "--log-dir", tmp_path / "logs",
                 cwd=tmp_path), "--anfis-model", "deep.json", "nesting deeper than")
    assert not (tmp_path / "logs").exists()  # no node was started


# -- the whole scenario, every problem at once ------------------------------------------
def test_every_problem_is_listed_with_its_key_path_before_anything_runs(
        tmp_path: Path) -> None:
    data = tiny()
    data["training"]["epochs"] = "many"  # type: ignore[index]
    data["trainig"] = {"epochs": 3}
    data["stage1"][0]["duration"] = 1e12  # type: ignore[index]
    del data["tests"]["impulse"]["width"]  # type: ignore[index]
    # (PyYAML writes 1e12 as 1000000000000.0)
    out = tmp_path / "out"
    proc = tsla("experiment", scenario(tmp_path, data), "--out", out, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert lines[0].endswith("4 problems (nothing was run):"), lines
    for part in ("training.epochs: 'many' is not an integer", "trainig: unknown key (did you "
                 "mean 'training'?)", "stage1[0].duration: 1000000000000.0 is out of "
                 "range", "tests.impulse.width: missing"):
        assert any(part in ln for ln in lines), (part, lines)
    assert not out.exists()


# -- unknown keys and names are refused, with the nearest -------------------------------
def test_unknown_keys_in_a_scenario(tmp_path: Path) -> None:
    data = tiny()
    data["trainig"] = data.pop("training")
    refused_file(tsla("experiment", scenario(tmp_path, data), "--out", tmp_path / "o",
                      cwd=tmp_path), "trainig: unknown key (did you mean 'training'?)")
    data = tiny()
    data["tests"] = {"impuls": data["tests"]["impulse"],  # type: ignore[index]
                     "noise": {"target": "pole", "power": 1e-4, "ts": 0.01, "seed": 2,
                               "duration": 5.0}}
    refused_file(tsla("experiment", scenario(tmp_path, data), "--out", tmp_path / "o",
                      cwd=tmp_path), "tests.impuls: unknown key (did you mean 'impulse'?)")


def test_unknown_names_on_the_command_line(tmp_path: Path) -> None:
    refused(tsla("up", "--set", "plant:rate_hx=50", cwd=tmp_path), "--set plant:rate_hx",
            "did you mean 'rate_hz'?")
    refused(tsla("replya", "x", cwd=tmp_path), "invalid choice: 'replya'",
            "did you mean 'replay'?")
    refused(tsla("train", "x", "-o", "m.json", "--mf", "gbell", cwd=tmp_path),
            "--mf", "did you mean 'gbellmf'?")
    f = tmp_path / "p.yaml"
    f.write_text("plnat:\n  ros__parameters:\n    model.pole_mass: 0.2\n")
    refused_file(tsla("model", "--params", f, cwd=tmp_path), "plnat: this section names no "
                 "TS-LA node", "(did you mean 'plant'?)")
    f.write_text("plant:\n  ros__parameters:\n    model.pole_mas: 0.2\n")
    refused_file(tsla("up", "--params", f, cwd=tmp_path),
                 "plant.ros__parameters.model.pole_mas: 'model.pole_mas' is not a parameter",
                 "(did you mean 'model.pole_mass'?)")


@pytest.mark.ros
def test_a_node_refuses_an_unknown_dash_p(tmp_path: Path) -> None:
    proc = run(sys.executable, "-m", "tsla_plant.plant_node", "--ros-args", "-p",
               "bogus_param:=1", "-p", "rate_hx:=50", cwd=tmp_path)
    refused(proc, "refusing to start", "'bogus_param'", "'rate_hx' (did you mean 'rate_hz'?)",
            "not parameters of plant")


@pytest.mark.ros
def test_a_parameter_file_shared_by_every_node_only_warns(tmp_path: Path, bag: Path) -> None:
    """``/**:`` sections are shared by every node of a graph, so a name another node has
    is not an error there: the replay warns about it once, and plays."""
    f = tmp_path / "all.yaml"
    f.write_text("/**:\n  ros__parameters:\n    model.pole_mass: 0.2\n")
    proc = run(sys.executable, "-m", "tsla_tools.nodes.replay_node", "--ros-args",
               "--params-file", f, "-p", f"bag:={bag}", "-p", "match_settle:=0.0", "-p",
               "match_timeout:=0.0", "-p", "rate:=50.0", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "ignoring 'model.pole_mass' from the parameter file" in proc.stderr


# -- types are checked, not coerced ----------------------------------------------------
def test_a_quoted_false_is_not_a_bool(tmp_path: Path) -> None:
    refused_file(tsla("experiment", scenario(tmp_path, {"plant": {
        "hold_until_command": "false"}}), "--out", tmp_path / "o", cwd=tmp_path),
        "plant.hold_until_command: 'false' is not true or false")
    refused(tsla("up", "--set", 'plant:hold_start="false"', cwd=tmp_path),
            "hold_start='false' is invalid", "a YAML bool, unquoted")
    f = tmp_path / "p.yaml"
    f.write_text("plant:\n  ros__parameters:\n    hold_start: 'false'\n")
    refused_file(tsla("model", "--params", f, cwd=tmp_path), "hold_start='false' is invalid")


@pytest.mark.ros
def test_a_node_refuses_a_quoted_false(tmp_path: Path) -> None:
    proc = run(sys.executable, "-m", "tsla_plant.plant_node", "--ros-args", "-p",
               'hold_start:="false"', cwd=tmp_path)
    refused(proc, "refusing to start", "hold_start='false' is invalid")


# -- every number has its range, checked up front -------------------------------------
def test_out_of_range_numbers_are_refused_up_front(bag: Path, tmp_path: Path) -> None:
    text = TINY.read_text().replace("    duration: 5.0", "    duration: 1e12")
    refused_file(tsla("experiment", scenario(tmp_path, text=text), "--out", tmp_path / "o",
                      cwd=tmp_path), "stage1[0].duration: 1e12 is out of range", "<= 3600 [s]")
    refused(tsla("replay", bag, "--rate", "nan", cwd=tmp_path), "--rate", "'nan'",
            "(0, 1000]")
    refused(tsla("replay", bag, "--start", "1e9", cwd=tmp_path), "--start 1e+09 s",
            "past the end", "1.990 s long")
    for value in ("nan", "-1", "inf", "0"):
        refused(tsla("switch", "pid", "--timeout", value, cwd=tmp_path), "--timeout",
                f"'{value}'", "(0, 3600] s")
    refused(tsla("metrics", bag, "--t0", "nan", cwd=tmp_path), "--t0", "'nan'")
    refused(tsla("metrics", bag, "--window", "-1", cwd=tmp_path), "--window", "'-1'")
    refused(tsla("up", "--view-port", "70000", cwd=tmp_path), "--view-port", "'70000'")


@pytest.mark.ros
@pytest.mark.parametrize("param, words", [
    ("start_offset:=1e9", ("start_offset=1e+09 s is past the end", "1.990 s")),
    ("clock_hz:=1e9", ("clock_hz=1000000000.0 is invalid", "(0, 1000]")),
    ("rate:=.nan", ("rate=nan is invalid",)),
])
def test_the_replay_node_checks_its_ranges(bag: Path, tmp_path: Path, param: str,
                                              words: tuple[str, ...]) -> None:
    proc = run(sys.executable, "-m", "tsla_tools.nodes.replay_node", "--ros-args", "-p",
               f"bag:={bag}", "-p", param, cwd=tmp_path)
    refused(proc, "refusing to start", *words)


# -- training data that cannot identify the model --------------------------------------
def test_undisturbed_data_is_refused_unless_forced(tmp_path: Path) -> None:
    """An upright run without disturbances: the states are round-off (1e-13), the commands
    -K x of them; the least-squares problem has rank R (16) of R (n + 1) = 80."""
    rng = np.random.default_rng(0)
    states = 1e-13 * rng.standard_normal((2000, 4))
    states[:, 2] += np.pi
    dev = states - [0.0, 0.0, np.pi, 0.0]
    quiet = write_teacher_bag(tmp_path / "quiet", states,
                              -(dev @ np.array([-34.6, -20.7, 67.0, 13.1])))
    model = tmp_path / "m.json"
    refused(tsla("train", quiet, "-o", model, "-q", cwd=tmp_path),
            "cannot determine the ANFIS", "rank 16", "80 consequent parameters",
            "input spans", "--force")
    assert not model.exists()
    forced = tsla("train", quiet, "-o", model, "-q", "--force", "--epochs", "2", "--no-plot",
                  cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert "trained with --force although" in forced.stderr and model.exists()
    # exactly constant inputs: no grid partition exists, --force or not
    still = np.zeros((500, 4))
    still[:, 2] = np.pi
    flat = write_teacher_bag(tmp_path / "still", still, np.zeros(500))
    for extra in ((), ("--force",)):
        refused(tsla("train", flat, "-o", tmp_path / "s.json", "-q", *extra, cwd=tmp_path),
                "inputs x, xdot, phi, phidot are constant", "input spans")


def test_a_scenario_whose_stage_1_is_undisturbed_is_refused_up_front(
        tmp_path: Path) -> None:
    data = tiny()
    for run_ in data["stage1"]:  # type: ignore[attr-defined]
        run_.pop("impulse")
        run_["noise"]["enabled"] = False
    refused_file(tsla("experiment", scenario(tmp_path, data), "--out", tmp_path / "o",
                      cwd=tmp_path), "stage1: no run has a knock", "cannot train the ANFIS")
    assert not (tmp_path / "o").exists()


# -- one bound for a value, in the spec: the node, its config and the CLI agree ------------
@pytest.mark.parametrize("flat, words", [
    ({"model.pole_mass": 1e308}, "pole_mass=1e+308"),
    ({"model.cart_friction": 1e308}, "cart_friction=1e+308"),
])
def test_an_absurd_model_value_is_refused_by_the_plant_config_and_its_spec(
        flat: dict[str, float], words: str) -> None:
    from tsla_msgs_py.errors import ParamError
    from tsla_plant.config import PlantConfig
    from tsla_plant.errors import ParameterError
    from tsla_plant.node_spec import PLANT_SPEC

    with pytest.raises(ParameterError, match=r"in [\(\[]0, 1e\+06\]"):
        PlantConfig.from_flat(flat)
    (name, value), = flat.items()
    with pytest.raises(ParamError, match=words.split("=")[0]):
        PLANT_SPEC[name].convert(value)


def test_the_disturbance_node_takes_the_magnitudes_the_cli_takes() -> None:
    from tsla_msgs_py.errors import ParamError
    from tsla_msgs_py.inputs import LIMITS
    from tsla_tools.nodes.specs import DISTURBANCE_SPEC

    param = DISTURBANCE_SPEC["impulse.magnitude"]
    assert param.convert(-LIMITS.force) == -LIMITS.force
    with pytest.raises(ParamError, match=r"impulse\.magnitude"):
        param.convert(1e308)
    proc = subprocess.run([str(TSLA), "disturb", "impulse", "--magnitude", "1e308"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "out of range" in proc.stderr, proc.stderr
