"""The controls over ROS: standard parameter services and ``std_srvs/Trigger`` calls.

* switch: ``SetParameters`` on ``/<mux>/set_parameters`` with ``active`` (what
  ``ros2 param set /mux active pid`` does);
* knock: ``impulse.*`` on ``/<disturbance>/set_parameters``, then
  ``/<disturbance>/impulse`` (what ``tsla disturb impulse`` does);
* noise: ``noise.*`` on ``/<disturbance>/set_parameters`` (``tsla disturb noise``);
* reset: ``/<plant>/reset``.

Calls are made from the page's callback threads while the node's executor spins in
another: :class:`ServiceCaller` waits on the future, it never spins the node itself.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.client import Client
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from std_srvs.srv import Trigger

from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.qos import SERVICE_QOS
from tsla_tools.errors import ServiceError
from tsla_tools.view.controls import ControlResult, ParamSetting


def node_path(name: str) -> str:
    """``mux`` -> ``/mux`` (names are resolved from the root, as ``ros2 param`` does)."""
    name = name.strip().rstrip("/")
    return name if name.startswith("/") else "/" + name


class ServiceCaller:
    """Blocking service calls for threads other than the executor's.

    Parameters
    ----------
    node : rclpy.node.Node
        Spun by an executor in another thread.
    timeout : float
        Default wait for the service and for the reply [s].
    """

    def __init__(self, node: Node, timeout: float = 3.0) -> None:
        self.node = node
        self.timeout = timeout
        self._clients: dict[str, Client] = {}
        self._lock = threading.Lock()

    def _client(self, srv_type: type[object], name: str) -> Client:
        with self._lock:
            client = self._clients.get(name)
            if client is None:
                client = self._clients[name] = self.node.create_client(
                    srv_type, name, qos_profile=SERVICE_QOS)
            return client

    def prepare(self, srv_type: type[object], name: str) -> None:
        """Create the client of service ``name`` now, long before its first call.

        A client made at its first call races the server's discovery of it: rmw_fastrtps
        answers a request only once the client's reply reader has matched, and drops the
        reply after waiting 100 ms for it (ros2/rmw_fastrtps#390, #467). On a loaded machine
        that match takes longer, and the first press of "Reset plant" timed out (a
        fresh-clone CI run). Made at start, the clients have matched before anyone presses."""
        self._client(srv_type, name)

    def call(self, srv_type: type[object], name: str, request: object,
             timeout: float | None = None) -> Any:  # a reply: generated Python without types
        """The reply of service ``name``; :class:`ServiceError` if it is absent or silent."""
        wait = self.timeout if timeout is None else timeout
        client = self._client(srv_type, name)
        if not client.wait_for_service(timeout_sec=wait):
            raise ServiceError(f"no node answers {name} within {wait:g} s: is the graph "
                               "running (tsla up) in this ROS_DOMAIN_ID?")
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(wait):
            client.remove_pending_request(future)
            raise ServiceError(f"{name} did not reply within {wait:g} s")
        result = future.result()
        if result is None:
            raise ServiceError(f"{name} failed: {future.exception()}")
        return result

    def set_parameters(self, target: str, params: Sequence[tuple[str, object]]
                       ) -> list[tuple[str, object, bool, str]]:
        """``(name, value, successful, reason)`` for each parameter, in order."""
        request = SetParameters.Request(
            parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in params])
        reply = self.call(SetParameters, f"{node_path(target)}/set_parameters", request)
        return [(n, v, bool(r.successful), str(r.reason))
                for (n, v), r in zip(params, reply.results)]

    def get_parameters(self, target: str, names: Sequence[str],
                       timeout: float | None = None) -> ParamValues:
        request = GetParameters.Request(names=list(names))
        reply = self.call(GetParameters, f"{node_path(target)}/get_parameters", request,
                          timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, reply.values)}

    def trigger(self, service: str) -> tuple[bool, str]:
        reply = self.call(Trigger, service, Trigger.Request())
        return bool(reply.success), str(reply.message)

    def close(self) -> None:
        with self._lock:
            for client in self._clients.values():
                self.node.destroy_client(client)
            self._clients.clear()


def _refusal(target: str, results: list[tuple[str, object, bool, str]]) -> str | None:
    for name, value, ok, reason in results:
        if not ok:
            return f"{node_path(target)} refused {name}={value!r}: {reason or 'no reason given'}"
    return None


class GraphActions:
    """:class:`~tsla_tools.view.controls.Actions` over the graph's services.

    Parameters
    ----------
    caller : ServiceCaller
        Makes the calls.
    plant, mux, disturbance : str
        Node names.
    on_switched : callable, optional
        Called with the controller's name once the mux accepted it.
    """

    def __init__(self, caller: ServiceCaller, plant: str, mux: str, disturbance: str,
                 on_switched: Callable[[str], object] | None = None) -> None:
        self.caller = caller
        self.plant, self.mux, self.disturbance = plant, mux, disturbance
        self.on_switched = on_switched
        for srv_type, name in ((SetParameters, f"{node_path(mux)}/set_parameters"),
                               (SetParameters, f"{node_path(disturbance)}/set_parameters"),
                               (Trigger, f"{node_path(disturbance)}/impulse"),
                               (Trigger, f"{node_path(plant)}/reset")):
            caller.prepare(srv_type, name)  # matched before the first press

    def _guard(self, action: str, body: Callable[[], ControlResult]) -> ControlResult:
        try:
            return body()
        except ServiceError as exc:
            return ControlResult(False, action, str(exc))

    def switch(self, controller: str) -> ControlResult:
        def body() -> ControlResult:
            results = self.caller.set_parameters(self.mux, [("active", controller)])
            refused = _refusal(self.mux, results)
            if refused:
                return ControlResult(False, "switch", refused)
            if self.on_switched is not None:
                self.on_switched(controller)
            return ControlResult(True, "switch", f"{node_path(self.mux)} active={controller}")
        return self._guard("switch", body)

    def knock(self, params: list[ParamSetting]) -> ControlResult:
        def body() -> ControlResult:
            refused = _refusal(self.disturbance,
                               self.caller.set_parameters(self.disturbance, params))
            if refused:
                return ControlResult(False, "knock", refused)
            ok, message = self.caller.trigger(f"{node_path(self.disturbance)}/impulse")
            return ControlResult(ok, "knock", message)
        return self._guard("knock", body)

    def noise(self, params: list[ParamSetting]) -> ControlResult:
        def body() -> ControlResult:
            refused = _refusal(self.disturbance,
                               self.caller.set_parameters(self.disturbance, params))
            if refused:
                return ControlResult(False, "noise", refused)
            shown = ", ".join(f"{n}={v}" for n, v in params)
            return ControlResult(True, "noise", f"{node_path(self.disturbance)}: {shown}")
        return self._guard("noise", body)

    def reset(self) -> ControlResult:
        def body() -> ControlResult:
            ok, message = self.caller.trigger(f"{node_path(self.plant)}/reset")
            return ControlResult(ok, "reset", message)
        return self._guard("reset", body)
