"""Sim time from the samples: a SAMPLE_CLOCK node's clock follows the stamps it is given,
with ``use_sim_time`` (live too), and it reads no ``/clock``; rclpy's default beside it."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

from tsla_msgs_py.convert import ns_to_stamp
from tsla_msgs_py.node import SpecNode
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType
from tsla_msgs_py.qos import CLOCK_QOS
from tsla_msgs_py.runtime import make_executor
from tsla_msgs_py.sim_time import SampleTimeSource

pytestmark = pytest.mark.ros

SPEC = ParamSpec("sim_time_probe", (Param("gain", ParamType.DOUBLE, 1.0, "unused"),))


class SampleClocked(SpecNode):
    SAMPLE_CLOCK = True

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(SPEC, name, **kwargs)


class Plain(SpecNode):
    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(SPEC, name, **kwargs)


def _now(node: Any) -> int:
    return int(node.get_clock().now().nanoseconds)


def _spin_for(executor: Any, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def test_a_sample_clocked_node_follows_its_samples_and_reads_no_clock(rclpy_context) -> None:
    import rclpy

    sim = [Parameter("use_sim_time", value=True)]
    sampled = SampleClocked("sim_time_sampled", parameter_overrides=sim)
    plain = Plain("sim_time_plain", parameter_overrides=sim)
    talker = rclpy.create_node("sim_time_talker")
    pub = talker.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
    executor = make_executor()
    for n in (sampled, plain, talker):
        executor.add_node(n)
    try:
        assert isinstance(sampled._time_source, SampleTimeSource)
        assert sampled.get_clock().ros_time_is_active
        # rclpy's own time source (the plain node) reads /clock; the sampled node does not
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            _spin_for(executor, 0.05)
        _spin_for(executor, 0.3)
        assert pub.get_subscription_count() == 1
        assert "/clock" not in [s.topic_name for s in sampled.subscriptions]
        pub.publish(ClockMsg(clock=ns_to_stamp(7_000_000_000)))
        deadline = time.monotonic() + 10.0
        while _now(plain) != 7_000_000_000 and time.monotonic() < deadline:
            _spin_for(executor, 0.02)
        assert _now(plain) == 7_000_000_000
        assert _now(sampled) == 0  # sim time not yet given: ROS's "uninitialised" 0
        # the stamps it is given are its time, to the nanosecond, backwards too (a restart)
        sampled.advance_clock(5_123_456_789)
        assert _now(sampled) == 5_123_456_789
        sampled.advance_clock(1_000)
        assert _now(sampled) == 1_000
        # use_sim_time off, live: the system clock, and samples do not move it
        assert sampled.set_parameters([Parameter("use_sim_time", value=False)])[0].successful
        sampled.advance_clock(9_000_000_000)
        assert abs(_now(sampled) - time.time_ns()) < 1_000_000_000
        # and on again: the samples drive it; still no /clock reader made
        assert sampled.set_parameters([Parameter("use_sim_time", value=True)])[0].successful
        sampled.advance_clock(11_000_000_000)
        assert _now(sampled) == 11_000_000_000
        _spin_for(executor, 0.3)
        assert pub.get_subscription_count() == 1
    finally:
        for n in (sampled, plain, talker):
            executor.remove_node(n)
            n.destroy_node()


def test_without_sim_time_advance_leaves_the_system_clock(rclpy_context) -> None:
    node = SampleClocked("sim_time_wall")
    try:
        assert not node.get_clock().ros_time_is_active
        node.advance_clock(42)
        assert abs(_now(node) - time.time_ns()) < 1_000_000_000
    finally:
        node.destroy_node()


def test_a_controller_node_in_sim_time_reads_the_stamp_of_the_sample_it_answered(
        rclpy_context) -> None:
    """End to end over DDS: an LQR node with ``use_sim_time`` answers a sample stamped S;
    its clock then reads S, and the answer carries S."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from tsla_controllers import registry
    from tsla_controllers.nodes.controller_node import node_class
    from tsla_msgs_py import qos, topics
    from tsla_msgs_py.convert import state_to_joint_state, wrench_to_force

    lqr = node_class(registry.get("lqr"))(
        parameter_overrides=[Parameter("use_sim_time", value=True)])
    talker = rclpy.create_node("sim_time_plant")
    got: list[int] = []
    js = talker.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
    talker.create_subscription(WrenchStamped, topics.controller_cmd_topic("lqr"),
                               lambda m: got.append(wrench_to_force(m)[1]), qos.LOOP_QOS)
    executor = make_executor()
    executor.add_node(lqr)
    executor.add_node(talker)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.02)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        deadline = time.monotonic() + 10.0
        while js.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        stamp = 3_005_000_000
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            js.publish(state_to_joint_state((0.0, 0.0, 3.1, 0.0), stamp, 0.0))
            time.sleep(0.05)
        assert got and set(got) == {stamp}
        assert _now(lqr) == stamp
    finally:
        stop.set()
        spinner.join()
        executor.remove_node(lqr)
        executor.remove_node(talker)
        lqr.destroy_node()
        talker.destroy_node()


@pytest.mark.parametrize("which", ["lqr", "pid", "mux", "disturbance", "recorder"])
def test_the_loops_nodes_in_sim_time_read_no_clock_but_the_recorder_reads_one(
        rclpy_context, tmp_path, which: str) -> None:
    """In lockstep every node runs with ``use_sim_time``: the controllers, the mux and the
    disturbance node make no ``/clock`` subscription; the recorder makes one, which both
    times and records ``/clock`` (rclpy's own second reader is not made)."""
    from tsla_controllers import registry
    from tsla_controllers.nodes.controller_node import node_class
    from tsla_controllers.nodes.mux_node import MuxNode
    from tsla_tools.nodes.disturbance_node import DisturbanceNode
    from tsla_tools.nodes.recorder_node import Recorder

    sim = [Parameter("use_sim_time", value=True)]
    make = {"lqr": lambda: node_class(registry.get("lqr"))(parameter_overrides=sim),
            "pid": lambda: node_class(registry.get("pid"))(parameter_overrides=sim),
            "mux": lambda: MuxNode(parameter_overrides=sim),
            "disturbance": lambda: DisturbanceNode(parameter_overrides=sim),
            "recorder": lambda: Recorder(parameter_overrides=[
                *sim, Parameter("output", value=str(tmp_path / "bag"))])}
    node = make[which]()
    try:
        assert node.get_clock().ros_time_is_active
        clock_readers = [s for s in node.subscriptions if s.topic_name == "/clock"]
        assert len(clock_readers) == (1 if which == "recorder" else 0)
        node.advance_clock(2_500_000_000)
        assert _now(node) == 2_500_000_000
    finally:
        node.close()
        node.destroy_node()
