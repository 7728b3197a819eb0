"""The 1 kHz target run's topology in raw rclpy: ``python benchmarks/raw_rclpy.py run graph``.

Its roles, each a process (:func:`roles`): three controller relays (lqr active, pid and pi
on hot standby: each takes every sample and publishes its command), a disturbance relay,
and the :func:`mux` role; :mod:`raw_rclpy`'s driver plays the plant and takes the commands
and the disturbances.
"""

from __future__ import annotations

import os
import time
from typing import Any

import raw_rclpy as rr

GRAPH_CONTROLLERS = ("lqr", "pid", "pi")
"""The controllers; the first is the active one."""


def ctrl_topic(name: str) -> str:
    return f"raw/controllers/{name}/cmd_force"


def roles() -> list[list[str]]:
    """The role command lines (``raw_rclpy.py`` arguments) of the topology's processes."""
    ctrl = [ctrl_topic(c) for c in GRAPH_CONTROLLERS]
    return [*(["relay", rr.TOPIC_STATE, "js", t] for t in ctrl),
            ["mux", rr.TOPIC_CMD, ctrl[0], *ctrl[1:]],
            ["relay", rr.TOPIC_STATE, "js", rr.TOPIC_DIST]]


def mux(topic_out: str, active: str, standby: list[str], executor: str = "single") -> int:
    """The mux role: takes every sample (as the mux must, to judge the commands' stamps)
    and every controller's command; forwards the active one's."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    state_qos, cmd_qos = rr._qos()
    rclpy.init()
    node = rclpy.create_node(f"raw_mux_{os.getpid()}")
    pub = node.create_publisher(WrenchStamped, topic_out, cmd_qos)
    cpu_first: list[float] = []

    def on_sample(_msg: Any) -> None:
        if not cpu_first:
            cpu_first.append(time.process_time())

    def on_active(msg: Any) -> None:
        out = WrenchStamped()
        out.header.stamp = msg.header.stamp
        out.wrench.force.x = msg.wrench.force.x
        pub.publish(out)

    node.create_subscription(JointState, rr.TOPIC_STATE, on_sample, state_qos)
    node.create_subscription(WrenchStamped, active, on_active, cmd_qos)
    for topic in standby:
        node.create_subscription(WrenchStamped, topic, lambda _m: None, cmd_qos)
    return rr.spin_until_shutdown(node, executor, cpu_first)
