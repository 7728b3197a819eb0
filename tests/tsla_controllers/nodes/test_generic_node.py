"""The generic controller node: any registered law as a real node, found by ``law:=NAME``.

Its parameters carry the record's ranges (what ``ros2 param describe`` shows, asked here
through the DescribeParameters service as that command does); it answers every sample on
``controllers/<name>/cmd_force`` with the sample's stamp and the law's force; it publishes
diagnostics. An unknown law is refused with one line naming it and the known names.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from helpers import nodes, ros_args, spin_until
from sensor_msgs.msg import JointState

from tsla_controllers import registry
from tsla_controllers.lqr import LqrController
from tsla_controllers.nodes import controller_node
from tsla_msgs_py import qos, topics
from tsla_msgs_py.convert import state_to_joint_state, wrench_to_force
from tsla_msgs_py.params_client import describe_parameters
from tsla_plant.dynamics import to_deviation

MODULE = "tsla_controllers.nodes.controller_node"
ROOT = Path(__file__).resolve().parents[3]
CONSOLE = ROOT / "ros2_ws" / "install" / "tsla_controllers" / "lib" / "tsla_controllers" / \
    "controller"
"""What ``ros2 run tsla_controllers controller`` runs: the ``controller`` console entry."""


def _start(command: list[str]) -> subprocess.Popen[str]:
    import os

    return subprocess.Popen([*command, *ros_args({"law": "lqr"})], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=os.environ.copy(),
                            start_new_session=True)


COMMANDS = {
    "python -m": [sys.executable, "-m", MODULE],
    "console entry": [sys.executable, str(CONSOLE)],
}


@pytest.mark.ros
@pytest.mark.parametrize("how", list(COMMANDS))
def test_law_lqr_runs_a_node_with_the_records_ranges_answering_every_sample_with_its_stamp(
        ros_node, how) -> None:
    if how == "console entry" and not CONSOLE.is_file():
        pytest.skip("no colcon install of tsla_controllers (make setup builds it)")
    record = registry.get("lqr")
    answers: dict[int, float] = {}
    diag: dict[str, dict[str, str]] = {}
    ros_node.create_subscription(
        WrenchStamped, topics.controller_cmd_topic("lqr"),
        lambda m: answers.__setitem__(*reversed(wrench_to_force(m))), qos.COMMAND_QOS)
    ros_node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS,
        lambda m: diag.update({s.name: {kv.key: kv.value for kv in s.values}
                               for s in m.status}), qos.DIAGNOSTICS_QOS)
    pub = ros_node.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
    with nodes(_start(COMMANDS[how])) as (proc,):
        assert spin_until(ros_node, lambda: pub.get_subscription_count() > 0
                          and ros_node.count_publishers(topics.controller_cmd_topic("lqr")) > 0,
                          30.0), proc.poll()

        # the record's parameters, with their ranges, as ros2 param describe shows them
        names = ["law", *(p.name for p in record.params)]
        described = describe_parameters(ros_node, "lqr", names)
        assert set(described) == set(names)
        assert described["law"].read_only
        ranged = [p for p in record.params if p.range is not None
                  and (p.range.low is not None or p.range.high is not None)]
        assert ranged, "the lqr record has parameters with ranges"
        for p in ranged:
            d = described[p.name]
            assert p.range is not None
            assert p.range.text() in d.additional_constraints, (p.name, d)
            if d.floating_point_range:
                (fr,) = d.floating_point_range
                assert fr.from_value == (-math.inf if p.range.low is None else p.range.low)
                assert fr.to_value == (math.inf if p.range.high is None else p.range.high)
            if p.unit:
                assert f"[{p.unit}]" in d.description

        # every sample answered, stamped with its stamp, with the law's force
        law = LqrController()
        states = [(0.01 * k, 0.0, math.pi + 0.05 - 0.002 * k, 0.1) for k in range(20)]
        for k, state in enumerate(states):
            stamp = k * 5_000_000
            pub.publish(state_to_joint_state(state, stamp, 0.0))
            assert spin_until(ros_node, lambda s=stamp: s in answers, 10.0), (k, answers)
            want = law.compute(stamp * 1e-9, to_deviation(state))
            assert answers[stamp] == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert sorted(answers) == [k * 5_000_000 for k in range(len(states))]

        assert spin_until(ros_node, lambda: int(diag.get("tsla/controller/lqr", {}).get(
            "samples", 0)) >= len(states), 5.0), diag
        values = diag["tsla/controller/lqr"]
        for key in ("law_errors", "nonfinite_outputs", "slow_calls"):
            assert values[key] == "0", values
        assert proc.poll() is None


@pytest.mark.ros
def test_an_unknown_law_exits_2_naming_it_and_the_known_laws() -> None:
    proc = subprocess.run([sys.executable, "-m", MODULE, *ros_args({"law": "lqrr"})],
                          capture_output=True, text=True, timeout=60)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert "'lqrr'" in lines[0] and "did you mean 'lqr'" in lines[0]
    for name in registry.names():
        assert name in lines[0]


def test_the_console_entry_refuses_an_unknown_or_missing_law(capsys) -> None:
    assert controller_node.main(["controller", "--ros-args", "-p", "law:=nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'nope'" in err[0] and ", ".join(registry.names()) in err[0]
    assert controller_node.main(["controller"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "law:=NAME" in err[0] and "lqr" in err[0]


def test_the_law_is_read_from_ros_args_or_a_first_word() -> None:
    assert controller_node.law_argument(["--ros-args", "-p", "law:=pid"]) == "pid"
    assert controller_node.law_argument(["--ros-args", "--param", "/lqr:law:='mine'"]) == "mine"
    assert controller_node.law_argument(["pi", "--ros-args", "-p", "x:=1"]) == "pi"
    assert controller_node.law_argument(["--ros-args", "-p", "kp:=1"]) is None
