"""``tsla experiment`` with an external controller: the user's own rclpy node, started by hand
on the experiment's ROS domain, answers the graph runs of ``mine`` (``external: [mine]``).

The node is ``tests/tsla_tools/launch/external_controller.py`` (nothing of the project),
with the LQR gain of the nominal model for other weights than the paper's,
``Q = diag(1000, 1, 200, 1)``, ``R = 1``. The independent reference is that law written
here (:class:`tsla_controllers.lqr.LqrController` with that gain) on the plant's
integrator, measured by the same metrics code: the lockstep run through the user's node
is the offline run, so the metrics agree to rounding.
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from helpers import stop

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

NODE = Path(__file__).resolve().parents[1] / "launch" / "external_controller.py"
PLANT = {"rate_hz": 200.0, "substeps": 5, "actuator.kind": "ideal",
         "initial_state": [0.0, 0.0, 3.141592653589793, 0.0]}
DURATION = 3.0
KNOCK = {"target": "pole", "time": 1.0, "width": 0.1, "magnitudes": [30], "unit": 0.001,
         "duration": DURATION}
NOISE = {"target": "pole", "power": 1.0e-4, "ts": 0.01, "seed": 1, "duration": DURATION}
GAIN = [float(k) for k in lqr_gain(PendulumParams(), [1000.0, 1.0, 200.0, 1.0], 1.0)]


def _scenario(folder: Path) -> Path:
    data = {"name": "external", "plant": PLANT, "controllers": ["lqr", "mine"],
            "external": ["mine"], "tests": {"impulse": KNOCK, "noise": NOISE},
            "metrics": {"settling_fraction": 0.02},
            "robustness": {"enabled": True, "duration": 2.0, "graph_check": 0,
                           "impulse": {"target": "pole", "magnitude": 0.3, "width": 0.1,
                                       "time": 0.5}},
            "animations": {"controller": "mine", "seconds": 1.0, "fps": 5.0, "width": 96,
                           "height": 64}}
    path = folder / "external.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _start_node() -> subprocess.Popen[str]:
    """The user's node, by hand (its own process group), on this test's ROS domain; returns
    once it says it is ready."""
    proc = subprocess.Popen([sys.executable, str(NODE), "mine", *map(repr, GAIN)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    assert proc.stdout is not None
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], deadline - time.monotonic())
        line = proc.stdout.readline() if ready else ""
        if "mine: ready" in line:
            return proc
        if not line and proc.poll() is not None:
            break
    stop(proc)
    pytest.fail("the external node did not come up")


def _reference_metrics() -> JsonObject:
    """The node's law, written independently, on the offline core: its impulse metrics."""
    cfg = PlantConfig.from_flat(dict(PLANT))  # type: ignore[arg-type]
    knock = DisturbanceSchedule([Impulse(30 * 0.001, 0.1, "pole", 1.0)], None)
    traj = integrate(DURATION, cfg.model, cfg.initial_state, LqrController(K=GAIN),
                     knock.value, cfg.actuator, cfg.rate_hz, cfg.substeps)
    m = run_metrics(trajectory_run(traj, cfg), MetricOptions(settling_fraction=0.02))
    return m.response.to_dict()


def test_an_external_node_runs_in_the_experiment_tests_and_report(tmp_path: Path) -> None:
    out = tmp_path / "out"
    tsla = str(Path(sys.executable).with_name("tsla"))
    node = _start_node()
    try:
        # --jobs 2 asked: the runs must reach the node on this domain, so one at a time
        run = subprocess.run([tsla, "experiment", str(_scenario(tmp_path)), "--out", str(out),
                              "--jobs", "2"], capture_output=True, text=True, timeout=300)
    finally:
        stop(node)
    assert run.returncode == 0, run.stdout + run.stderr
    err = run.stderr
    domain = os.environ["ROS_DOMAIN_ID"]
    assert (f"external controller(s) mine: not started here; every graph run one at a time "
            f"on ROS_DOMAIN_ID={domain}, where their node must run (--jobs 2 ignored)") in err
    assert "mine: skipped by the robustness study (their law is outside the project)" in err
    assert "at a time (a ROS domain each)" not in err  # no pool
    assert not (out / "stage1").exists() and not (out / "model").exists()

    result = read_metrics(out / "metrics.json")  # read back through the record
    by = {(r.test, r.controller): r.metrics for r in result.runs}
    assert set(by) == {(t, c) for t in ("impulse_30", "noise") for c in ("lqr", "mine")}
    assert result.scenario is not None and result.scenario.external == ("mine",)
    for test in ("impulse_30", "noise"):
        m = by[(test, "mine")]
        assert m is not None and m.response.verdict == "stable", (test, m)
        assert m.response.peak_phi_deg < 5.0, (test, m.response.peak_phi_deg)
    # the graph ran the node's law: the independent offline run of it
    mine = by[("impulse_30", "mine")]
    assert mine is not None
    ours, ref = mine.response.to_dict(), _reference_metrics()
    assert ours.keys() == ref.keys()
    for key, value in ref.items():
        if isinstance(value, float):
            assert ours[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert ours[key] == value, key
    # the study skipped it: the paper's set only (no ANFIS: none trained)
    rob = result.robustness
    assert rob is not None and "mine" not in rob.study.controllers
    assert {a.controller for a in result.animations} == {"mine"}
    assert all((out / a.path).stat().st_size > 0 for a in result.animations)

    text = (out / "report.md").read_text(encoding="utf-8")
    assert "| 30 | MINE |" in text  # the per-magnitude table
    assert ("External controllers (a node of the user's own, docs/external.md): MINE; the "
            "tests ran them on the graph, skipped by the robustness study because the law "
            "is outside the project.") in text
    for png in ("impulse_30_mine.png", "impulse_30_overlay.png"):
        assert (out / "figures" / png).stat().st_size > 0, png
        assert f"figures/{png}" in text, png
