"""The loop's nodes composed in one process (``tsla up --compose``): the same graph.

The composed lockstep graph must give the offline core's trajectory sample for sample, as
the separate processes do (tests/tsla_controllers/nodes/test_loop.py); its nodes keep
their names, parameters and services; a bad parameter is refused with its name.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from graph import Recorder

from tsla_controllers.lqr import LqrController
from tsla_msgs_py.params_client import get_parameters
from tsla_plant import integrate
from tsla_tools.errors import UsageError
from tsla_tools.launch.compose import ComposedNode, ComposePlan, composable, node_class
from tsla_tools.launch.graph import COMPOSED, Graph, GraphSpec

TILT = [0.0, 0.0, math.pi + 0.1, 0.0]


def test_a_plan_round_trips_through_its_file(tmp_path: Path) -> None:
    plan = ComposePlan((ComposedNode("lqr", {"q_diag": [1.0, 2.0, 3.0, 4.0]}),
                        ComposedNode("plant", {"rate_hz": 1000.0, "mode": "realtime",
                                               "substeps": 1, "hold_start": True})),
                       params_file="/x/params.yaml")
    back = ComposePlan.read(plan.write(tmp_path / "plan.json"))
    assert back == ComposePlan.from_dict(plan.to_dict())
    assert back.to_dict() == plan.to_dict()
    assert isinstance(back.nodes[1].params["rate_hz"], float)  # 1000.0 stays a double
    assert isinstance(back.nodes[1].params["substeps"], int)


def test_an_unreadable_plan_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "plan.json"
    bad.write_text("{\"nodes\": [{\"params\": {}}]}")  # a node without a name
    with pytest.raises(UsageError, match=r"plan\.json"):
        ComposePlan.read(bad)
    with pytest.raises(UsageError, match="recorder"):
        node_class("recorder")


def test_the_graph_composes_the_loop_and_keeps_the_recorder_apart(tmp_path: Path) -> None:
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "pid"], record=str(tmp_path / "bag"),
                     view=True, log_dir=str(tmp_path / "logs"), compose=True,
                     node_params={"plant": {"rate_hz": 500.0}})
    g = Graph(spec)
    assert g.processes() == ["recorder", "view", COMPOSED]
    assert g.composed() == ["lqr", "pid", "mux", "disturbance", "plant"]
    assert [g.process_of(n) for n in ("recorder", "plant", "lqr")] == ["recorder", COMPOSED,
                                                                         COMPOSED]
    cmd = g.command(COMPOSED)
    plan = ComposePlan.read(Path(cmd[-1]))
    assert [n.name for n in plan.nodes] == g.composed()
    assert all(n.params == g.params_for(n.name) for n in plan.nodes)  # what -p would give
    assert not composable("recorder") and not composable("view") and composable("anfis")
    realtime = Graph(GraphSpec(mode="realtime", compose=True, log_dir=str(tmp_path / "l1")))
    assert realtime.processes() == ["plant", COMPOSED]  # its deadline thread keeps its GIL
    assert realtime.composed() == ["lqr", "pi", "pid", "mux", "disturbance"]
    assert Graph(GraphSpec(log_dir=str(tmp_path / "l2"))).processes() == \
        ["lqr", "pi", "pid", "mux", "disturbance", "plant"]


@pytest.mark.ros
@pytest.mark.slow
def test_the_composed_lockstep_graph_equals_the_offline_core(ros_node, tmp_path: Path) -> None:
    rec = Recorder(ros_node)
    # joint_states subscribers: 3 controllers, mux, disturbance, this test's recorder
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "pi", "pid"], active="lqr",
                     node_params={"plant": {"initial_state": TILT, "min_subscribers": 6}},
                     log_dir=str(tmp_path / "logs"), compose=True)
    with Graph(spec) as graph:
        assert list(graph.procs) == [COMPOSED]  # one process for the whole loop
        deadline = time.monotonic() + 120
        while rec.sim_time() < 6.0 and time.monotonic() < deadline:
            rec.spin_until(lambda: False, 0.01)
            graph.check_alive()
        got = get_parameters(ros_node, "plant", ["rate_hz", "mode"])
        assert got == {"rate_hz": 200.0, "mode": "lockstep"}  # its services answer
        assert get_parameters(ros_node, "mux", ["active"]) == {"active": "lqr"}
    assert graph.exit_codes == {COMPOSED: 0}
    assert rec.sim_time() >= 6.0, graph.log_tail(COMPOSED)
    stamps, states = rec.stamps(), rec.states()
    repeat = np.r_[False, np.diff(stamps) == 0]  # the plant's start-up re-send of sample 0
    assert np.all(stamps[repeat] == 0)
    stamps, states = stamps[~repeat], states[~repeat]
    assert np.array_equal(np.diff(stamps), np.full(len(stamps) - 1, 5_000_000))  # no gap
    ref = integrate(stamps[-1] * 1e-9, initial_state=TILT, controller=LqrController())
    k0 = round(stamps[0] * 200e-9)
    np.testing.assert_allclose(states, ref.states[k0:k0 + len(states)], atol=1e-6)


@pytest.mark.ros
def test_a_bad_parameter_stops_the_composed_process_with_its_name(tmp_path: Path) -> None:
    plan = ComposePlan((ComposedNode("lqr"), ComposedNode("plant", {"rate_hz": -5.0})))
    path = plan.write(tmp_path / "plan.json")
    res = subprocess.run([sys.executable, "-m", "tsla_tools.launch.compose", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stderr
    assert "rate_hz" in res.stderr and "-5" in res.stderr, res.stderr
