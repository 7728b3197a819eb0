"""A burst of service requests is answered in full: 200 asynchronous ``~/impulse`` calls to
the disturbance node and 200 ``~/reset`` calls to the plant, each sent before any answer
came, all get their answer, to a client as deep as the services (the project's clients use
``qos.SERVICE_QOS``); the default service depth of 10 answered 16 of 200."""

from __future__ import annotations

import pytest
from helpers import nodes, spin_until, start_node
from std_srvs.srv import Trigger

from tsla_msgs_py.qos import SERVICE_QOS

pytestmark = pytest.mark.ros
BURST = 200


@pytest.mark.parametrize(("module", "service"), [
    ("tsla_tools.nodes.disturbance_node", "/disturbance/impulse"),
    ("tsla_plant.plant_node", "/plant/reset"),
])
def test_every_request_of_a_burst_is_answered(ros_node, module: str, service: str) -> None:
    with nodes(start_node(module)) as (proc,):
        client = ros_node.create_client(Trigger, service, qos_profile=SERVICE_QOS)
        assert client.wait_for_service(timeout_sec=60.0), proc.stdout
        futures = [client.call_async(Trigger.Request()) for _ in range(BURST)]
        assert spin_until(ros_node, lambda: all(f.done() for f in futures), 60.0)
        answered = [f.result() for f in futures]
        assert len(answered) == BURST and all(r is not None for r in answered)
        ros_node.destroy_client(client)
