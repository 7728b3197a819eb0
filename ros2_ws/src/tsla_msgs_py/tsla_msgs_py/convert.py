"""Conversions between the graph's messages and numpy arrays / plain numbers.

Conventions (spec, "Messages"): ``JointState`` names ``["cart", "pole"]``, position
``[x (m), theta (rad, from downward vertical, upright = pi, not wrapped)]``, velocity
``[xdot, thetadot]``, effort ``[applied cart force (N), 0]``. ``WrenchStamped``:
``wrench.force.x`` = cart force (N); for ``disturbance``, ``wrench.torque.z`` = torque on
the pole hinge (N m) positive towards increasing theta.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from tsla_msgs_py.errors import MessageError
from tsla_msgs_py.topics import JOINT_CART, JOINT_NAMES, JOINT_POLE
from tsla_msgs_py.types import FloatArray

NS_PER_S = 1_000_000_000


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> ``builtin_interfaces/Time``."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nsec)


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def state_to_joint_state(state: FloatArray | tuple[float, ...], stamp_ns: int,
                         applied_force: float) -> JointState:
    """Measured state ``[x, xdot, theta, thetadot]`` -> ``JointState``."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(state[0]), float(state[2])]
    msg.velocity = [float(state[1]), float(state[3])]
    msg.effort = [float(applied_force), 0.0]
    return msg


def joint_state_to_state(msg: JointState) -> tuple[FloatArray, float, int]:
    """``JointState`` -> (state ``[x, xdot, theta, thetadot]``, applied force, stamp ns).

    Joints are looked up by name, so the order in the message does not matter.

    Raises
    ------
    MessageError
        If a joint is missing or a field is short.
    """
    names = list(msg.name)
    try:
        ic, ip = names.index(JOINT_CART), names.index(JOINT_POLE)
    except ValueError:
        raise MessageError(f"JointState names {names} lack {list(JOINT_NAMES)}") from None
    if len(msg.position) < 2 or len(msg.velocity) < 2:
        raise MessageError(f"JointState has {len(msg.position)} positions and "
                           f"{len(msg.velocity)} velocities; 2 of each are needed")
    state = np.array([msg.position[ic], msg.velocity[ic], msg.position[ip], msg.velocity[ip]],
                     dtype=float)
    effort = float(msg.effort[ic]) if len(msg.effort) > ic else math.nan
    return state, effort, stamp_to_ns(msg.header.stamp)


def force_to_wrench(force: float, stamp_ns: int, frame_id: str = "cart") -> WrenchStamped:
    """Cart force [N] -> ``WrenchStamped`` (``wrench.force.x``)."""
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.wrench.force.x = float(force)
    return msg


def disturbance_to_wrench(force: float, torque: float, stamp_ns: int) -> WrenchStamped:
    """Disturbance (cart force [N], hinge torque [N m]) -> ``WrenchStamped``."""
    msg = force_to_wrench(force, stamp_ns, frame_id="disturbance")
    msg.wrench.torque.z = float(torque)
    return msg


def wrench_to_force(msg: WrenchStamped) -> tuple[float, int]:
    """``WrenchStamped`` -> (cart force [N], stamp ns)."""
    return float(msg.wrench.force.x), stamp_to_ns(msg.header.stamp)


def wrench_to_disturbance(msg: WrenchStamped) -> tuple[float, float, int]:
    """``WrenchStamped`` -> (cart force [N], hinge torque [N m], stamp ns)."""
    return float(msg.wrench.force.x), float(msg.wrench.torque.z), stamp_to_ns(msg.header.stamp)
