"""The mpc node: start-up refusals, and a lockstep loop equal to the offline core."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest
from graph import Recorder
from helpers import nodes, start_node

from tsla_controllers.mpc import MpcConfig, MpcController
from tsla_msgs_py import topics
from tsla_msgs_py.params_client import set_parameters
from tsla_plant import integrate
from tsla_plant.actuator import ActuatorParams

pytestmark = pytest.mark.ros
MODULE = "tsla_controllers.nodes.mpc_node"
V5 = {"actuator.kind": "dc_motor", "actuator.v_max": 5.0, "track_limit": 0.5}


def _run(*params: str) -> subprocess.CompletedProcess[str]:
    args = [a for p in params for a in ("-p", p)]
    return subprocess.run([sys.executable, "-m", MODULE, "mpc", "--ros-args", *args],
                          capture_output=True, text=True, timeout=120)


def test_realtime_refuses_a_horizon_whose_median_solve_exceeds_the_tick() -> None:
    # a budget of 1e-12 ticks: any real solve exceeds it, so the refusal is certain
    proc = _run("actuator.kind:=dc_motor", "actuator.v_max:=5.0", "track_limit:=0.5",
                "horizon:=30", "realtime_budget:=1e-12")
    assert proc.returncode == 2, proc.stderr
    assert "horizon=30" in proc.stderr and "median OSQP solve" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_an_impossible_track_margin_is_refused() -> None:
    proc = _run("track_limit:=0.05", "track_margin:=0.05")
    assert proc.returncode == 2 and "track_margin" in proc.stderr
    assert "Traceback" not in proc.stderr


def _solves(rec: Recorder) -> int:
    diag = rec.diagnostics.get("tsla/controller/mpc/solver", {})
    return int(diag.get("ticks_qp", 0)) + int(diag.get("ticks_inaccurate", 0))


@pytest.mark.slow
def test_lockstep_loop_equals_the_offline_core(ros_node, tmp_path) -> None:
    """Plant (dc_motor, 5 V, track 0.5 m) + mpc + mux in lockstep from a saturating tilt;
    lockstep skips the realtime check (budget 1e-12 would refuse in realtime)."""
    tilt = [0.0, 0.0, math.pi + 0.25, 0.0]
    rec = Recorder(ros_node)
    mpc_params = {**V5, "horizon": 40, "use_sim_time": True, "realtime_budget": 1e-12}
    plant = {**V5, "mode": "lockstep", "min_subscribers": 3, "initial_state": tilt,
             "lockstep_timeout": 30.0, "stop_time": 2.0}  # a busy machine must not advance it
    mux = {"controllers": ["mpc"], "active": "mpc", "fallback": "mpc", "use_sim_time": True,
           "command_timeout": 1.0}
    with nodes(start_node(MODULE, mpc_params, name="mpc", extra=["mpc"]),
               start_node("tsla_controllers.nodes.mux_node", mux, name="mux"),
               start_node("tsla_plant.plant_node", plant, name="plant")) as procs:
        deadline = time.monotonic() + 150
        while rec.sim_time() < 2.0 and time.monotonic() < deadline:
            rec.spin_until(lambda: False, 0.05)
            assert all(p.poll() is None for p in procs), "a node died"
        # the solver's diagnostics (once a second) after the solves: the run itself may
        # take less than a second on an idle machine
        rec.spin_until(lambda: _solves(rec) > 0, 15.0)
    assert rec.sim_time() >= 2.0, "the lockstep graph did not get there in time"
    # by stamp: the plant re-sends a sample that no command has answered yet (a resend is
    # the same sample again, so the first of each stamp is kept)
    by_stamp: dict[int, np.ndarray] = {}
    for stamp, state, _effort in rec.samples:
        by_stamp.setdefault(int(stamp), state)
    ticks = sorted(round(t * 200e-9) for t in by_stamp)
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "a sample is missing"
    states = np.array([by_stamp[t] for t in sorted(by_stamp)])
    cfg = MpcConfig(actuator=ActuatorParams(kind="dc_motor", v_max=5.0), horizon=40,
                    track_limit=0.5)
    ref = integrate(2.0, initial_state=tilt, controller=MpcController(cfg),
                    actuator=cfg.actuator, track_limit=0.5)
    k0 = ticks[0]
    n = min(len(states), len(ref.states) - k0)
    np.testing.assert_allclose(states[:n], ref.states[k0:k0 + n], atol=1e-9)
    diag = rec.diagnostics["tsla/controller/mpc/solver"]
    assert _solves(rec) > 0
    assert int(diag["ticks_fallback"]) == 0 and diag["horizon"] == "40"


@pytest.mark.slow
def test_the_launcher_runs_mpc_like_any_other_controller(ros_node, tmp_path) -> None:
    """What ``tsla up --controllers lqr,mpc --controller mpc`` starts, in lockstep."""
    from tsla_tools.launch.graph import Graph, GraphSpec

    rec = Recorder(ros_node)
    # the plant is held until this test's own subscriptions have matched the controllers
    # and the mux (the plant itself waits for the joint_states subscribers only)
    plant = {**V5, "initial_state": [0.0, 0.0, math.pi + 0.2, 0.0], "min_subscribers": 5,
             "stop_time": 4.0, "hold_start": True}
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "mpc"], active="mpc",
                     # a loaded machine may take a solve past the mux's 50 ms default,
                     # and the mux would rightly fall back on the lqr
                     node_params={"plant": plant, "mpc": dict(V5),
                                  "mux": {"command_timeout": 2.0}},
                     log_dir=str(tmp_path / "logs"))
    wanted = (topics.CMD_FORCE, topics.controller_cmd_topic("lqr"),
              topics.controller_cmd_topic("mpc"))
    with Graph(spec) as graph:
        assert rec.spin_until(lambda: rec.matched(*wanted), 60.0), "no match to the graph"
        (res,) = set_parameters(ros_node, "plant", {"hold_start": False}, timeout=30.0)
        assert res.successful, res.reason
        deadline = time.monotonic() + 120
        while rec.sim_time() < 4.0 and time.monotonic() < deadline:
            rec.spin_until(lambda: False, 0.05)
            graph.check_alive()
        rec.spin_until(lambda: False, 0.5)
    assert rec.sim_time() >= 4.0
    sources = {src for _stamp, src, _wall in rec.command_meta}
    assert len(rec.command_meta) >= 200
    assert sources == {"mpc"}  # the mux forwarded the mpc's commands only
    assert len(rec.per_controller["mpc"]) >= 200 and len(rec.per_controller["lqr"]) >= 200
