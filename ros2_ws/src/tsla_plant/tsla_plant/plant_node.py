"""ROS 2 plant node: the emulated cart-pole hardware (``ros2 run tsla_plant plant``)."""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from tsla_msgs_py import qos, topics
from tsla_msgs_py.convert import (
    ns_to_stamp,
    state_to_joint_state,
    wrench_to_disturbance,
    wrench_to_force,
)
from tsla_msgs_py.runtime import describe, run_node
from tsla_plant.config import PlantConfig, PlantMode
from tsla_plant.errors import ParameterError
from tsla_plant.simulator import PlantSim, as_state

_DESCRIPTIONS: dict[str, str] = {
    "model.cart_mass": "M, cart mass [kg] (> 0)",
    "model.pole_mass": "m, pendulum mass [kg] (> 0)",
    "model.cart_friction": "b, cart viscous friction [N s/m] (>= 0)",
    "model.pole_length": "l, hinge to pendulum centre of mass [m] (> 0)",
    "model.pole_inertia": "I, pendulum inertia about its centre of mass [kg m^2] (> 0)",
    "model.gravity": "g [m/s^2] (> 0)",
    "actuator.kind": "ideal | dc_motor",
    "actuator.motor_resistance": "Rm [ohm]",
    "actuator.torque_constant": "Kt [N m/A]",
    "actuator.back_emf_constant": "Km [V s/rad]",
    "actuator.gear_ratio": "Kg [-]",
    "actuator.pinion_radius": "r_mp [m]",
    "actuator.gearbox_efficiency": "eta_g (0, 1]",
    "actuator.motor_efficiency": "eta_m (0, 1]",
    "actuator.v_max": "amplifier saturation [V]",
    "actuator.back_emf_compensation": "add the back-EMF term when converting force to volts",
    "rate_hz": "control rate [Hz], (0, 1000] (start-up only)",
    "substeps": "RK4 steps per tick (start-up only)",
    "mode": "realtime | lockstep (start-up only)",
    "initial_state": "[x, xdot, theta, thetadot], theta from downward vertical (upright = pi)",
    "track_limit": "trip the amplifier off at |x| beyond this [m] (.inf: none)",
    "watchdog_timeout": "no fresh command for this long [s]: output zero (<= 0: off)",
    "lockstep_timeout": "lockstep: wall seconds to wait for the matching command",
    "sync_disturbance": "lockstep: also wait for the disturbance stamped with the sample",
    "min_subscribers": "joint_states subscribers (and a cmd_force publisher) needed before the "
                       "clock starts (lockstep: at least 1; realtime: 0 = start at once)",
    "start_delay": "wall seconds to wait after the graph is connected, before the first tick",
    "stop_time": "plant time of the last sample [s]; the plant then holds (.inf: never)",
    "hold_start": "do not start the clock while true (a launcher releases it, live)",
}
_START_ONLY = ("rate_hz", "substeps", "mode")
STARTUP_RESEND = 5.0
"""Lockstep: wall seconds before the first sample is sent again if nobody answered it."""


