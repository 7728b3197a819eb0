"""Controller nodes: ``ros2 run tsla_controllers lqr | pi | pid | anfis``.

Each node is a thin adapter: its parameters are its spec in
:mod:`tsla_controllers.node_specs`, which also builds its control law from them. It
converts every ``joint_states`` sample to the deviation state, calls the law and
publishes ``controllers/<name>/cmd_force`` stamped with the sample's stamp. Every
controller runs all the time (hot standby); while it is not the mux's active controller
it tracks the force the plant reports as applied, so that a switch to it is bumpless.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any, ClassVar, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tsla_controllers.base import Controller, FloatArray, output_stage
from tsla_controllers.node_specs import ANFIS_SPEC, LAWS, LQR_SPEC, PI_SPEC, PID_SPEC
from tsla_msgs_py import inputs, qos, topics
from tsla_msgs_py.cdr import WrenchEncoder
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import Reason, RejectLog, SampleClock
from tsla_msgs_py.node import SpecNode
from tsla_msgs_py.paramspec import ParamSpec, documented
from tsla_msgs_py.runtime import run_node
from tsla_plant.dynamics import wrap_angle


class ControllerNode(SpecNode):
    """A control law on the graph (each subclass is one controller and lists its params).

    Subscribes
    ----------
    ``joint_states`` (sensor_msgs/JointState, ``qos.LOOP_QOS``: RELIABLE, KEEP_LAST 3)
        Every sample; the deviation state ``[x, xdot, phi, phidot]`` is computed from it.
        Refused before any work (counted per reason, logged once a second; the law never
        sees them): malformed, non-finite or implausible samples, stamps off the plant's
        clock (the far future, the past), and a second, different sample for a stamp
        already answered (a re-send of the same sample is answered again, with the same
        command, without stepping the law).
    ``controllers/active`` (std_msgs/String, ``qos.ACTIVE_QOS``: RELIABLE, TRANSIENT_LOCAL,
    KEEP_LAST 1)
        The mux's active controller; when it is not this one, the law tracks the applied
        force (``effort[cart]``) for a bumpless start.
    No ``/clock``: with ``use_sim_time`` the node's clock reads the stamp of the last
    accepted sample, the plant time the plant published ``/clock`` with
    (:mod:`tsla_msgs_py.sim_time`).

    Publishes
    ---------
    ``controllers/<name>/cmd_force`` (geometry_msgs/WrenchStamped, ``qos.COMMAND_QOS``:
    RELIABLE, KEEP_LAST 10000)
        ``wrench.force.x`` = force [N]; ``header.stamp`` = the sample's stamp. A
        non-finite output is never published (counted and logged instead).
    ``diagnostics`` (diagnostic_msgs/DiagnosticArray, ``qos.DIAGNOSTICS_QOS``), once a second
        Samples, compute time per sample (median, max) [us], non-finite outputs (after one
        the law is reset, so that it recovers), rejected samples (``rejected_*``), writers of
        its own command topic (more than one: someone else publishes there).

    A live parameter change builds a new law (and so resets its state); a change that
    cannot build one is refused with the reason and the running law is kept.
    """

    SPEC: ClassVar[ParamSpec]
    SAMPLE_CLOCK = True  # every time is a sample's stamp; timers on the steady clock

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.SPEC, **kwargs)
        self.law_name = self.SPEC.node
        self.law: Controller = self.prepared
        self.active = False
        self._costs: list[float] = []
        self._samples = 0
        self._bad_outputs = 0
        self._implausible_outputs = 0
        self._plant_clock = SampleClock()
        self._rejects = RejectLog("joint_states samples")
        self._last: tuple[int, tuple[float, float, float, float], float] | None = None
        self._writers = 1
        self._topic = topics.controller_cmd_topic(self.law_name)
        self._pub = self.create_publisher(WrenchStamped, self._topic, qos.COMMAND_QOS)
        self._encode = WrenchEncoder()  # CDR bytes: no message object per sample
        self._diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                           qos.DIAGNOSTICS_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, qos.LOOP_QOS,
                                 raw=True)  # CDR bytes (tsla_msgs_py.cdr)
        self.create_subscription(String, topics.CONTROLLERS_ACTIVE, self._on_active,
                                 qos.ACTIVE_QOS)
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"{self.law_name} controller ready (hot standby)")

    def check(self, values: ParamValues) -> Controller:
        return LAWS[self.SPEC.node](values)

    def apply(self, values: ParamValues, changed: set[str], prepared: Any) -> None:
        self.law = prepared
        self.get_logger().info(f"parameters changed: {sorted(changed)}")

    def _on_active(self, msg: String) -> None:
        self.active = msg.data == self.law_name

    def _on_state(self, msg: bytes) -> None:
        got = inputs.read_joint_state(msg)
        if isinstance(got, Reason):
            self._rejects.reject(got)
            return
        stamp, x, xd, th, thd, effort = got
        reason = self._plant_clock.judge(stamp)
        if reason is not None:
            self._rejects.reject(reason)
            return
        state = (x, xd, th, thd)
        last = self._last
        if last is not None and last[0] == stamp:
            if last[1] != state:
                self._rejects.reject(Reason.CONFLICT)  # a spoofed sample: not answered
            elif math.isfinite(last[2]):
                self._publish(last[2], stamp)  # the plant re-sent it: answer again
            return
        start = time.perf_counter()
        if not self.active and effort == effort:
            self.law.track(effort)
        # the laws index the state: a tuple costs less than an array per sample
        dev = cast("FloatArray", (x, xd, wrap_angle(th - math.pi), thd))
        u = self.law.compute(stamp * 1e-9, dev)
        self._costs.append(time.perf_counter() - start)
        self._samples += 1
        self._last = (stamp, state, u)
        if not math.isfinite(u):
            self._bad_outputs += 1
            self.law.reset()  # no state kept from it: the next sample starts afresh
            self.get_logger().error(f"{self.law_name} computed a non-finite force ({u}); "
                                    "answered with 0 N, law reset", throttle_duration_sec=1.0)
        elif output_stage(u) != u:
            self._implausible_outputs += 1
            self.get_logger().error(f"{self.law_name} computed {u:.6g} N, beyond the graph's "
                                    f"bound {inputs.LIMITS.force:g} N: answered with 0 N",
                                    throttle_duration_sec=1.0)
        self._publish(output_stage(u), stamp)
        self.advance_clock(stamp)  # after the answer: off the loop's path

    def _publish(self, force: float, stamp: int) -> None:
        sec, nsec = divmod(stamp, inputs.NS_PER_S)
        self._pub.publish(self._encode(sec, nsec, force))

    def _publish_diagnostics(self) -> None:
        line = self._rejects.line()
        if line:
            self.get_logger().warning(line)
        writers = self.count_publishers(self._topic)
        if writers > 1 and self._writers <= 1:
            self.get_logger().error(f"{writers} writers on {self._topic}: another node publishes "
                                    "this controller's commands")
        self._writers = writers
        costs = sorted(self._costs)
        self._costs = []
        status = DiagnosticStatus(name=f"tsla/controller/{self.law_name}",
                                  level=DiagnosticStatus.OK,
                                  message="active" if self.active else "standby")
        values = {"samples": self._samples, "nonfinite_outputs": self._bad_outputs,
                  "implausible_outputs": self._implausible_outputs,
                  "compute_us_median": 1e6 * costs[len(costs) // 2] if costs else math.nan,
                  "compute_us_max": 1e6 * costs[-1] if costs else math.nan,
                  "active": self.active, "command_writers": writers,
                  "plant_clock_ns": (-1 if self._plant_clock.last is None
                                     else self._plant_clock.last),
                  **self._rejects.diagnostics()}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._diag.publish(DiagnosticArray(status=[status]))


@documented(LQR_SPEC)
class LqrNode(ControllerNode):
    """``lqr``: ``u = -K (x - x_ref)``, K from python-control's ``lqr`` on the linearised
    design model (``model.*``), clipped to ``force_limit``. Topics: see :class:`ControllerNode`."""

    SPEC = LQR_SPEC


@documented(PI_SPEC)
class PiNode(ControllerNode):
    """``pi``: PI on the pole angle, the paper's Table 3 gains by default (they cannot
    stabilise this plant: see the errata). Topics: see :class:`ControllerNode`."""

    SPEC = PI_SPEC


@documented(PID_SPEC)
class PidNode(ControllerNode):
    """``pid``: PID on the pole angle (Simulink's parallel form), Table 4's gains by
    default. Topics: see :class:`ControllerNode`."""

    SPEC = PID_SPEC


@documented(ANFIS_SPEC)
class AnfisNode(ControllerNode):
    """``anfis``: the trained ANFIS (TS-LA stage 2) on the deviation state. The model file
    is loaded when ``model`` is set, so a file that does not load is refused (at start-up:
    exit code 2). Topics: see :class:`ControllerNode`."""

    SPEC = ANFIS_SPEC


NODES: dict[str, type[ControllerNode]] = {
    "lqr": LqrNode, "pi": PiNode, "pid": PidNode, "anfis": AnfisNode}


def lqr_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers lqr``."""
    return run_node(LqrNode, args)


def pi_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers pi``."""
    return run_node(PiNode, args)


def pid_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers pid``."""
    return run_node(PidNode, args)


def anfis_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers anfis --ros-args -p model:=PATH``."""
    return run_node(AnfisNode, args)


if __name__ == "__main__":
    import sys

    which = sys.argv[1] if len(sys.argv) > 1 else ""
    if which not in NODES:
        print(f"usage: python -m {__spec__.name} {{{'|'.join(NODES)}}} "
              "[--ros-args ...]", file=sys.stderr)
        raise SystemExit(2)
    raise SystemExit(run_node(NODES[which], [sys.argv[0], *sys.argv[2:]]))
