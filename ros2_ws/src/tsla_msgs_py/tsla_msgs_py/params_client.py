"""Set and get another node's parameters through the standard parameter services.

This is what ``ros2 param set /mux active pid`` does: a ``rcl_interfaces/srv/SetParameters``
call on ``/<node>/set_parameters`` (and ``ros2 param describe`` a ``DescribeParameters``
call on ``/<node>/describe_parameters``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Protocol, cast

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterDescriptor, ParameterValue, SetParametersResult
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

from tsla_msgs_py.errors import ParameterServiceError
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.qos import SERVICE_QOS

_PRIVATE: dict[int, tuple[Context, Node, SingleThreadedExecutor]] = {}


class _SetReply(Protocol):
    """What this module reads of a ``SetParameters`` reply."""

    results: Sequence[SetParametersResult]


class _GetReply(Protocol):
    """What this module reads of a ``GetParameters`` reply."""

    values: Sequence[ParameterValue]


class _DescribeReply(Protocol):
    """What this module reads of a ``DescribeParameters`` reply."""

    descriptors: Sequence[ParameterDescriptor]


def _private(node: Node) -> tuple[Node, SingleThreadedExecutor]:
    """A node of this module's own, in ``node``'s context, with an executor of its own.

    The calls go through it rather than through ``node``: a caller's node often has busy
    subscriptions (a test's recorder of every sample), and ``rclpy.spin_once`` on it takes
    one ready subscription callback per call, before any client, so a reply could wait
    behind thousands of queued samples. This node has nothing but the clients.
    """
    ctx = node.context
    key = id(ctx)
    if key not in _PRIVATE or _PRIVATE[key][0] is not ctx:
        own = rclpy.create_node(f"tsla_params_client_{os.getpid()}", context=node.context,
                                start_parameter_services=False,
                                enable_rosout=False)
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(own)
        _PRIVATE[key] = (ctx, own, executor)
    return _PRIVATE[key][1], _PRIVATE[key][2]


def _client(own: Node, srv_type: type, name: str) -> Client:
    """One client per service, kept: a new client must be discovered by the server again
    before its reply can be delivered."""
    clients: dict[tuple[type, str], Client] = own.__dict__.setdefault("_tsla_param_clients", {})
    key = (srv_type, name)
    if key not in clients:
        clients[key] = own.create_client(srv_type, name, qos_profile=SERVICE_QOS)
    return clients[key]


def _call(node: Node, srv_type: type, name: str, request: object, timeout: float,
          resend_every: float | None = None) -> object:
    """Call ``name`` (relative names resolve in ``node``'s namespace) and wait for the
    reply, for at most ``timeout`` s. The reply is the service's generated response message,
    untyped: each caller names the fields it reads (``_SetReply``, ...).

    ``resend_every`` (idempotent requests only: get, describe, a set that is): send it again
    when no reply came within this many seconds (a reply can be lost while discovery
    between the two processes is still under way, more often on a loaded machine).
    """
    own, executor = _private(node)
    full = name if name.startswith("/") else f"{node.get_namespace().rstrip('/')}/{name}"
    client = _client(own, srv_type, full)
    if not client.wait_for_service(timeout_sec=timeout):
        raise ParameterServiceError(f"no node answers {name} within {timeout:g} s: "
                                    "is the graph running (tsla up) in this ROS_DOMAIN_ID?")
    futures = [client.call_async(request)]
    start = sent = time.monotonic()
    while time.monotonic() - start < timeout:
        for future in futures:
            if future.done():
                for other in futures:
                    if other is not future:
                        client.remove_pending_request(other)
                reply: object = future.result()
                return reply
        executor.spin_once(timeout_sec=0.05)
        if resend_every is not None and time.monotonic() - sent > resend_every:
            futures.append(client.call_async(request))
            sent = time.monotonic()
    for future in futures:
        client.remove_pending_request(future)
    raise ParameterServiceError(f"{name} did not reply within {timeout:g} s")


def set_parameters(node: Node, target: str, values: Mapping[str, object],
                   timeout: float = 5.0,
                   resend_every: float | None = None) -> list[SetParametersResult]:
    """Set parameters of node ``target`` (e.g. ``"mux"`` or ``"/ns/mux"``); one result each.

    ``resend_every``: send the request again when no reply came within this many seconds
    (a request or its reply can be lost while discovery between the two processes is
    still under way). Only for values whose setting twice is the same as once.
    """
    request = SetParameters.Request()
    msgs: list[ParameterMsg] = []
    for key, value in values.items():
        msgs.append(Parameter(key, value=value).to_parameter_msg())
    request.parameters = msgs
    name = target.rstrip("/") + "/set_parameters"
    response = cast(_SetReply, _call(node, SetParameters, name, request, timeout, resend_every))
    return list(response.results)


def get_parameters(node: Node, target: str, names: list[str],
                   timeout: float = 5.0) -> ParamValues:
    """Get parameters of node ``target`` as Python values."""
    request = GetParameters.Request(names=names)
    response = cast(_GetReply, _call(node, GetParameters, target.rstrip("/") + "/get_parameters",
                                     request, timeout, resend_every=1.0))
    return {n: parameter_value_to_python(v) for n, v in zip(names, response.values)}


def describe_parameters(node: Node, target: str, names: list[str],
                        timeout: float = 5.0) -> dict[str, ParameterDescriptor]:
    """Descriptors of parameters of node ``target`` (what ``ros2 param describe`` shows)."""
    request = DescribeParameters.Request(names=names)
    response = cast(_DescribeReply, _call(node, DescribeParameters,
                                          target.rstrip("/") + "/describe_parameters",
                                          request, timeout, resend_every=1.0))
    return {d.name: d for d in response.descriptors}
