"""A bag recorded while the view runs holds its markers, and independent readers (rosbags,
mcap_ros2) decode them; each marker array draws the joint_states sample it is stamped
with: the pole's centre (at l) at (x + l sin theta, z_h - l cos theta), its axis turned
about +y by pi - theta (hand-derived from the plant's kinematics, x_com = x + l sin theta,
z_com = -l cos theta below the hinge)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
import rclpy
from helpers import stop
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from viewkit import start_view
from visualization_msgs.msg import MarkerArray

from tsla_msgs_py.convert import stamp_to_ns
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
L = 0.3  # m: the default plant's model.pole_length
CART_HEIGHT = 0.08  # m: the hinge height of the drawn cart (CartPoleGeometry default)


def _by_ns(markers) -> dict:
    return {(m.ns, m.id): m for m in markers}


def test_recorded_markers_draw_the_recorded_states(ros_node, tmp_path: Path) -> None:
    bag = tmp_path / "run"
    view, _ = start_view(tmp_path / "view.log")
    seen: list[int] = []
    ros_node.create_subscription(MarkerArray, "visualization",
                                 lambda m: seen.append(stamp_to_ns(m.markers[0].header.stamp)),
                                 10)
    # joint_states subscribers: lqr, mux, disturbance, recorder, view
    plant = {"initial_state": [0.05, 0.0, math.pi + 0.2, 0.0], "min_subscribers": 5,
             "stop_time": 2.0}
    spec = GraphSpec(mode="lockstep", controllers=["lqr"], active="lqr", record=str(bag),
                     node_params={"plant": plant}, log_dir=str(tmp_path / "logs"))
    try:
        with Graph(spec) as graph:
            deadline = time.monotonic() + 120
            # the plant holds after its last sample (2 s); the view draws it last
            while not (seen and seen[-1] == 2_000_000_000) and time.monotonic() < deadline:
                rclpy.spin_once(ros_node, timeout_sec=0.05)
                graph.check_alive()
            assert seen and seen[-1] == 2_000_000_000, seen[-5:]
    finally:
        stop(view)

    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/visualization"] == "visualization_msgs/msg/MarkerArray"
        states: dict[int, tuple[float, float]] = {}
        arrays = []
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/joint_states":
                ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                states[ns] = (float(msg.position[0]), float(msg.position[1]))
            elif conn.topic == "/visualization":
                arrays.append(msg)
    assert len(arrays) >= 5
    for array in arrays:
        markers = _by_ns(array.markers)
        pole, cart = markers[("pole", 0)], markers[("cart", 0)]
        stamp = pole.header.stamp.sec * 10**9 + pole.header.stamp.nanosec
        x, theta = states[stamp]  # every array draws a recorded sample
        assert pole.header.frame_id == "world" and pole.type == 3  # CYLINDER
        assert cart.pose.position.x == pytest.approx(x, abs=1e-12)
        p, q = pole.pose.position, pole.pose.orientation
        assert p.x == pytest.approx(x + L * math.sin(theta), abs=1e-9)
        assert p.z == pytest.approx(CART_HEIGHT - L * math.cos(theta), abs=1e-9)
        assert pole.scale.z == pytest.approx(2 * L)  # the rod is 2 l long
        # rotation about +y by alpha: q = (0, sin(alpha/2), 0, cos(alpha/2))
        alpha = 2.0 * math.atan2(q.y, q.w)
        assert q.x == 0.0 and q.z == 0.0
        assert math.remainder(alpha - (math.pi - theta), 2 * math.pi) == pytest.approx(
            0.0, abs=1e-9)
        assert ("force", 0) in markers and ("track", 0) in markers

    with open(next(bag.glob("*.mcap")), "rb") as fh:  # the mcap library's own decoder
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = [m for _, ch, _, m in reader.iter_decoded_messages(topics=["/visualization"])]
    assert len(decoded) == len(arrays)
    assert {m.ns for m in decoded[-1].markers} >= {"track", "cart", "pole", "force"}
