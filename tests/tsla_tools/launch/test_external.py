"""External controllers: a node of the user's own, started by hand, joins the loop by topic.

The node (``external_controller.py`` beside this file) imports nothing of the project; the
launcher does not start it (``--external``). It balances the pendulum in realtime and in
lockstep, where the run equals the offline core with the same gain. In lockstep an external
controller that never starts, or starts and never answers, ends ``tsla up`` within a few
seconds with one line naming it.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from graph import Recorder
from helpers import stop

from tsla_controllers.lqr import LqrController, lqr_gain
from tsla_plant import integrate
from tsla_plant.dynamics import to_deviation
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "external_controller.py"
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"
TILT = [0.0, 0.0, math.pi + 0.1, 0.0]
TIMEOUT = 10.0
"""The mux's ``external_timeout`` in the silent-controller runs [s]: long enough for the mux
to discover a ghost that is up (DDS discovery took over 3 s on a loaded 2-core CI run)."""


def start_external(name: str, *extra: str) -> subprocess.Popen[str]:
    """The user's node, by hand (its own process group): the gain designed here from the
    project's model (what the user would compute once, offline)."""
    gain = [repr(float(k)) for k in lqr_gain()]
    return subprocess.Popen([sys.executable, str(SCRIPT), name, *gain, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def run_external(ros_node, tmp_path: Path, mode: str, seconds: float) -> Recorder:
    """A graph of lqr and the external ``mine`` (active, driving) from TILT, for
    ``seconds`` of plant time."""
    rec = Recorder(ros_node)
    proc = start_external("mine")
    # joint_states readers: lqr, mine, the mux, the disturbance node and this test
    spec = GraphSpec(mode=mode, controllers=["lqr", "mine"], active="mine",
                     external=["mine"],
                     node_params={"plant": {"initial_state": TILT, "min_subscribers": 5}},
                     log_dir=str(tmp_path / f"logs-{mode}"))
    try:
        with Graph(spec) as graph:
            assert "mine" not in graph.node_names()
            deadline = time.monotonic() + 120
            while rec.sim_time() < seconds and time.monotonic() < deadline:
                rec.spin_until(lambda: False, 0.05)
                graph.check_alive()
                assert proc.poll() is None, stop(proc)
            assert rec.spin_until(lambda: rec.diagnostics.get("tsla/mux", {}).get(
                "selected") == "mine", 5.0), rec.diagnostics.get("tsla/mux")
    finally:
        out = stop(proc)
    assert "mine: ready" in out, out
    assert rec.sim_time() >= seconds, "the graph did not get there in time"
    return rec


def test_an_external_rclpy_node_balances_the_pendulum_in_lockstep(ros_node, tmp_path) -> None:
    rec = run_external(ros_node, tmp_path, "lockstep", 5.0)
    src = {stamp: who for stamp, who, _ in rec.command_meta}
    assert set(src.values()) == {"mine"}  # it drove every sample, no fallback
    stamps, states = rec.stamps(), rec.states()
    first = np.r_[True, np.diff(stamps) != 0]  # a slow start re-sends sample 0
    stamps, states = stamps[first], states[first]
    dev = np.array([to_deviation(s) for s in states])
    assert np.max(np.abs(np.degrees(dev[stamps * 1e-9 >= 4.0, 2]))) < 0.5
    # the same gain offline: the lockstep run through a node of the user's own is the
    # offline run, sample for sample
    ref = integrate(stamps[-1] * 1e-9, initial_state=TILT, controller=LqrController())
    k0 = round(stamps[0] * 200e-9)
    np.testing.assert_allclose(states, ref.states[k0:k0 + len(states)], atol=1e-6)


def test_an_external_rclpy_node_balances_the_pendulum_in_realtime(ros_node, tmp_path) -> None:
    rec = run_external(ros_node, tmp_path, "realtime", 5.0)
    mux = rec.diagnostics["tsla/mux"]
    assert mux["fallback_engaged"] == "False" and mux["external"] == "mine", mux
    t = rec.times()
    dev = np.array([to_deviation(s) for s in rec.states()])
    assert np.max(np.abs(np.degrees(dev[:, 2]))) < 10.0  # up all along (start: 5.7 deg)
    assert np.max(np.abs(np.degrees(dev[t >= 4.0, 2]))) < 1.0
    assert np.max(np.abs(dev[t >= 4.0, 0])) < 0.05


@pytest.mark.parametrize("case", ["never_starts", "never_answers"])
def test_a_silent_external_controller_ends_a_lockstep_run_naming_it(tmp_path, case) -> None:
    proc = start_external("ghost", "--silent") if case == "never_answers" else None
    if proc is not None:  # its publisher exists before the mux's external_timeout starts
        assert proc.stdout is not None
        head = [proc.stdout.readline() for _ in range(1)]
        while "ghost: ready" not in head[-1] and head[-1] and len(head) < 50:
            head.append(proc.stdout.readline())
        assert "ghost: ready" in head[-1], "".join(head) + stop(proc)
    active = "ghost" if case == "never_answers" else "lqr"
    up = subprocess.Popen([str(TSLA), "up", "--mode", "lockstep", "--controllers",
                           "lqr,ghost", "--external", "ghost", "--controller", active,
                           "--set", f"mux:external_timeout={TIMEOUT}", "--duration", "600",
                           "--log-dir", str(tmp_path / "logs")],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True)
    try:
        _, err = up.communicate(timeout=90)  # never hangs
    except subprocess.TimeoutExpired:
        os.killpg(up.pid, signal.SIGKILL)
        _, err = up.communicate()
        pytest.fail(f"tsla up hung with a silent external controller:\n{err}")
    finally:
        if proc is not None:
            stop(proc)
    assert up.returncode != 0, err
    said = [ln for ln in err.splitlines() if "never answered" in ln]
    assert len(said) == 1, err
    assert "'ghost'" in said[0] and "controllers/ghost/cmd_force" in said[0], said
    why = "no node publishes" if case == "never_starts" else "it answered no sample"
    assert why in said[0], said
    # nothing else names it but the launcher's own banner and the status lines
    others = [ln for ln in err.splitlines() if "ghost" in ln and ln not in said
              and not ln.startswith(("not started", "t="))]
    assert not others, others
    assert "Traceback" not in err, err
