"""Message <-> array conversions: round trips, conventions, large stamps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from tsla_msgs_py.convert import (
    NS_PER_S,
    disturbance_to_wrench,
    force_to_wrench,
    joint_state_to_state,
    ns_to_stamp,
    stamp_to_ns,
    state_to_joint_state,
    wrench_to_disturbance,
    wrench_to_force,
)
from tsla_msgs_py.errors import MessageError
from tsla_msgs_py.topics import JOINT_NAMES

STAMPS = [0, 1, NS_PER_S - 1, NS_PER_S, 5_000_000 * 12_345, 1_700_000_000_123_456_789,
          (2**31 - 1) * NS_PER_S + NS_PER_S - 1]  # the last: builtin_interfaces' int32 sec max


@pytest.mark.parametrize("ns", STAMPS)
def test_stamp_round_trip_is_exact(ns: int) -> None:
    stamp = ns_to_stamp(ns)
    assert 0 <= stamp.nanosec < NS_PER_S and stamp.sec == ns // NS_PER_S  # by hand
    assert stamp_to_ns(stamp) == ns
    wire = deserialize_message(serialize_message(stamp), Time)  # through CDR as well
    assert stamp_to_ns(wire) == ns


def test_state_round_trip_through_joint_state_and_cdr() -> None:
    state = (0.125, -0.5, math.pi - 0.03, 2.75)
    msg = state_to_joint_state(np.array(state), 1_234_567_890_123, applied_force=-3.5)
    assert list(msg.name) == list(JOINT_NAMES)
    assert list(msg.position) == [state[0], state[2]]  # [x, theta]
    assert list(msg.velocity) == [state[1], state[3]]
    assert list(msg.effort) == [-3.5, 0.0]
    wire = deserialize_message(serialize_message(msg), JointState)
    back, effort, stamp = joint_state_to_state(wire)
    assert tuple(back) == state and effort == -3.5 and stamp == 1_234_567_890_123


def test_joint_state_is_read_by_name_not_order() -> None:
    msg = JointState(name=["pole", "cart"], position=[3.0, 0.2], velocity=[-1.0, 0.4],
                     effort=[0.0, 7.0])
    state, effort, _ = joint_state_to_state(msg)
    assert list(state) == [0.2, 0.4, 3.0, -1.0] and effort == 7.0


def test_joint_state_without_effort_gives_nan_and_bad_ones_are_refused() -> None:
    state, effort, _ = joint_state_to_state(JointState(name=["cart", "pole"],
                                                       position=[0.0, 3.0],
                                                       velocity=[0.0, 0.0]))
    assert math.isnan(effort) and state[2] == 3.0
    with pytest.raises(MessageError, match="lack"):
        joint_state_to_state(JointState(name=["cart"], position=[0.0], velocity=[0.0]))
    with pytest.raises(MessageError, match="positions"):
        joint_state_to_state(JointState(name=["cart", "pole"], position=[0.0],
                                        velocity=[0.0, 0.0]))


def test_force_and_disturbance_wrenches_round_trip() -> None:
    force, stamp = wrench_to_force(force_to_wrench(-12.5, 987_654_321_000))
    assert (force, stamp) == (-12.5, 987_654_321_000)
    msg = disturbance_to_wrench(0.25, -0.003, 5_000_000)
    assert msg.header.frame_id == "disturbance"
    assert (msg.wrench.force.x, msg.wrench.torque.z) == (0.25, -0.003)  # the documented axes
    assert msg.wrench.force.y == msg.wrench.torque.x == 0.0
    assert wrench_to_disturbance(msg) == (0.25, -0.003, 5_000_000)
    assert force_to_wrench(1.0, 0).header.frame_id == "cart"
    assert force_to_wrench(1.0, 0, frame_id="lqr").header.frame_id == "lqr"
