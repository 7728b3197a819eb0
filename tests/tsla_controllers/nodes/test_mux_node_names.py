"""The mux node as a process: its descriptors list the names ``active`` and ``fallback``
take (read through rcl_interfaces' DescribeParameters service, as ``ros2 param describe``
does); a switch to a controller no node publishes for is taken, warned about in one line
and counted; ``tsla status`` shows it; SIGTERM is one log line."""

from __future__ import annotations

import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import nodes, spin_until, start_node, stop
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.parameter import Parameter

from tsla_tools.launch.status import StatusView

pytestmark = pytest.mark.ros
PARAMS = {"controllers": ["lqr", "pid"], "active": "lqr", "fallback": "lqr"}


def _call(node, srv_type, name: str, request):
    client = node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=20.0), f"{name} is not offered"
        future = client.call_async(request)
        assert spin_until(node, future.done, 20.0), f"{name} did not answer"
        return future.result()
    finally:
        node.destroy_client(client)


def test_descriptors_list_the_names_and_an_unpublished_switch_is_warned_and_counted(
        ros_node) -> None:
    mux_diag: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "tsla/mux":
                mux_diag.clear()
                mux_diag.update({kv.key: kv.value for kv in status.values})

    ros_node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
    view = StatusView(ros_node)
    with nodes(start_node("tsla_controllers.nodes.mux_node", PARAMS)) as (proc,):
        got = _call(ros_node, DescribeParameters, "/mux/describe_parameters",
                    DescribeParameters.Request(names=["active", "fallback", "external"]))
        active, fallback, external = got.descriptors
        assert "must be one of 'lqr', 'pid', 'none'" in active.additional_constraints
        assert "must be one of 'lqr', 'pid'" in fallback.additional_constraints
        assert "'none'" not in fallback.additional_constraints
        assert "each one of 'lqr', 'pid'" in external.additional_constraints

        request = SetParameters.Request(parameters=[Parameter("active", value="pid")
                                                    .to_parameter_msg()])
        result = _call(ros_node, SetParameters, "/mux/set_parameters", request).results[0]
        assert result.successful, result.reason  # warned and counted, not refused
        assert spin_until(ros_node, lambda: mux_diag.get("unpublished_switches") == "1"
                          and view.diag.get("tsla/mux", {}).get("unpublished_switches") == "1",
                          10.0), mux_diag
        assert mux_diag["last_unpublished_switch"] == "pid"
        assert mux_diag["pid_writers"] == "0"
        alarms = view.alarms()
        assert any(a.startswith("NO PUBLISHER for the active controller pid") for a in alarms)
        output = stop(proc, signal.SIGTERM)
    warned = [ln for ln in output.splitlines()
              if "active='pid': no node publishes controllers/pid/cmd_force" in ln]
    assert len(warned) == 1 and "[WARN]" in warned[0], output
    assert "the fallback 'lqr' drives the plant" in warned[0]
    stops = [ln for ln in output.splitlines() if "stopping: SIGTERM received" in ln]
    assert len(stops) == 1 and "[mux]" in stops[0], output
