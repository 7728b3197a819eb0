"""The nmpc node: registered like every controller, refuses bad parameters with their ranges,
balances in the launcher's lockstep graph exactly as on the offline core, and reports its
solve-time percentiles and missed samples in realtime."""

from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest
from graph import Recorder
from helpers import nodes, start_node

from tsla_controllers import registry
from tsla_controllers.nmpc import NmpcConfig, NmpcController
from tsla_controllers.nodes.nmpc_node import SOLVER_STATUS
from tsla_msgs_py import topics
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.params_client import set_parameters
from tsla_plant import integrate

MODULE = "tsla_controllers.nodes.nmpc_node"
#: a short, coarse horizon keeps the solves quick (1.6 s in 20 intervals)
QUICK: dict[str, Any] = {"horizon": 20, "interval": 0.08}


def test_nmpc_is_a_registered_controller_with_its_own_node() -> None:
    rec = registry.get("nmpc")
    assert rec.display == "NMPC" and rec.batched is None and not rec.needs_model
    assert rec.node == f"{MODULE}:NmpcNode"
    assert {"horizon", "interval", "Q", "R", "actuator.v_max", "track_limit"} <= {
        p.name for p in rec.params}
    assert "nmpc = tsla_controllers.node_specs:NMPC" in registry.source("nmpc")


@pytest.mark.parametrize(("name", "value", "range_text"), [
    ("horizon", 1, "[2, 400]"), ("horizon", 500, "[2, 400]"), ("interval", 0.9, "(0, 0.5]"),
    ("substeps", 0, "[1, 20]"), ("max_iter", 0, "[1, 10000]"), ("tol", 2.0, "[1e-12, 1]"),
    ("R", 0.0, "> 0"), ("time_budget", -1.0, ">= 0")])
def test_the_records_spec_refuses_bad_parameters_with_their_range(
        name: str, value: object, range_text: str) -> None:
    with pytest.raises(ParamError) as err:
        registry.get("nmpc").spec().validate({name: value})
    assert f"{name}={value}" in str(err.value) and range_text in str(err.value)


def test_copies_and_pickles_are_fresh_laws_of_the_same_config() -> None:
    law = registry.get("nmpc").factory(registry.get("nmpc").spec().validate({"horizon": 8}))
    assert isinstance(law, NmpcController)
    first = law.step([0.0, 0.0, 0.1, 0.0]).force
    for other in (copy.deepcopy(law), pickle.loads(pickle.dumps(law))):
        assert other.config == law.config and other._w is None
        assert other.step([0.0, 0.0, 0.1, 0.0]).force == first


@pytest.mark.ros
def test_the_node_refuses_a_bad_horizon_with_its_range() -> None:
    proc = subprocess.run([sys.executable, "-m", MODULE, "--ros-args", "-p", "horizon:=1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "horizon=1" in proc.stderr and "[2, 400]" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_the_launcher_runs_nmpc_in_lockstep_equal_to_the_offline_core(ros_node,
                                                                      tmp_path) -> None:
    """What ``tsla up --controllers lqr,nmpc --controller nmpc --mode lockstep`` starts:
    the nmpc drives every sample, the pendulum is upright at the end, and the trajectory is
    the offline core's with the same law (IPOPT is deterministic)."""
    from tsla_tools.launch.graph import Graph, GraphSpec

    tilt = [0.0, 0.0, math.pi + 0.25, 0.0]
    rec = Recorder(ros_node)
    plant = {"initial_state": tilt, "min_subscribers": 5, "stop_time": 2.0,
             "hold_start": True}
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "nmpc"], active="nmpc",
                     # a loaded machine may take a solve past the lockstep mux's 1 s
                     node_params={"plant": plant, "nmpc": dict(QUICK),
                                  "mux": {"command_timeout": 5.0}},
                     log_dir=str(tmp_path / "logs"))
    wanted = (topics.CMD_FORCE, topics.controller_cmd_topic("lqr"),
              topics.controller_cmd_topic("nmpc"))
    with Graph(spec) as graph:
        assert rec.spin_until(lambda: rec.matched(*wanted), 60.0), "no match to the graph"
        (res,) = set_parameters(ros_node, "plant", {"hold_start": False}, timeout=30.0)
        assert res.successful, res.reason
        deadline = time.monotonic() + 120
        while rec.sim_time() < 2.0 and time.monotonic() < deadline:
            rec.spin_until(lambda: False, 0.05)
            graph.check_alive()
        rec.spin_until(lambda: int(rec.diagnostics.get(SOLVER_STATUS, {}).get(
            "ticks_nlp", 0)) >= 400, 15.0)
    assert rec.sim_time() >= 2.0, "the lockstep graph did not get there in time"
    assert {src for _stamp, src, _wall in rec.command_meta} == {"nmpc"}
    by_stamp: dict[int, np.ndarray] = {}
    for stamp, state, _effort in rec.samples:
        by_stamp.setdefault(int(stamp), state)
    ticks = sorted(round(t * 200e-9) for t in by_stamp)
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "a sample is missing"
    states = np.array([by_stamp[t] for t in sorted(by_stamp)])
    law = NmpcController(NmpcConfig(horizon=QUICK["horizon"], interval=QUICK["interval"]))
    ref = integrate(2.0, initial_state=tuple(tilt), controller=law)  # type: ignore[arg-type]
    n = min(len(states), len(ref.states) - ticks[0])
    np.testing.assert_allclose(states[:n], ref.states[ticks[0]:ticks[0] + n], atol=1e-9)
    assert abs(states[-1, 2] - math.pi) < math.radians(2)  # upright
    diag = rec.diagnostics[SOLVER_STATUS]
    assert diag["ticks_fallback"] == "0" and diag["realtime"] == "False"
    assert diag["missed_late"] == "0" and diag["missed_skipped"] == "0"
    assert float(diag["total_solve_ms_p50"]) <= float(diag["total_solve_ms_p99"]) \
        <= float(diag["total_solve_ms_max"])


@pytest.mark.ros
@pytest.mark.slow
def test_realtime_reports_solve_percentiles_and_the_samples_it_missed(ros_node) -> None:
    """At 1 kHz a 40-interval solve is longer than the 1 ms tick: the node counts the late
    answers and the samples it never saw, and reports p50/p99/max of its solves."""
    rec = Recorder(ros_node)
    fast = {"rate_hz": 1000.0}
    plant = {**fast, "mode": "realtime", "initial_state": [0.0, 0.0, math.pi + 0.05, 0.0],
             "min_subscribers": 2, "stop_time": 3.0}
    mux = {"controllers": ["nmpc"], "active": "nmpc", "fallback": "nmpc"}

    def reported() -> bool:
        d = rec.diagnostics.get(SOLVER_STATUS, {})
        return int(d.get("solves", 0)) > 20 and int(d.get("missed_late", 0)) > 0
    with nodes(start_node(MODULE, {**fast, "horizon": 40}, name="nmpc"),
               start_node("tsla_controllers.nodes.mux_node", mux, name="mux"),
               start_node("tsla_plant.plant_node", plant, name="plant")):
        assert rec.spin_until(reported, 60.0), rec.diagnostics.get(SOLVER_STATUS)
    d = rec.diagnostics[SOLVER_STATUS]
    assert d["realtime"] == "True" and float(d["tick_ms"]) == pytest.approx(1.0)
    p50, p99, top = (float(d[f"total_solve_ms_{k}"]) for k in ("p50", "p99", "max"))
    assert 1.0 < p50 <= p99 <= top  # every solve here takes longer than the tick
    assert int(d["missed_skipped"]) > 0  # the plant went on while the node solved
