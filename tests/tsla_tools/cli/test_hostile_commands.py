"""Hostile commands a user can type, each refused in one line before anything is created or
started (or, where ROS would read it so, taken as ROS takes it): parameter files that ROS's
parser refuses or reads otherwise, models the controller cannot run, references the gain
turns into absurd forces, and a pool too large for the ROS domains."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tsla_controllers.anfis.io import save_model
from tsla_controllers.anfis.model import genfis_grid
from tsla_controllers.errors import GainError
from tsla_controllers.lqr import LqrController, lqr_gain

ROOT = Path(__file__).resolve().parents[3]
TSLA = ROOT / ".venv" / "bin" / "tsla"
TINY = ROOT / "tests" / "scenarios" / "tiny.yaml"


def tsla(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TSLA), *[str(a) for a in args]], capture_output=True,
                          text=True, timeout=120)


def refused(run: subprocess.CompletedProcess[str], *words: str) -> None:
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert run.returncode == 2, run.stdout + run.stderr
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def refused_file(run: subprocess.CompletedProcess[str], path: Path, *words: str,
                 problems: int = 1) -> None:
    """Refused in the validation kit's format: a first line naming the file and how many
    problems, then one line per problem; every one of ``words`` is in a problem line."""
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stdout + run.stderr
    count = f"{problems} problem{'' if problems == 1 else 's'}"
    assert lines[0].endswith(f"parameter file {path}: {count} (nothing was run):"), lines
    assert len(lines) == 1 + problems and all(ln.startswith("  ") for ln in lines[1:]), lines
    for w in words:
        assert any(w in ln for ln in lines[1:]), (w, lines)


def test_a_parameter_list_of_integers_and_decimals_is_refused_as_ros_would(
        tmp_path: Path) -> None:
    # rcl: "Sequence should be of same type" -- every node of the graph would fail to start
    p = tmp_path / "p.yaml"
    p.write_text("lqr:\n  ros__parameters:\n    Q: [1.0e+3, 0, 100, 0]\n")
    refused_file(tsla("model", "--params", p), p, "lqr.ros__parameters.Q: Q=[1000.0, 0, 100, "
                 "0] mixes integers and decimals", "e.g. 0.0 for 0")
    refused_file(tsla("up", "--params", p, "--duration", "1"), p, "mixes integers and decimals")


def test_a_parameter_given_nested_and_dotted_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "p.yaml"
    p.write_text("/**:\n  ros__parameters:\n    model: {pole_mass: 0.2}\n"
                 "    model.pole_mass: 0.3\n")
    refused_file(tsla("model", "--params", p), p,
                 "/**.ros__parameters.model.pole_mass: is given twice", "keep one")


def test_a_model_the_controller_cannot_run_is_refused_before_any_node_starts(
        tmp_path: Path) -> None:
    X = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    three = save_model(genfis_grid(X, 2, "gbellmf"), tmp_path / "three.json")
    logs = tmp_path / "logs"
    refused(tsla("up", "--anfis-model", three, "--duration", "1", "--log-dir", logs),
            "--anfis-model: the ANFIS model has 3 inputs")
    X4 = np.random.default_rng(0).uniform(-1, 1, (50, 4))
    doc = json.loads(save_model(genfis_grid(X4, 2, "gbellmf"), tmp_path / "m.json").read_text())
    for rule in doc["rules"]:
        rule["weight"] = 0.0
    dead = tmp_path / "dead.json"
    dead.write_text(json.dumps(doc))
    refused(tsla("up", "--controllers", "lqr,anfis", "--set", f"anfis:model={dead}",
                 "--duration", "1", "--log-dir", logs),
            "the anfis controller cannot run with its parameters (--set)",
            "every rule weight is 0")
    assert not logs.exists()


def test_a_reference_the_gain_turns_into_an_absurd_force_is_refused(tmp_path: Path) -> None:
    K = lqr_gain()
    with pytest.raises(GainError, match=r"x_ref=\[1e\+308, 0.0, 0.0, 0.0\] is invalid: .*"
                                        r"\|K x_ref\| = inf N"):
        LqrController(x_ref=[1e308, 0.0, 0.0, 0.0])
    with pytest.raises(GainError, match=r"phi in \[-pi, pi\]"):
        LqrController(x_ref=[0.0, 0.0, 4.0, 0.0])
    ok = LqrController(x_ref=[0.1, 0.0, 0.0, 0.0])  # u = -K (x - x_ref), by hand
    assert ok.compute(0.0, np.zeros(4)) == pytest.approx(float(K[0]) * 0.1, rel=1e-12)
    refused(tsla("up", "--controllers", "lqr", "--set", "lqr:x_ref=[1.0e+308,0.0,0.0,0.0]",
                 "--duration", "1", "--log-dir", tmp_path / "logs"),
            "the lqr controller cannot run with its parameters (--set): x_ref=")


@pytest.mark.parametrize("jobs", ["0", "500"])
def test_a_pool_outside_one_to_sixteen_is_refused_before_the_folder_exists(
        tmp_path: Path, jobs: str) -> None:
    out = tmp_path / "out"
    refused(tsla("experiment", TINY, "--out", out, "--jobs", jobs),
            f"argument --jobs: '{jobs}' is out of range; use a number in [1, 16]")
    assert not out.exists()


@pytest.mark.ros
@pytest.mark.slow
def test_a_list_of_integers_and_decimals_in_set_is_passed_as_decimals(tmp_path: Path) -> None:
    # the documented --set plant:initial_state=[0,0,3.0,0]: ROS's parser refuses [0, 0,
    # 3.0, 0] as an override, so the launcher passes [0.0, 0.0, 3.0, 0.0]
    run = tsla("up", "--set", "plant:initial_state=[0,0,3.0,0]", "--set",
               "lqr:Q=[1.0e+3,0,100,0]", "--controllers", "lqr", "--mode", "lockstep",
               "--duration", "0.2", "--log-dir", tmp_path / "logs")
    assert run.returncode == 0, run.stderr
    stopped = [ln for ln in run.stderr.splitlines() if ln.startswith("stopped:")]
    assert stopped and "plant=0" in stopped[-1] and "lqr=0" in stopped[-1], run.stderr
    assert "restarted" not in run.stderr


def test_an_empty_model_path_is_refused_instead_of_running_without_the_anfis() -> None:
    refused(tsla("up", "--anfis-model", ""), "--anfis-model ''", "path of a trained model")
