"""``ros2 run tsla_tools view`` (and ``tsla view``): the live page and the RViz/Foxglove markers."""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import (
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from tsla_controllers import registry
from tsla_msgs_py import qos, topics
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import Reason, read_joint_state
from tsla_msgs_py.node import NodeOptions, SpecNode
from tsla_msgs_py.paramspec import documented
from tsla_msgs_py.plant_time import PlantTime
from tsla_msgs_py.polled import PolledSubscription, received_at
from tsla_msgs_py.runtime import run_node, spin
from tsla_msgs_py.topics import VISUALIZATION
from tsla_tools.errors import ServiceError
from tsla_tools.view.buffer import Sample, StateBuffer
from tsla_tools.view.geometry import DEFAULT_POLE_LENGTH, CartPoleGeometry
from tsla_tools.view.markers import marker_array
from tsla_tools.view.page import Frame
from tsla_tools.view.ros_side import GraphActions, ServiceCaller, node_path
from tsla_tools.view.server import ViewServer
from tsla_tools.view.spec import VIEW_SPEC

"""Topic of the markers (``visualization_msgs/MarkerArray``); belongs in
:mod:`tsla_msgs_py.topics` (proposed to its owner)."""
TRUE_STATE = topics.TRUE_STATE
"""The plant's exact state when a hardware profile makes ``joint_states`` a measurement."""
TYPE_MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

VIEW_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                            reliability=ReliabilityPolicy.BEST_EFFORT)
"""The view only needs the newest samples: BEST_EFFORT matches the plant's RELIABLE
publisher and never makes it keep samples for the view. Depth 100: what a 1 kHz plant
publishes in 100 ms, five polls' worth (:data:`STATE_POLL_S`)."""
STATE_POLL_S = 0.02
"""How often the view takes the samples queued for it [s]: from subscriptions no executor
wakes for (:mod:`tsla_msgs_py.polled`), so that a 1 kHz plant costs the view 50 wake-ups a
second, not 1,000 (the charts draw at ``chart_rate``, the scene at ``fps``)."""
MARKER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE)
PLANT_GEOMETRY = ("model.pole_length", "track_limit")


def sample_from(msg: JointState) -> Sample | Reason:
    """``JointState`` -> :class:`Sample` (joints by name), or why it is refused (malformed,
    non-finite, implausible: :func:`tsla_msgs_py.inputs.read_joint_state`)."""
    values = read_joint_state(msg)
    if isinstance(values, Reason):
        return values
    return Sample(*values)


