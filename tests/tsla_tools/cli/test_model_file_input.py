"""A model file with a number past the float range (an integer of 10**400) is refused by
every command that reads one, with one line naming the file and the key, before anything
starts: ``tsla up --anfis-model`` and ``tsla sweep --anfis``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tsla_controllers.anfis.io import save_model
from tsla_controllers.anfis.model import genfis_grid

TSLA = str(Path(sys.executable).with_name("tsla"))
SWEEP = """\
name: tiny
mode: grid
parameters:
  model.pole_mass: {scale: [0.5, 1.5], count: 2}
controllers: [anfis]
duration: 2.0
"""


@pytest.fixture()
def huge_model(tmp_path: Path) -> Path:
    X = np.random.default_rng(0).uniform(-1.0, 1.0, (50, 4))
    model = genfis_grid(X, 2, "gbellmf")
    path = tmp_path / "m.json"
    save_model(model, path)
    doc = json.loads(path.read_text())
    doc["inputs"][2]["mfs"][1]["params"][0] = 10**400
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("command", ["up", "sweep"])
def test_an_out_of_range_number_in_a_model_file_is_one_line(
        tmp_path: Path, huge_model: Path, command: str) -> None:
    if command == "up":
        args = ["up", "--anfis-model", str(huge_model), "--duration", "1", "--log-dir",
                str(tmp_path / "logs")]
    else:
        spec = tmp_path / "s.yaml"
        spec.write_text(SWEEP)
        args = ["sweep", str(spec), "--anfis", str(huge_model), "--out", str(tmp_path / "o")]
    run = subprocess.run([TSLA, *args], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stderr
    assert f"{huge_model}: inputs[2].mfs[1].params[0]: expected a number within" in run.stderr
    assert "401 digits" in run.stderr
    assert not (tmp_path / "o").exists()