class PlantNode(Node):
    """The emulated cart-pole: nonlinear dynamics, actuator, sampled sensors, loop clock.

    Publishes
    ---------
    ``joint_states`` (sensor_msgs/JointState, RELIABLE, KEEP_LAST 20)
        Every tick: names ``[cart, pole]``, position ``[x, theta]`` (theta from the
        downward vertical, upright = pi, not wrapped), velocity ``[xdot, thetadot]``,
        effort ``[force applied on the cart over the last tick (N), 0]``; stamp = plant
        time ``k / rate_hz``.
    ``/clock`` (rosgraph_msgs/Clock, RELIABLE, KEEP_LAST 1)
        Lockstep mode only: the plant time, before each sample.
    ``diagnostics`` (diagnostic_msgs/DiagnosticArray)
        Once a second (wall): achieved rate, deadline misses, rejected inputs, watchdog,
        trip, lockstep timeouts, control latency (sample publish -> command arrival).

    Subscribes
    ----------
    ``cmd_force`` (geometry_msgs/WrenchStamped, RELIABLE)
        ``wrench.force.x`` = commanded force [N], stamp = the sample it was computed
        from. Non-finite values are rejected, counted and logged once per second.
    ``disturbance`` (geometry_msgs/WrenchStamped)
        ``force.x`` [N] on the cart, ``torque.z`` [N m] on the hinge; held until the next.

    Services
    --------
    ``~/reset`` (std_srvs/Trigger)
        Back to ``initial_state`` (plant time keeps running, so stamps stay unique).

    Parameters
    ----------
    See ``_DESCRIPTIONS`` (``ros2 param describe`` shows them): ``model.*``,
    ``actuator.*``, ``rate_hz``, ``substeps``, ``mode``, ``initial_state``,
    ``track_limit``, ``watchdog_timeout``, ``lockstep_timeout``, ``sync_disturbance``,
    ``min_subscribers``, ``start_delay``. Invalid values are refused with the reason, at
    start-up and when set live; ``rate_hz``, ``substeps`` and ``mode`` are start-up only.

    Time
    ----
    ``realtime``: a dedicated thread ticks on the wall clock at ``rate_hz`` with absolute
    deadlines. ``lockstep``: sample k is published, and the plant advances when the
    command stamped with it (and, with ``sync_disturbance``, the disturbance) has arrived,
    or after ``lockstep_timeout`` with the held command (counted).
    """

    def __init__(self) -> None:
        super().__init__("plant")
        self._lock = threading.RLock()
        self._declaring = True
        self.add_on_set_parameters_callback(self._on_set_parameters)
        defaults = PlantConfig().to_flat()
        for name, value in defaults.items():
            default = value
            if isinstance(value, float) and math.isinf(value):
                default = math.inf
            self.declare_parameter(name, default, describe(_DESCRIPTIONS.get(name, name)))
        self._declaring = False
        self.cfg = self._config_from_params({})
        self.hold_was_set = self.cfg.hold_start
        self.sim = PlantSim(self.cfg.model, self.cfg.actuator, rate_hz=self.cfg.rate_hz,
                            substeps=self.cfg.substeps, initial_state=self.cfg.initial_state,
                            track_limit=self.cfg.track_limit)
        self.lockstep = self.cfg.mode is PlantMode.LOCKSTEP
        steady = Clock(clock_type=ClockType.STEADY_TIME)

        self._pub_state = self.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        self._pub_clock = (self.create_publisher(ClockMsg, topics.CLOCK, qos.CLOCK_QOS)
                           if self.lockstep else None)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DIAGNOSTICS_QOS)
        self.create_subscription(WrenchStamped, topics.CMD_FORCE, self._on_command,
                                 qos.COMMAND_QOS)
        self.create_subscription(WrenchStamped, topics.DISTURBANCE, self._on_disturbance,
                                 qos.DISTURBANCE_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)

        # Inputs (zero-order hold) and bookkeeping.
        self._command = 0.0
        self._command_stamp = -1
        self._command_wall = -math.inf
        self._dist = (0.0, 0.0)
        self._dist_stamp = -1
        self._applied = 0.0
        self._published_at: OrderedDict[int, float] = OrderedDict()
        self._latencies: list[float] = []
        self._counts = {"ticks": 0, "deadline_misses": 0, "rejected_commands": 0,
                        "rejected_disturbances": 0, "late_commands": 0, "watchdog_trips": 0,
                        "lockstep_timeouts": 0, "startup_retries": 0}
        self._rejected_since_log = 0
        self._watchdog_active = False
        self._window_ticks = 0
        self._window_start = time.monotonic()
        self._last_rate = 0.0
        self._started = False
        self._first_command_seen = False
        self._sample_wall = time.monotonic()
        self._stop = threading.Event()
        self.context.on_shutdown(self._stop.set)

        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(1.0, self._log_rejections, clock=steady)
        self._ready_since: float | None = None
        if self.lockstep:
            self.create_timer(0.01, self._lockstep_watch, clock=steady)
            self.get_logger().info(
                f"lockstep plant at {self.cfg.rate_hz:g} Hz: waiting for "
                f"{max(1, self.cfg.min_subscribers)} joint_states subscriber(s) and a cmd_force "
                "publisher")
        else:
            self._thread = threading.Thread(target=self._realtime_loop, daemon=True)
            self._thread.start()
            self.get_logger().info(f"realtime plant at {self.cfg.rate_hz:g} Hz")

    # ------------------------------------------------------------------ parameters
    def _config_from_params(self, changes: dict[str, Any]) -> PlantConfig:
        values: dict[str, Any] = {}
        for name in PlantConfig().to_flat():
            if self.has_parameter(name):
                values[name] = self.get_parameter(name).value
        values.update(changes)
        return PlantConfig.from_flat(values)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        if not self._declaring:
            for name in _START_ONLY:
                if name in changes and changes[name] != self.get_parameter(name).value:
                    return SetParametersResult(
                        successful=False,
                        reason=f"{name} is set at start-up only (restart the plant to change it)")
        try:
            cfg = self._config_from_params(changes)
        except (ParameterError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if not self._declaring:
            with self._lock:
                self.cfg = cfg
                self.sim.params = cfg.model
                self.sim.actuator.params = cfg.actuator
                self.sim.track_limit = cfg.track_limit
                self.sim.initial_state = as_state(cfg.initial_state)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _on_command(self, msg: WrenchStamped) -> None:
        force, stamp = wrench_to_force(msg)
        now = time.monotonic()
        with self._lock:
            if not math.isfinite(force):
                self._counts["rejected_commands"] += 1
                self._rejected_since_log += 1
                return
            sent = self._published_at.get(stamp)
            if sent is not None:
                self._latencies.append(now - sent)
            if self.lockstep:
                current = self.cfg.stamp_ns(self.sim.tick_count)
                if stamp != current:
                    self._counts["late_commands"] += 1
                    return
            self._command, self._command_stamp, self._command_wall = force, stamp, now
            self._first_command_seen = True
            if self.lockstep:
                self._try_advance()

    def _on_disturbance(self, msg: WrenchStamped) -> None:
        force, torque, stamp = wrench_to_disturbance(msg)
        with self._lock:
            if not (math.isfinite(force) and math.isfinite(torque)):
                self._counts["rejected_disturbances"] += 1
                self._rejected_since_log += 1
                return
            self._dist, self._dist_stamp = (force, torque), stamp
            if self.lockstep and self.cfg.sync_disturbance:
                self._try_advance()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self.sim.state = self.sim.initial_state
            self.sim.tripped = False
            self.sim.diverged = False
            self._diverged_logged = self._trip_logged = False
            self._applied = 0.0
        response.success = True
        response.message = f"reset to initial_state {list(self.sim.initial_state)}"
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ the loop
    def _held_command(self, now_ns: int, wall: float) -> float:
        """The command to apply now: the held one, or zero if the watchdog has fired."""
        timeout = self.cfg.watchdog_timeout
        if timeout <= 0:
            return self._command
        if self.lockstep:
            stale = self._command_stamp < 0 or (now_ns - self._command_stamp) > timeout * 1e9
        else:
            stale = (wall - self._command_wall) > timeout
        if stale and not self._watchdog_active and self._command_stamp >= 0:
            self._counts["watchdog_trips"] += 1
            self.get_logger().warn(f"watchdog: no fresh command for {timeout:g} s; output zero")
        self._watchdog_active = stale
        return 0.0 if stale else self._command

    def _tick_and_publish(self, wall: float) -> None:
        """Advance one tick with the held inputs, then publish the new sample."""
        if self.sim.tick_count >= self.cfg.last_tick:
            if not getattr(self, "_stop_logged", False):
                self._stop_logged = True
                self.get_logger().info(f"stop_time {self.cfg.stop_time:g} s reached: holding")
            return
        now_ns = self.cfg.stamp_ns(self.sim.tick_count)
        command = self._held_command(now_ns, wall)
        dist = self._dist
        res = self.sim.tick(command, dist[0], dist[1])
        if res.tripped and not getattr(self, "_trip_logged", False):
            self._trip_logged = True
            self.get_logger().error(f"track limit {self.cfg.track_limit:g} m crossed at "
                                    f"x={self.sim.state[0]:.3f} m: amplifier disabled")
        if res.diverged and not getattr(self, "_diverged_logged", False):
            self._diverged_logged = True
            self.get_logger().error("the state diverged (the pendulum fell and the loop ran "
                                    "away): simulation frozen until ~/reset")
        self._applied = res.applied_force
        self._counts["ticks"] += 1
        self._window_ticks += 1
        self._publish_sample()

    def _publish_sample(self) -> None:
        stamp = self.cfg.stamp_ns(self.sim.tick_count)
        if self._pub_clock is not None:
            self._pub_clock.publish(ClockMsg(clock=ns_to_stamp(stamp)))
        msg = state_to_joint_state(self.sim.state, stamp, self._applied)
        self._published_at[stamp] = time.monotonic()
        while len(self._published_at) > 200:
            self._published_at.popitem(last=False)
        self._sample_wall = time.monotonic()
        self._pub_state.publish(msg)

    def _realtime_loop(self) -> None:
        period = 1.0 / self.cfg.rate_hz
        while not self._stop.is_set():
            with self._lock:
                if self._graph_ready(time.monotonic()):
                    break
            time.sleep(0.01)
        if self.cfg.min_subscribers > 0 or self.hold_was_set:
            # Armed start: hold sample 0 until a command for it has come back, so the loop
            # is closed before the clock runs (a tilted start must not fall meanwhile).
            sent = -math.inf
            while not self._stop.is_set() and not self._first_command_seen:
                if time.monotonic() - sent > 0.5:
                    with self._lock:
                        self._publish_sample()
                    sent = time.monotonic()
                time.sleep(0.005)
            self.get_logger().info("realtime: the loop is closed, the clock starts")
        self._started = True
        start = time.monotonic()
        self._window_start = start
        with self._lock:
            self._command_wall = start  # the watchdog counts from the start of the clock
            self._publish_sample()
        k = 0
        while not self._stop.is_set():
            k += 1
            deadline = start + k * period
            delay = deadline - time.monotonic()
            if delay > 0.002:
                time.sleep(delay - 0.001)
            while time.monotonic() < deadline:
                pass
            now = time.monotonic()
            if now - deadline > period:
                self._counts["deadline_misses"] += 1
                missed = int((now - deadline) / period)
                k += missed  # skip the missed ticks' slots: the plant lives on wall time
            try:
                with self._lock:
                    self._tick_and_publish(now)
            except Exception:
                if self._stop.is_set() or not self.context.ok():
                    break  # shutting down: the context went away under us
                raise

    def _graph_ready(self, now: float) -> bool:
        """The start gate: enough joint_states subscribers (and a command publisher), held
        for ``start_delay``. Lockstep always waits for at least one of each; realtime only
        when ``min_subscribers > 0`` (a hardware-like "armed" start)."""
        if self.cfg.hold_start:
            self._ready_since = None
            return False
        need_subs = max(self.cfg.min_subscribers, 1 if self.lockstep else 0)
        need_cmd = self.lockstep or self.cfg.min_subscribers > 0 or self.hold_was_set
        ready = (self._pub_state.get_subscription_count() >= need_subs
                 and (not need_cmd or self.count_publishers(topics.CMD_FORCE) >= 1))
        if not ready:
            self._ready_since = None
            return False
        if self._ready_since is None:
            self._ready_since = now
        return now - self._ready_since >= self.cfg.start_delay

    def _lockstep_watch(self) -> None:
        with self._lock:
            now = time.monotonic()
            if not self._started:
                if not self._graph_ready(now):
                    return
                self._started = True
                self._window_start = now
                self.get_logger().info("lockstep: graph connected, publishing the first sample")
                self._publish_sample()
                return
            if self.sim.tick_count >= self.cfg.last_tick:
                return  # stop_time reached: nothing more to wait for
            if now - self._sample_wall < self.cfg.lockstep_timeout:
                return
            if not self._first_command_seen:
                if now - self._sample_wall < max(self.cfg.lockstep_timeout, STARTUP_RESEND):
                    return  # a graph that has just started can be slow to answer
                self._counts["startup_retries"] += 1
                self._publish_sample()  # nobody answered the first sample yet: send it again
                return
            self._counts["lockstep_timeouts"] += 1
            self._tick_and_publish(now)

    def _try_advance(self) -> None:
        """Lockstep: advance if every awaited input for the current sample is here."""
        current = self.cfg.stamp_ns(self.sim.tick_count)
        if not self._started or self._command_stamp != current:
            return
        if self.cfg.sync_disturbance and self._dist_stamp != current:
            return
        self._tick_and_publish(time.monotonic())

    # ------------------------------------------------------------------ reporting
    def diagnostics_values(self) -> dict[str, float | int | bool]:
        now = time.monotonic()
        with self._lock:
            span = now - self._window_start
            if span > 0:
                self._last_rate = self._window_ticks / span
            self._window_ticks = 0
            self._window_start = now
            lat = sorted(self._latencies)
            self._latencies = []
            values: dict[str, float | int | bool] = dict(self._counts)
            values.update({
                "rate_hz_target": self.cfg.rate_hz,
                "rate_hz_achieved": round(self._last_rate, 3),
                "sim_time": self.sim.time,
                "watchdog_active": self._watchdog_active,
                "tripped": self.sim.tripped,
                "diverged": self.sim.diverged,
                "latency_samples": len(lat),
                "latency_ms_median": round(1e3 * lat[len(lat) // 2], 4) if lat else math.nan,
                "latency_ms_p99": (round(1e3 * lat[int(0.99 * (len(lat) - 1))], 4)
                                   if lat else math.nan),
                "latency_ms_max": round(1e3 * lat[-1], 4) if lat else math.nan,
                "mode": self.cfg.mode.value,  # type: ignore[dict-item]
            })
        return values

    def _publish_diagnostics(self) -> None:
        values = self.diagnostics_values()
        status = DiagnosticStatus(name="tsla/plant", hardware_id="cart-pole")
        if values["diverged"]:
            status.level, status.message = DiagnosticStatus.ERROR, "state diverged"
        elif values["tripped"]:
            status.level, status.message = DiagnosticStatus.ERROR, "track limit tripped"
        elif values["watchdog_active"]:
            status.level, status.message = DiagnosticStatus.WARN, "watchdog: no fresh command"
        else:
            status.level, status.message = DiagnosticStatus.OK, "running"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(arr)

    def _log_rejections(self) -> None:
        with self._lock:
            n, self._rejected_since_log = self._rejected_since_log, 0
        if n:
            self.get_logger().warn(f"rejected {n} non-finite input(s) in the last second "
                                   f"(total commands {self._counts['rejected_commands']}, "
                                   f"disturbances {self._counts['rejected_disturbances']})")

    def close(self) -> None:
        self._stop.set()
        thread = getattr(self, "_thread", None)
        if thread is not None:
            thread.join(timeout=1.0)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_plant plant``."""
    return run_node(PlantNode, args)  # run_node refuses a ValueError at start-up


if __name__ == "__main__":
    raise SystemExit(main())