@documented(VIEW_SPEC)
class ViewNode(SpecNode):
    """Serves a live page of the loop and publishes markers of what it shows.

    Subscribes
    ----------
    ``joint_states``, ``true_state`` (sensor_msgs/JointState, BEST_EFFORT, KEEP_LAST 100)
        Taken every 20 ms from subscriptions no executor wakes for, each timed by its
        reception; drawn at ``fps`` (``true_state`` as a translucent ghost).
    ``diagnostics`` (diagnostic_msgs/DiagnosticArray, ``qos.DIAGNOSTICS_QOS``)
        ``tsla/plant`` (rate, latency) and ``tsla/mux`` (active, selected, fallback).
    ``controllers/active`` (std_msgs/String, ``qos.ACTIVE_QOS``)
        Who drives the plant, as soon as the mux switches.
    ``/parameter_events`` (rcl_interfaces/ParameterEvent)
        The plant's ``model.pole_length`` and ``track_limit`` when they change.

    Publishes
    ---------
    ``visualization`` (visualization_msgs/MarkerArray, RELIABLE, KEEP_LAST 10)
        Once per drawn frame while ``joint_states`` flows (``markers``), in ``frame_id``,
        stamped with the drawn sample's stamp: see :mod:`tsla_tools.view.markers`.

    Calls (from the page's controls)
    --------------------------------
    ``/<mux_node>/set_parameters`` (``active``), ``/<disturbance_node>/set_parameters``
    (``impulse.*``, ``noise.*``) and ``/<disturbance_node>/impulse``,
    ``/<plant_node>/reset``, ``/<plant_node>/get_parameters`` (the geometry).

    The page is served on ``bind``:``port`` (127.0.0.1: this machine only); the start-up
    line says where, and who can reach it.
    """

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(VIEW_SPEC, **kwargs)
        self._plant_time = PlantTime()  # the charts' time: since the first sample
        v = self.values
        self._plant_geometry: dict[str, float] = {}
        self._geometry_source = "default"
        self._closed = threading.Event()
        self._rejected: dict[Reason, int] = {}
        self._caller = ServiceCaller(self, v["service_timeout"])
        self._pub = self.create_publisher(MarkerArray, VISUALIZATION, MARKER_QOS)
        self.view: ViewServer = ViewServer(
            GraphActions(self._caller, v["plant_node"], v["mux_node"], v["disturbance_node"],
                         on_switched=self._switched),
            registry.NAMES, bind=v["bind"], port=v["port"], fps=v["fps"],
            chart_rate=v["chart_rate"], window=v["window"], stale_after=v["stale_after"],
            geometry=self._geometry(), force_scale=v["force_scale"], controls=v["controls"],
            on_frame=self._publish_markers, log=self.get_logger().warning)
        self._states = [
            (PolledSubscription(self, JointState, topics.JOINT_STATES, VIEW_STATE_QOS),
             self.view.joint),
            (PolledSubscription(self, JointState, TRUE_STATE, VIEW_STATE_QOS), self.view.truth)]
        self.create_timer(STATE_POLL_S, self._take_states,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                 qos.DIAGNOSTICS_QOS)
        self.create_subscription(String, topics.CONTROLLERS_ACTIVE, self._on_active,
                                 qos.ACTIVE_QOS)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameters,
                                 qos_profile_parameter_events)
        self._discovery = threading.Thread(target=self._ask_plant, daemon=True,
                                           name="tsla-view-geometry")
        self._discovery.start()
        print(self.view.binding.describe(), flush=True)

    def _switched(self, name: str) -> None:
        self.view.board.set_active(name)

    def _on_active(self, msg: String) -> None:
        self.view.board.on_active(msg.data)

    # ------------------------------------------------------------------ geometry
    def _geometry(self) -> CartPoleGeometry:
        v, plant = self.values, self._plant_geometry
        length = v["model.pole_length"] or plant.get("model.pole_length", DEFAULT_POLE_LENGTH)
        limit = v["track_limit"] or plant.get("track_limit", math.inf)
        return CartPoleGeometry(pole_length=length, track_limit=limit,
                                track_length=v["track_length"])

    def _needs_plant(self) -> bool:
        return not (self.values["model.pole_length"] and self.values["track_limit"])

    def _ask_plant(self) -> None:
        """Until the plant answers: its ``model.pole_length`` and ``track_limit``."""
        while self._needs_plant() and not self._closed.is_set():
            try:
                got = self._caller.get_parameters(self.values["plant_node"], PLANT_GEOMETRY,
                                                  timeout=1.0)
            except ServiceError:
                self._closed.wait(1.0)
                continue
            self._take_plant({k: v for k, v in got.items() if isinstance(v, (int, float))})
            return

    def _take_plant(self, values: dict[str, float]) -> None:
        if not values:
            return
        self._plant_geometry.update({k: float(v) for k, v in values.items()})
        try:
            geometry = self._geometry()
        except ValueError as exc:
            self.get_logger().warning(f"plant geometry not drawable: {exc}")
            return
        self._geometry_source = node_path(self.values["plant_node"])
        self.view.set_geometry(geometry)
        self.get_logger().info(f"geometry from {self._geometry_source}: l = "
                               f"{geometry.pole_length:g} m, track_limit = "
                               f"{geometry.track_limit:g} m")

    def _on_parameters(self, event: ParameterEvent) -> None:
        if event.node != node_path(self.values["plant_node"]):
            return
        values = {p.name: parameter_value_to_python(p.value)
                  for p in [*event.new_parameters, *event.changed_parameters]
                  if p.name in PLANT_GEOMETRY}
        self._take_plant({k: v for k, v in values.items() if isinstance(v, (int, float))})

    def check(self, values: ParamValues) -> None:
        CartPoleGeometry(pole_length=values["model.pole_length"] or DEFAULT_POLE_LENGTH,
                         track_limit=values["track_limit"] or math.inf,
                         track_length=values["track_length"])

    def apply(self, values: ParamValues, changed: set[str], prepared: None) -> None:
        self._caller.timeout = values["service_timeout"]
        self.view.stale_after = values["stale_after"]
        self.view.page.force_scale = values["force_scale"]
        self.view.set_geometry(self._geometry())

    # ------------------------------------------------------------------ topics
    def _take_states(self) -> None:
        """Take every sample queued since the last poll, each timed by its reception."""
        now, wall = time.monotonic(), time.time_ns()
        for sub, buffer in self._states:

            def sink(msg: JointState, info: Mapping[str, int | None],
                     buffer: StateBuffer = buffer) -> None:
                self._on_state(msg, buffer, received_at(info, now, wall))

            sub.take(sink)

    def _on_state(self, msg: JointState, buffer: StateBuffer, received: float) -> None:
        sample = sample_from(msg)
        if isinstance(sample, Reason):
            self._rejected[sample] = self._rejected.get(sample, 0) + 1
            self.get_logger().warning(f"refused a state message ({sample.value}); refused so "
                                      f"far: {self._rejected}", throttle_duration_sec=5.0)
            return
        self._plant_time.since(sample.stamp_ns)  # one origin for both buffers (shared stamps)
        buffer.push(replace(sample, origin_ns=self._plant_time.origin or 0), received)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.view.board.on_status(status.name, int.from_bytes(status.level, "little")
                                      if isinstance(status.level, bytes) else int(status.level),
                                      status.message, {kv.key: kv.value for kv in status.values})

    def _publish_markers(self, frame: Frame, geometry: CartPoleGeometry) -> None:
        v = self.values
        if v["markers"] and frame.sample is not None:
            self._pub.publish(marker_array(geometry, frame.sample, frame.truth,
                                           frame_id=v["frame_id"],
                                           force_scale=v["force_scale"]))

    def close(self) -> None:
        self._closed.set()
        self.view.stop()
        self._discovery.join(timeout=2.0)
        self._caller.close()

    def destroy_node(self) -> None:
        for sub, _buffer in self._states:  # before the node: no executor knows them
            sub.destroy()
        self._states = []
        super().destroy_node()


def spin_events(node: Node, stop: threading.Event) -> None:
    """Spin with rclpy's events executor where it exists (Jazzy: experimental): it takes a
    ``joint_states`` message for about a quarter of the CPU of the default executor, which
    matters at a 1 kHz plant; else with the default single-threaded one."""
    try:
        from rclpy.experimental.events_executor import EventsExecutor
    except ImportError:
        spin(node, stop)
        return
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_tools view``."""
    return run_node(ViewNode, args, body=spin_events)


if __name__ == "__main__":
    sys.exit(main())
