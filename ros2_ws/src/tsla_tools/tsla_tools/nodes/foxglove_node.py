"""``ros2 run tsla_tools foxglove`` (and ``tsla up --foxglove``): the graph served to Foxglove."""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tsla_msgs_py import qos, topics
from tsla_msgs_py.cdr import decode_joint_state
from tsla_msgs_py.errors import CdrError, NodeConfigError
from tsla_msgs_py.node import NodeOptions, SpecNode
from tsla_msgs_py.paramspec import documented
from tsla_msgs_py.polled import PolledSubscription
from tsla_msgs_py.runtime import run_node
from tsla_tools.view.buffer import Sample
from tsla_tools.view.foxglove import (
    FOXGLOVE_SPEC,
    FoxgloveLink,
    channel_specs,
    header_stamp_ns,
)
from tsla_tools.view.geometry import CartPoleGeometry
from tsla_tools.view.markers import marker_array

READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                        reliability=ReliabilityPolicy.BEST_EFFORT)
"""An observer's reader: BEST_EFFORT never makes a RELIABLE writer keep samples for it;
200 deep holds what a 1 kHz topic queues between two takes at the lowest ``rate``
divided by 5."""
TYPES = {topics.TYPE_JOINT_STATE: JointState, topics.TYPE_WRENCH_STAMPED: WrenchStamped,
         topics.TYPE_DIAGNOSTIC_ARRAY: DiagnosticArray, topics.TYPE_STRING: String}


@documented(FOXGLOVE_SPEC)
class FoxgloveNode(SpecNode):
    """Serves the graph's topics to Foxglove over its WebSocket protocol (foxglove-sdk).

    Subscribes (CDR bytes, taken ``rate`` times a second by a timer: no executor wake-up
    per message; BEST_EFFORT, KEEP_LAST 200; ``controllers/active`` with
    ``qos.ACTIVE_QOS``)
        ``joint_states``, ``true_state`` (sensor_msgs/JointState), ``cmd_force``,
        ``controllers/<name>/cmd_force`` for each of ``controllers``, ``disturbance``
        (geometry_msgs/WrenchStamped), ``diagnostics`` (diagnostic_msgs/DiagnosticArray),
        ``controllers/active`` (std_msgs/String).

    Serves (WebSocket on ``bind``:``port``, subprotocol ``foxglove.sdk.v1``)
        One channel per topic above, named by its absolute topic, ``cdr`` messages with
        the ``ros2msg`` schema a rosbag2 MCAP stores; each message's log time is its
        header stamp (the node's clock for ``controllers/active``, and for a zero stamp).
        ``/visualization`` (visualization_msgs/MarkerArray): the cart-pole drawn from the
        newest ``joint_states`` (and ``true_state``) at ``rate`` (``markers``).

    Publishes nothing on ROS. With ``use_sim_time`` its clock follows the samples' stamps
    (:mod:`tsla_msgs_py.sim_time`). The start-up line says where Foxglove connects.
    """

    SAMPLE_CLOCK = True  # the node's clock: the plant time of the newest sample

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(FOXGLOVE_SPEC, **kwargs)
        v = self.values
        specs = channel_specs(v["controllers"])
        try:
            self.link = FoxgloveLink(specs, bind=v["bind"], port=v["port"],
                                     name=self.get_fully_qualified_name())
        except Exception as exc:  # the SDK's own error for an address it cannot bind
            raise NodeConfigError(f"foxglove: cannot serve on {v['bind']}:{v['port']} "
                                  f"({exc}): choose another -p port:= or -p bind:=") from None
        self._subs: list[tuple[PolledSubscription, str, bool]] = []
        for spec in specs:
            if spec.type_name not in TYPES:
                continue  # the markers: drawn here
            profile = qos.ACTIVE_QOS if spec.topic.endswith(topics.CONTROLLERS_ACTIVE) \
                else READER_QOS
            sub = PolledSubscription(self, TYPES[spec.type_name], spec.topic.lstrip("/"),
                                     profile, raw=True)
            self._subs.append((sub, spec.topic, spec.stamped))
        self._newest: dict[str, bytes] = {}
        self.create_timer(1.0 / v["rate"], self._pump,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        print(self.link.describe(), flush=True)

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _pump(self) -> None:
        """Take what every reader queued, send it, then draw the markers."""
        for sub, topic, stamped in self._subs:
            def sink(data: bytes, _info: Mapping[str, int | None], topic: str = topic,
                     stamped: bool = stamped) -> None:
                stamp = header_stamp_ns(data) if stamped else 0
                self.link.log(topic, data, stamp or self._now_ns())
                self._newest[topic] = data
            sub.take(sink)
        newest = self._newest.get("/" + topics.JOINT_STATES)
        if newest is not None:
            sample = _sample(newest)
            if sample is not None:
                self.advance_clock(sample.stamp_ns)
                if self.values["markers"]:
                    self._draw(sample)

    def _draw(self, sample: Sample) -> None:
        v = self.values
        geometry = CartPoleGeometry(pole_length=v["model.pole_length"],
                                    track_limit=v["track_limit"])
        truth_bytes = self._newest.get("/" + topics.TRUE_STATE)
        truth = _sample(truth_bytes) if truth_bytes is not None else None
        markers = marker_array(geometry, sample, truth, frame_id=v["frame_id"])
        self.link.log("/" + topics.VISUALIZATION, serialize_message(markers), sample.stamp_ns)

    def close(self) -> None:
        self.link.stop()

    def destroy_node(self) -> None:
        for sub, _topic, _stamped in self._subs:
            sub.destroy()
        self._subs = []
        super().destroy_node()


def _sample(data: bytes) -> Sample | None:
    try:
        sec, nsec, names, pos, vel, eff = decode_joint_state(data)
        ic, ip = list(names).index(topics.JOINT_CART), list(names).index(topics.JOINT_POLE)
        return Sample(sec * 1_000_000_000 + nsec, pos[ic], vel[ic], pos[ip], vel[ip],
                      eff[ic] if len(eff) > ic else float("nan"))
    except (CdrError, ValueError, IndexError):
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_tools foxglove``."""
    return run_node(FoxgloveNode, args)


if __name__ == "__main__":
    sys.exit(main())
