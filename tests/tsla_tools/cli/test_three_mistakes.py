"""A file with three mistakes (a misspelt key, a wrong type, a value out of range), given to
the real ``tsla`` command that reads it: exit code 2 before anything is created or started,
and one message in the validation kit's format listing all three with their key paths.

The three files are the shipped ones with the mistakes edited in, so that each mistake is
the only thing wrong with its file: a sweep (``tsla sweep``), a scenario (``tsla
experiment``) and a teacher scenario (``tsla teacher``). No graph starts: each command
validates its file first.
"""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[3]
TSLA = str(Path(sys.executable).parent / "tsla")


def _shipped(name: str) -> dict[str, object]:
    data = yaml.safe_load((ROOT / "scenarios" / name).read_text())
    assert isinstance(data, dict)
    return copy.deepcopy(data)


def _sweep() -> dict[str, object]:
    doc = _shipped("sweep_mass_length.yaml")
    doc["duraton"] = doc.pop("duration", 10.0)  # misspelt
    axes = doc["parameters"]
    assert isinstance(axes, dict)
    axes["model.pole_mass"] = {"min": 0.1, "max": "heavy", "count": 3}  # wrong type
    doc["substeps"] = 0  # out of range: at least 1
    return doc


def _scenario() -> dict[str, object]:
    doc = _shipped("paper.yaml")
    doc.pop("sweep", None)  # its file is relative to the shipped scenario's folder
    doc["trainig"] = doc.pop("training")  # misspelt
    robustness = doc["robustness"]
    assert isinstance(robustness, dict)
    robustness["enabled"] = "yes"  # wrong type: true or false
    tests = doc["tests"]
    assert isinstance(tests, dict) and isinstance(tests["impulse"], dict)
    tests["impulse"]["width"] = 90.0  # out of range: (0, 60] s
    return doc


def _teacher() -> dict[str, object]:
    doc = _shipped("mpc_teacher.yaml")
    doc["comparision"] = doc.pop("comparison")  # misspelt
    teachers = doc["teachers"]
    assert isinstance(teachers, list) and isinstance(teachers[0], dict)
    teachers[0]["v_max"] = "five"  # wrong type
    training = doc["training"]
    assert isinstance(training, dict)
    training["epochs"] = -1  # out of range: an integer >= 0
    return doc


CASES = {
    "sweep": (_sweep, "sweep", [
        ("duraton", "unknown key (did you mean 'duration'?)"),
        ("parameters.model.pole_mass.max", "'heavy' is not a number"),
        ("substeps", "0 is out of range; use an integer 1 <= value <= 1000"),
    ]),
    "experiment": (_scenario, "experiment", [
        ("trainig", "unknown key (did you mean 'training'?)"),
        ("robustness.enabled", "'yes' is not true or false"),
        ("tests.impulse.width", "90.0 is out of range; use 0 < value <= 60 [s]"),
    ]),
    "teacher": (_teacher, "teacher", [
        ("comparision", "unknown key (did you mean 'comparison'?)"),
        ("teachers[0].v_max", "'five' is not a number; use 0 < value"),
        ("training.epochs", "-1 is out of range; use an integer 0 <= value"),
    ]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_three_mistakes_are_listed_at_once_with_their_paths(tmp_path: Path, case: str) -> None:
    build, command, expected = CASES[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(yaml.safe_dump(build(), sort_keys=False))
    out = tmp_path / "out"
    proc = subprocess.run([TSLA, command, str(path), "--out", str(out)], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists(), proc.stderr
    lines = proc.stderr.splitlines()
    # the first line names the command, the file and the count; then one line per problem
    assert lines[0].startswith(f"tsla {command}: error: ") and str(path) in lines[0], lines
    assert lines[0].endswith(": 3 problems (nothing was run):"), lines
    problems = lines[1:]
    assert len(problems) == 3, lines
    for (key, message), line in zip(sorted(expected), sorted(problems)):
        assert line.startswith(f"  {key}: "), (key, line)
        assert message in line, (message, line)
