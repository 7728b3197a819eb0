"""PolledSubscription: an rcl subscription of the node that no executor wakes for."""

from __future__ import annotations

import threading
import time

import pytest
from geometry_msgs.msg import WrenchStamped

from tsla_msgs_py import qos
from tsla_msgs_py.polled import PolledSubscription, received_at
from tsla_msgs_py.runtime import make_executor


def test_received_at_maps_the_dds_reception_onto_the_monotonic_clock() -> None:
    # the system clock reads 5,000 ns after the reception: 5 us before "now"
    assert received_at({"received_timestamp": 1_000_000_000}, 42.0, 1_000_005_000) == \
        pytest.approx(42.0 - 5e-6, abs=1e-12)
    assert received_at({"received_timestamp": 0}, 42.0, 10) == 42.0  # none given: now
    assert received_at({}, 42.0, 10) == 42.0
    # a reception stamped after the take (clock steps) is taken as now, never later
    assert received_at({"received_timestamp": 2_000}, 42.0, 1_000) == 42.0


@pytest.mark.ros
def test_polled_messages_wait_for_take_and_the_executor_never_runs_them(rclpy_context) -> None:
    import rclpy

    node = rclpy.create_node("polled_owner")
    talker = rclpy.create_node("polled_talker")
    callbacks: list[object] = []
    # a subscription the executor does know, for contrast: it must see the same messages
    seen = node.create_subscription(WrenchStamped, "polled_topic", callbacks.append,
                                    qos.LOOP_QOS)
    polled = PolledSubscription(node, WrenchStamped, "polled_topic", qos.LOOP_QOS)
    pub = talker.create_publisher(WrenchStamped, "polled_topic", qos.LOOP_QOS)
    executor = make_executor()  # the nodes' default (rclpy's EventsExecutor)
    executor.add_node(node)
    executor.add_node(talker)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        # the graph shows the owner as the subscriber
        names = [i.node_name for i in node.get_subscriptions_info_by_topic("/polled_topic")]
        assert names.count("polled_owner") == 2
        # the readers' side of both matches (what the writer sends before a reader has
        # matched it is not delivered to that reader)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not (
                seen.get_publisher_count() >= 1 and polled.handle.get_publisher_count() >= 1):
            time.sleep(0.02)
        assert seen.get_publisher_count() >= 1 and polled.handle.get_publisher_count() >= 1
        sent_ns = time.time_ns()
        for k in range(3):  # LOOP_QOS keeps the last 3
            msg = WrenchStamped()
            msg.wrench.force.x = float(k)
            pub.publish(msg)
        deadline = time.monotonic() + 5
        while len(callbacks) < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(callbacks) == 3  # the executor ran the registered subscription...
        got: list[tuple[float, int]] = []
        n = polled.take(lambda m, info: got.append((m.wrench.force.x,
                                                    int(info["received_timestamp"]))))
        # ... and left the polled one's messages queued for the take, in order
        assert n == 3 and [f for f, _ in got] == [0.0, 1.0, 2.0]
        assert all(sent_ns <= r <= time.time_ns() for _, r in got)
        assert polled.take(lambda m, info: got.append((0.0, 0))) == 0  # emptied
    finally:
        stop.set()
        thread.join(timeout=2)
        polled.destroy()
        node.destroy_node()
        talker.destroy_node()
