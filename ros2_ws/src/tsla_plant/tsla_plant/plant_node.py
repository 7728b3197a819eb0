"""ROS 2 plant node: the emulated cart-pole hardware (``ros2 run tsla_plant plant``).

ROS wiring only: the loop itself (clocks, gates, watchdog, counters) is
:class:`tsla_plant.loop.PlantLoop`, the parameters are :data:`tsla_plant.node_spec.PLANT_SPEC`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from tsla_msgs_py import inputs, qos, topics
from tsla_msgs_py.cdr import JointStateEncoder, encode_clock
from tsla_msgs_py.diagnostics import diagnostic_array
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.node import NodeOptions, SpecNode
from tsla_msgs_py.paramspec import documented
from tsla_msgs_py.polled import PolledSubscription, Sink, received_at
from tsla_msgs_py.runtime import run_node
from tsla_plant.config import PlantConfig, PlantMode
from tsla_plant.dynamics import State
from tsla_plant.gates import fifo_priority
from tsla_plant.loop import PlantLoop
from tsla_plant.node_spec import PLANT_SPEC, spec_for


@documented(PLANT_SPEC)
class PlantNode(SpecNode[PlantConfig]):
    """The emulated cart-pole: nonlinear dynamics, actuator, sampled sensors, loop clock.

    Publishes
    ---------
    ``joint_states`` (sensor_msgs/JointState, ``qos.STATE_QOS``: RELIABLE, VOLATILE,
    KEEP_LAST 10000)
        Every tick, what a driver measures (the exact state with the ``ideal`` profile;
        encoder counts, filtered velocities, delay with ``ip02``): names ``[cart, pole]``,
        position ``[x, theta]`` (theta from the downward vertical, upright = pi, not
        wrapped), velocity ``[xdot, thetadot]``, effort ``[force applied on the cart over
        the last tick (N), 0]``; stamp = ROS time: lockstep, the sim time ``k / rate_hz``;
        realtime, the system time of the tick's deadline, ``start + k / rate_hz``
        (``start``: the held sample 0 the first command answered, each re-send stamped when
        sent; or the clock's start), so the stamps agree with the receive times of a bag
        (:mod:`tsla_msgs_py.plant_time`, :func:`tsla_plant.gates.clock_origin`).
    ``true_state`` (sensor_msgs/JointState, ``qos.STATE_QOS``)
        The exact simulated state, same stamp; only when the sensors are not exact.
    ``/clock`` (rosgraph_msgs/Clock, ``qos.CLOCK_QOS``: RELIABLE, KEEP_LAST 1)
        Lockstep mode only: the plant time, before each sample.
    ``diagnostics`` (diagnostic_msgs/DiagnosticArray, ``qos.DIAGNOSTICS_QOS``: RELIABLE,
    KEEP_LAST 10)
        Once a second (wall): achieved rate, deadline misses, rejected inputs per reason
        (``rejected_*``), watchdog, trip, held start, lockstep timeouts, control latency
        (sample publish -> command arrival; the window's median/p99 and a cumulative
        histogram), the loop's delay in ticks (``delay_next_tick_share``: the window's
        share of commands applied over the tick right after their sample,
        ``delay_ticks_median``/``_p99``, ``delay_ticks_hist``; :mod:`tsla_plant.latency`),
        the largest |phi| and |x| of the window and of the run (``*_window``, ``*_run``:
        since start-up or ``~/reset``; :mod:`tsla_plant.extremes`), and the number of writers of
        ``joint_states`` and ``cmd_force`` (more than one: another graph on the domain?).

    Subscribes
    ----------
    ``cmd_force`` (geometry_msgs/WrenchStamped, ``qos.LOOP_QOS``: RELIABLE, KEEP_LAST 3;
    realtime: ``qos.TICK_QOS``, see below)
        ``wrench.force.x`` = commanded force [N], stamp = the sample it was computed
        from. Refused (counted per reason, logged once a second, never applied): not
        finite, beyond ``command_limit``, a stamp this plant never published (lockstep:
        not the current sample), older than the held command, or a different second
        command for one stamp. The first command starts the clock (held start).
    ``disturbance`` (geometry_msgs/WrenchStamped, ``qos.LOOP_QOS``: as cmd_force)
        ``force.x`` [N] on the cart, ``torque.z`` [N m] on the hinge; held until the next;
        checked like the commands.

    In lockstep the inputs arrive through the executor (they advance the loop). In
    realtime the tick thread takes them itself, right after each deadline and before the
    tick (:mod:`tsla_msgs_py.polled`), all that queued since the last tick
    (``qos.TICK_QOS``: KEEP_LAST 128, so that a flood of garbage cannot push the real
    command out before the tick): no executor wakes for them, and the control latency is
    measured to their DDS reception.

    Services
    --------
    ``~/reset`` (std_srvs/Trigger)
        Back to ``initial_state`` (plant time keeps running, so stamps stay unique).

    Time
    ----
    ``realtime``: a dedicated thread ticks on the wall clock at ``rate_hz`` with absolute
    deadlines, at SCHED_FIFO ``realtime_priority`` where the system permits it (a warning
    once, and normal scheduling, where not; the applied value is on diagnostics).
    ``lockstep``: sample k is published, and the plant advances when the command stamped
    with it (and, with ``sync_disturbance``, the disturbance) has arrived, or after
    ``lockstep_timeout`` with the held command (counted). See
    :mod:`tsla_plant.loop`.
    """

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(spec_for, node_name=topics.PLANT_NODE, **kwargs)
        cfg: PlantConfig = self.prepared
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pub_state = self.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        self._pub_true = (None if cfg.sensors.exact else
                          self.create_publisher(JointState, topics.TRUE_STATE, qos.STATE_QOS))
        self._encode_state = JointStateEncoder(topics.JOINT_NAMES)  # CDR bytes out
        self._writers = {"joint_states_writers": 1, "cmd_force_writers": 0}
        self._pub_clock = (self.create_publisher(ClockMsg, topics.CLOCK, qos.CLOCK_QOS)
                           if cfg.mode is PlantMode.LOCKSTEP else None)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DIAGNOSTICS_QOS)
        self.loop = PlantLoop(cfg, self._publish, self._graph, self._log)
        self._polled: list[tuple[PolledSubscription, Sink]] = []
        if cfg.mode is PlantMode.LOCKSTEP:  # the inputs drive the loop: callbacks
            # CDR bytes in (raw): no message objects per sample (tsla_msgs_py.cdr)
            self.create_subscription(WrenchStamped, topics.CMD_FORCE, self._on_command,
                                     qos.LOOP_QOS, raw=True)
            self.create_subscription(WrenchStamped, topics.DISTURBANCE, self._on_disturbance,
                                     qos.LOOP_QOS, raw=True)
        else:  # the tick thread takes them at each tick (tsla_msgs_py.polled)
            self._polled = [
                (PolledSubscription(self, WrenchStamped, topics.CMD_FORCE, qos.TICK_QOS,
                                    raw=True), self._on_polled_command),
                (PolledSubscription(self, WrenchStamped, topics.DISTURBANCE, qos.TICK_QOS,
                                    raw=True),
                 lambda msg, _info: self._on_disturbance(msg))]
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=qos.SERVICE_QOS)
        self._stop = threading.Event()
        self.context.on_shutdown(self._stop.set)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(1.0, self._log_rejections, clock=steady)
        self.create_timer(1.0, self._count_writers, clock=steady)
        self._thread: threading.Thread | None = None
        self._priority = 0  # the tick thread's SCHED_FIFO priority once it runs
        if self.loop.lockstep:
            self.create_timer(0.01, self.loop.watch, clock=steady)
            self.get_logger().info(
                f"lockstep plant at {cfg.rate_hz:g} Hz: waiting for "
                f"{max(1, cfg.min_subscribers)} joint_states subscriber(s) and a cmd_force "
                "publisher")
        else:
            self._thread = threading.Thread(target=self._run_realtime, daemon=True)
            self._thread.start()
            self.get_logger().info(f"realtime plant at {cfg.rate_hz:g} Hz")

    def _run_realtime(self) -> None:
        """The tick thread: its SCHED_FIFO priority first (this thread only), then the loop."""
        refused = fifo_priority(self.loop.cfg.realtime_priority)
        self._priority = 0 if refused else self.loop.cfg.realtime_priority
        if refused:
            self.get_logger().warning(refused)
        self.loop.run_realtime(self._stop, self.context.ok, self._poll)

    @property
    def polled_subscriptions(self) -> list[PolledSubscription]:
        """The subscriptions the tick thread takes from (realtime; none in lockstep)."""
        return [sub for sub, _sink in self._polled]

    def _poll(self) -> None:
        """The tick thread's take of the inputs that arrived (realtime)."""
        try:
            for sub, sink in self._polled:
                sub.take(sink)
        except Exception:
            if self._stop.is_set() or not self.context.ok():
                return  # shutting down: the subscriptions went away under us
            raise

    def _on_polled_command(self, msg: bytes, info: Mapping[str, int | None]) -> None:
        self._on_command(msg, received_at(info, self.loop.clock(), time.time_ns()))

    # ------------------------------------------------------------------ parameters
    def check(self, values: ParamValues) -> PlantConfig:
        return PlantConfig.from_flat(values)

    def apply(self, values: ParamValues, changed: set[str], prepared: PlantConfig) -> None:
        if self._pub_true is None and not prepared.sensors.exact:
            self._pub_true = self.create_publisher(JointState, topics.TRUE_STATE, qos.STATE_QOS)
        self.loop.configure(prepared)

    # ------------------------------------------------------------------ wiring
    def _publish(self, stamp: int, state: State, applied: float, true: State | None) -> None:
        sec, nsec = divmod(stamp, inputs.NS_PER_S)
        if self._pub_clock is not None:
            self._pub_clock.publish(encode_clock(sec, nsec))
        encode = self._encode_state
        applied_effort = (applied, 0.0)
        self._pub_state.publish(encode(sec, nsec, (state[0], state[2]), (state[1], state[3]),
                                       applied_effort))
        if true is not None and self._pub_true is not None:
            self._pub_true.publish(encode(sec, nsec, (true[0], true[2]), (true[1], true[3]),
                                          applied_effort))

    def _graph(self) -> tuple[int, int]:
        return self._pub_state.get_subscription_count(), self.count_publishers(topics.CMD_FORCE)

    def _log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses a severity change at a call site
        if level == "error":
            self.get_logger().error(text)
        elif level == "warn":
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _on_command(self, msg: bytes, received: float | None = None) -> None:
        got = inputs.read_force(msg, self.loop.cfg.command_limit)
        if isinstance(got, inputs.Reason):
            self.loop.reject_command(got)
        else:
            self.loop.on_command(got[1], got[0], received)

    def _on_disturbance(self, msg: bytes) -> None:
        limits = inputs.Limits(force=self.loop.cfg.command_limit)
        got = inputs.read_disturbance(msg, limits)
        if isinstance(got, inputs.Reason):
            self.loop.reject_disturbance(got)
        else:
            self.loop.on_disturbance(got[1], got[2], got[0])

    def _count_writers(self) -> None:
        """One writer per topic: the plant writes joint_states, the mux cmd_force."""
        js = self.count_publishers(topics.JOINT_STATES)
        cmd = self.count_publishers(topics.CMD_FORCE)
        if js > 1 and self._writers["joint_states_writers"] <= 1:
            self.get_logger().error(
                f"{js} writers on joint_states: another plant on this ROS_DOMAIN_ID? Its "
                "samples reach this graph's controllers; stop it or move one graph to "
                "another ROS_DOMAIN_ID")
        if cmd > 1 and self._writers["cmd_force_writers"] <= 1:
            self.get_logger().error(f"{cmd} writers on cmd_force (the mux should be the only "
                                    "one): commands not stamped with this plant's samples "
                                    "are refused")
        self._writers = {"joint_states_writers": js, "cmd_force_writers": cmd}

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = True
        response.message = self.loop.reset()
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ reporting
    def diagnostics_values(self) -> dict[str, float | int | bool | str]:
        return {**self.loop.diagnostics(), **self._writers, "realtime_priority": self._priority,
                "second_plant": self._writers["joint_states_writers"] > 1}

    def _publish_diagnostics(self) -> None:
        values = self.diagnostics_values()
        status = DiagnosticStatus(name="tsla/plant", hardware_id="tsla/plant")
        if values["diverged"]:
            status.level, status.message = DiagnosticStatus.ERROR, "state diverged"
        elif values["fallen"]:
            status.level, status.message = DiagnosticStatus.ERROR, "the pendulum fell"
        elif values["tripped"]:
            status.level, status.message = DiagnosticStatus.ERROR, "track limit tripped"
        elif values["watchdog_active"]:
            status.level, status.message = DiagnosticStatus.WARN, "watchdog: no fresh command"
        else:
            status.level, status.message = DiagnosticStatus.OK, "running"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._pub_diag.publish(diagnostic_array(self, status))

    def _log_rejections(self) -> None:
        for line in self.loop.log_lines():
            self.get_logger().warning(line)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def destroy_node(self) -> None:
        self.close()  # the tick thread first: it takes from the polled subscriptions
        for sub, _sink in self._polled:
            sub.destroy()
        self._polled = []
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_plant plant``."""
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
