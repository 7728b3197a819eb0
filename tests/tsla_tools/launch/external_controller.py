"""A controller node of a user's own, as docs/external.md describes it: rclpy, sensor_msgs
and geometry_msgs only, nothing of this project.

``python external_controller.py NAME K1 K2 K3 K4 [--silent]`` answers every
``joint_states`` sample with ``u = -K [x, xdot, phi, phidot]`` on
``controllers/NAME/cmd_force``, stamped with the sample's stamp (``phi = theta - pi``,
wrapped). ``--silent``: subscribe and advertise the topic, but never answer.
"""

from __future__ import annotations

import argparse
import math
import sys

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

# what the loop's nodes read joint_states with, and what the mux reads commands with
LOOP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=3,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COMMANDS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def wrap(angle: float) -> float:
    """``angle`` [rad] in (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


class StateFeedback(Node):
    def __init__(self, name: str, gain: list[float], silent: bool) -> None:
        super().__init__(f"{name}_external")
        self.gain, self.silent = gain, silent
        self.pub = self.create_publisher(WrenchStamped, f"controllers/{name}/cmd_force",
                                         COMMANDS)
        self.create_subscription(JointState, "joint_states", self.on_sample, LOOP)

    def on_sample(self, msg: JointState) -> None:
        if self.silent:
            return
        cart, pole = msg.name.index("cart"), msg.name.index("pole")
        dev = (msg.position[cart], msg.velocity[cart], wrap(msg.position[pole] - math.pi),
               msg.velocity[pole])
        k = self.gain
        out = WrenchStamped()
        out.header.stamp = msg.header.stamp  # the sample's stamp: how the loop matches it
        out.wrench.force.x = -(k[0] * dev[0] + k[1] * dev[1] + k[2] * dev[2] + k[3] * dev[3])
        self.pub.publish(out)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("name")
    parser.add_argument("gain", type=float, nargs=4)
    parser.add_argument("--silent", action="store_true")
    args, ros = parser.parse_known_args()
    rclpy.init(args=[sys.argv[0], *ros])
    node = StateFeedback(args.name, args.gain, args.silent)
    print(f"{args.name}: ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
