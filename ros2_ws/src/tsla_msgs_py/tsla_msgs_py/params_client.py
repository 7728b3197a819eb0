"""Set and get another node's parameters through the standard parameter services.

This is what ``ros2 param set /mux active pid`` does: a ``rcl_interfaces/srv/SetParameters``
call on ``/<node>/set_parameters``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python


class ParameterServiceError(RuntimeError):
    """The target node's parameter service did not answer."""


def _call(node: Node, srv_type: Any, name: str, request: Any, timeout: float) -> Any:
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise ParameterServiceError(f"no node answers {name} within {timeout:g} s: "
                                        "is the graph running (tsla up) in this ROS_DOMAIN_ID?")
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not future.done():
            raise ParameterServiceError(f"{name} did not reply within {timeout:g} s")
        return future.result()
    finally:
        node.destroy_client(client)


def set_parameters(node: Node, target: str, values: Mapping[str, Any],
                   timeout: float = 5.0) -> list[SetParametersResult]:
    """Set parameters of node ``target`` (e.g. ``"mux"`` or ``"/ns/mux"``); one result each."""
    request = SetParameters.Request()
    msgs: list[ParameterMsg] = []
    for key, value in values.items():
        msgs.append(Parameter(key, value=value).to_parameter_msg())
    request.parameters = msgs
    name = target.rstrip("/") + "/set_parameters"
    response = _call(node, SetParameters, name, request, timeout)
    return list(response.results)


def get_parameters(node: Node, target: str, names: list[str],
                   timeout: float = 5.0) -> dict[str, Any]:
    """Get parameters of node ``target`` as Python values."""
    request = GetParameters.Request(names=names)
    response = _call(node, GetParameters, target.rstrip("/") + "/get_parameters", request,
                     timeout)
    return {n: parameter_value_to_python(v) for n, v in zip(names, response.values)}
