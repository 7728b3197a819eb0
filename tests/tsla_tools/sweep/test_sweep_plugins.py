"""``tsla sweep`` with a controller of the user's own: a scaffolded plugin, found through its
entry point, gets its stability map; without a batched form it runs on the per-case core,
says so, and rates every case as the batched core rates the same law."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plugins import plugin_env, scaffold

# The scaffolded law is an LQR on the nominal model with its own weights; LQR given the same
# weights is the same law on the batched core: an independent second implementation.
SPEC = """\
name: plug
mode: grid
parameters:
  model.pole_mass: {scale: [0.5, 1.5], count: 3}
  model.pole_length: {scale: [0.7, 1.3], count: 2}
controllers:
  lqr: {Q: [1000.0, 1.0, 200.0, 1.0], R: 1.0}
  mine: {}
disturbance:
  impulse: {target: pole, magnitude: 0.3, width: 0.1, time: 0.5}
duration: 2.0
format: csv
"""
METRICS = ("settling_time_s", "peak_phi_deg", "peak_x_m", "effort_u2", "peak_u_N")


@pytest.fixture(scope="module")
def mine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return scaffold(tmp_path_factory.mktemp("plugins"), "mine")


def _tsla(args: list[str], pkg: Path) -> subprocess.CompletedProcess[str]:
    tsla = str(Path(sys.executable).with_name("tsla"))
    return subprocess.run([tsla, *args], capture_output=True, text=True, timeout=300,
                          env=plugin_env(pkg))


def _rows(path: Path) -> dict[str, dict[str, dict[str, str]]]:
    out: dict[str, dict[str, dict[str, str]]] = {}
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["controller"], {})[row["case"]] = row
    return out


def test_a_plugin_without_a_batched_form_gets_its_map_on_the_per_case_core(
        tmp_path: Path, mine: Path) -> None:
    spec = tmp_path / "plug.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    run = _tsla(["sweep", str(spec), "--out", str(out), "--workers", "1"], mine)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "mine: no batched form" in run.stderr and "per-case core" in run.stderr
    assert "| mine | 6 |" in run.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["per_case"] == ["mine"]
    assert [c["name"] for c in summary["controllers"]] == ["lqr", "mine"]
    assert (out / "figures" / "region_mine__model.pole_mass__model.pole_length.png").stat().st_size
    rows = _rows(out / "cases.csv")
    assert sorted(rows["mine"]) == sorted(rows["lqr"]) and len(rows["mine"]) == 6
    for case, ours in rows["mine"].items():
        ref = rows["lqr"][case]
        assert ours["verdict"] == ref["verdict"]
        for key in METRICS:
            a, b = float(ours[key]), float(ref[key])
            assert (a == b) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), (case, key)


@pytest.mark.parametrize("options, words", [
    ("{Rr: 1.0}", "controllers.mine.Rr: unknown"),
    ("{R: -1.0}", "controllers.mine.R"),
    ("{model.pole_mass: 0.3}", "controllers.mine.model.pole_mass"),
])
def test_a_bad_option_of_a_plugin_is_refused_naming_its_key(tmp_path: Path, mine: Path,
                                                            options: str, words: str) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(SPEC.replace("mine: {}", f"mine: {options}"))
    run = _tsla(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"], mine)
    assert run.returncode == 2, run.stdout + run.stderr
    assert words in run.stderr and str(spec) in run.stderr, run.stderr
    assert not (tmp_path / "o").exists()


def test_without_the_plugin_installed_its_name_is_unknown(tmp_path: Path) -> None:
    spec = tmp_path / "plug.yaml"
    spec.write_text(SPEC)
    tsla = str(Path(sys.executable).with_name("tsla"))
    run = subprocess.run([tsla, "sweep", str(spec), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "controllers.mine: unknown controller" in run.stderr, run.stderr


def test_a_built_in_without_a_batched_form_sweeps_in_worker_processes(tmp_path: Path) -> None:
    """The MPC (a solver handle inside) is copied per case and sent to worker processes."""
    from tsla_tools.sweep import parse_spec, run_sweep

    spec = parse_spec({"name": "mpc", "mode": "grid", "controllers": ["mpc"],
                       "parameters": {"model.pole_mass": {"scale": [0.8, 1.2], "count": 2}},
                       "disturbance": {"impulse": {"target": "pole", "magnitude": 0.2,
                                                   "width": 0.1, "time": 0.2}},
                       "duration": 1.0}, "mpc.yaml")
    one = run_sweep(spec, workers=1, progress=False)
    two = run_sweep(spec, workers=2, progress=False)
    assert one.summary.per_case == ("mpc",) and one.summary.controller("mpc").runs == 2
    assert one.summary.controller("mpc").stable_fraction == 1.0
    for key, col in one.table.items():
        assert np.array_equal(col, two.table[key], equal_nan=col.dtype.kind == "f"), key
