"""``tsla experiment`` with a controller of the user's own: a scaffolded plugin runs in the
tests beside LQR on the graph, and the report, its figures and ``metrics.json`` carry it.

The scaffolded law is ``u = -K s`` with ``K`` the LQR gain of the nominal model for its own
weights ``Q = diag(1000, 1, 200, 1)``, ``R = 1`` (not the paper's ``diag(1200, 0, 100, 0)``):
the independent reference is that law written here with :func:`tsla_controllers.lqr.
lqr_gain` on the plant's integrator, measured by the same metrics code.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from plugins import plugin_env, scaffold, visible

from tsla_controllers.lqr import LqrController, lqr_gain
from tsla_msgs_py.formats import JsonObject
from tsla_plant.config import PlantConfig
from tsla_plant.disturbance import DisturbanceSchedule, Impulse
from tsla_plant.integrate import integrate
from tsla_plant.params import PendulumParams
from tsla_tools.analysis.bag_metrics import run_metrics
from tsla_tools.analysis.records import MetricOptions
from tsla_tools.experiment.offline import trajectory_run
from tsla_tools.report.metrics_file import read_metrics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PLANT = {"rate_hz": 200.0, "substeps": 5, "actuator.kind": "ideal",
         "initial_state": [0.0, 0.0, 3.141592653589793, 0.0]}
DURATION = 3.0
KNOCK = {"target": "pole", "time": 1.0, "width": 0.1, "magnitudes": [30], "unit": 0.001,
         "duration": DURATION}
SCAFFOLD_Q, SCAFFOLD_R = [1000.0, 1.0, 200.0, 1.0], 1.0


def _scenario(folder: Path) -> Path:
    data = {"name": "plugin", "plant": PLANT, "controllers": ["lqr", "mine"],
            "tests": {"impulse": KNOCK}, "metrics": {"settling_fraction": 0.02},
            "robustness": {"enabled": True, "duration": 2.0, "graph_check": 0,
                           "impulse": {"target": "pole", "magnitude": 0.3, "width": 0.1,
                                       "time": 0.5}}}
    path = folder / "plugin.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _reference_metrics() -> JsonObject:
    """The scaffolded law, written independently, on the offline core: its metrics."""
    cfg = PlantConfig.from_flat(dict(PLANT))  # type: ignore[arg-type]
    law = LqrController(K=[float(k) for k in lqr_gain(PendulumParams(), SCAFFOLD_Q,
                                                      SCAFFOLD_R)])
    knock = DisturbanceSchedule([Impulse(30 * 0.001, 0.1, "pole", 1.0)], None)
    traj = integrate(DURATION, cfg.model, cfg.initial_state, law, knock.value,
                     cfg.actuator, cfg.rate_hz, cfg.substeps)
    m = run_metrics(trajectory_run(traj, cfg), MetricOptions(settling_fraction=0.02))
    return m.response.to_dict()


def test_a_scaffolded_plugin_runs_beside_lqr_and_the_report_carries_it(
        tmp_path: Path) -> None:
    pkg = scaffold(tmp_path / "plugins", "mine")
    out = tmp_path / "out"
    tsla = str(Path(sys.executable).with_name("tsla"))
    run = subprocess.run([tsla, "experiment", str(_scenario(tmp_path)), "--out", str(out)],
                         capture_output=True, text=True, timeout=600, env=plugin_env(pkg))
    assert run.returncode == 0, run.stdout + run.stderr
    # no ANFIS listed: no stage 1, no training
    assert "stage 1" not in run.stderr and "[1/3] tests on the graph: 2 runs" in run.stderr
    assert not (out / "stage1").exists() and not (out / "model").exists()
    with visible(pkg):
        result = read_metrics(out / "metrics.json")  # read back through the record
        by = {(r.test, r.controller): r.metrics for r in result.runs}
        assert set(by) == {("impulse_30", "lqr"), ("impulse_30", "mine")}
        mine, lqr = by[("impulse_30", "mine")], by[("impulse_30", "lqr")]
        assert mine is not None and lqr is not None and result.training is None
        # the graph ran the plugin's law: the independent offline run of it, sample for sample
        ours = mine.response.to_dict()
        ref = _reference_metrics()
        assert ours.keys() == ref.keys()
        for key, value in ref.items():
            if isinstance(value, float):
                assert ours[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            else:
                assert ours[key] == value, key
        # and not LQR's (other weights): a different law, both balance
        assert mine.response.verdict == lqr.response.verdict == "stable"
        assert not np.isclose(mine.response.peak_x_m, lqr.response.peak_x_m, rtol=1e-3)
        assert set(result.summary.families["impulse"]) == {"lqr", "mine"}
        # the robustness study has the paper's set (no ANFIS: none trained) and the plugin
        rob = result.robustness
        assert rob is not None and rob.study.controllers == ("lqr", "pid", "pi", "mine")
        assert {r.controller for r in rob.study.runs} == set(rob.study.controllers)
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "| metric | PI | PID | LQR | TS-LA | MINE | paper PI | paper PID | paper TS-LA |" \
        in text
    assert "| 30 | MINE |" in text  # the per-magnitude table
    assert "## ANFIS training" not in text  # nothing was trained
    for png in ("impulse_30_mine.png", "impulse_30_lqr.png", "impulse_30_overlay.png"):
        assert (out / "figures" / png).stat().st_size > 0, png
        assert f"figures/{png}" in text, png
