"""The controller node: any registered law on the graph.

``ros2 run tsla_controllers controller --ros-args -p law:=<name>`` (or ``python -m
tsla_controllers.nodes.controller_node --ros-args -p law:=<name>``) runs the controller
``<name>`` of :mod:`tsla_controllers.registry`; ``ros2 run tsla_controllers lqr | pi | pid
| anfis`` run the built-ins by their own executables. The node is a thin adapter: its
parameters are ``law`` and the record's parameter spec, and the record's factory builds the
control law from them. It converts every ``joint_states`` sample to the deviation state,
calls the law and
publishes ``controllers/<name>/cmd_force`` stamped with the sample's stamp. Every
controller runs all the time (hot standby); while it is not the mux's active controller
it tracks the force the plant reports as applied, so that a switch to it is bumpless.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import ClassVar, Unpack, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tsla_controllers import registry
from tsla_controllers.base import Controller, output_stage
from tsla_controllers.registry import ControllerRecord
from tsla_msgs_py import inputs, qos, topics
from tsla_msgs_py.cdr import WrenchEncoder
from tsla_msgs_py.diagnostics import diagnostic_array
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import Reason, RejectLog, SampleClock
from tsla_msgs_py.node import NodeOptions, SpecNode
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType
from tsla_msgs_py.plant_time import PlantTime
from tsla_msgs_py.runtime import run_node
from tsla_msgs_py.types import FloatArray
from tsla_plant.dynamics import wrap_angle

SLOW_CALL_S = 0.05
"""A law call longer than this [s] is counted and logged (``slow_calls``): the mux's realtime
``command_timeout``, after which it falls back from a silent active controller."""


DIAGNOSTICS_PERIOD_S = 1.0
"""Seconds between the node's diagnostics (also when a slow law keeps the executor busy)."""


class ControllerNode(SpecNode[Controller]):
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
        ``wrench.force.x`` = force [N]; ``header.stamp`` = the sample's stamp. A finite
        force beyond the graph's bound is answered with 0 N (the output stage,
        :func:`~tsla_controllers.base.output_stage`, as the offline cores do).
    ``diagnostics`` (diagnostic_msgs/DiagnosticArray, ``qos.DIAGNOSTICS_QOS``), once a second
        (:data:`DIAGNOSTICS_PERIOD_S`; from the sample callback when a law slower than the
        sample period keeps the executor from the timer, every 1.5 s at most): samples,
        compute time per sample (median, max) [us], non-finite outputs
        (``nonfinite_outputs``), calls that raised (``law_errors``), calls longer than
        :data:`SLOW_CALL_S` (``slow_calls``), rejected samples (``rejected_*``), writers of
        its own command topic (more than one: someone else publishes there).

    A broken law never stops the node, and never drives the plant with a made-up force:

    * a call that **raises**, or returns a **non-finite** force, is *not answered*: nothing
      is published for that sample (nor for a re-send of it), the law is reset (so that it
      recovers), and the call is counted (``law_errors``, ``nonfinite_outputs``). While this
      controller is the mux's active one, the mux sees it fall silent and, after its
      ``command_timeout``, hands the plant to its ``fallback`` until this controller answers
      again (in lockstep, too: the fallback's answer to the same sample goes on);
    * a call longer than :data:`SLOW_CALL_S` is answered (late) and counted
      (``slow_calls``); in realtime the mux falls back from it while it is active.

    Each is logged with one line naming the law and its entry point (at most once a second
    per kind). A live parameter change builds a new law (and so resets its state); a change
    that cannot build one is refused with the reason and the running law is kept.

    Parameters
    ----------
    ``law`` (string, start-up only): the registered controller this node runs, then that
    record's parameters (``ros2 param describe`` shows their ranges).
    """

    SPEC: ClassVar[ParamSpec]
    RECORD: ClassVar[ControllerRecord]
    SAMPLE_CLOCK = True  # every time is a sample's stamp; timers on the steady clock

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(self.SPEC, **kwargs)
        self.law_name = self.RECORD.name
        self._law_errors = 0
        self._slow_calls = 0
        self.law: Controller = self.prepared
        self.active = False
        self._costs: list[float] = []
        self._samples = 0
        self._bad_outputs = 0
        self._implausible_outputs = 0
        self._plant_clock = SampleClock()
        self._plant_time = PlantTime()  # the laws see the time since the first sample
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
        self._diag_due = time.perf_counter() + DIAGNOSTICS_PERIOD_S
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"{self.law_name} controller ready (hot standby)")

    def check(self, values: ParamValues) -> Controller:
        return self.RECORD.factory({k: v for k, v in values.items() if k != LAW})

    def _where(self) -> str:
        try:
            return registry.source(self.law_name)
        except ValueError:
            return "no entry point"

    def _law_failed(self, what: str, exc: BaseException) -> None:
        self._law_errors += 1
        self.get_logger().error(f"controller {self.law_name!r} ({self._where()}) raised in "
                                f"{what}: {type(exc).__name__}: {exc}; sample not answered "
                                "(the mux falls back), law reset", throttle_duration_sec=1.0)
        try:
            self.law.reset()
        except Exception:  # a broken reset must not stop the node either
            pass

    def apply(self, values: ParamValues, changed: set[str], prepared: Controller) -> None:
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
        # the laws index the state: a tuple costs less than an array per sample
        dev = cast("FloatArray", (x, xd, wrap_angle(th - math.pi), thd))
        try:
            if not self.active and effort == effort:
                self.law.track(effort)
            u = float(self.law.compute(self._plant_time.seconds(stamp), dev))
            raised = False
        except Exception as exc:  # a law's bug must not stop the loop
            self._law_failed("compute", exc)
            u, raised = math.nan, True
        cost = time.perf_counter() - start
        self._costs.append(cost)
        self._samples += 1
        self._last = (stamp, state, math.nan)  # what a re-send gets: nothing, unless answered
        if cost > SLOW_CALL_S:
            self._slow_calls += 1
            self.get_logger().warning(
                f"controller {self.law_name!r} ({self._where()}) took {1e3 * cost:.0f} ms for "
                f"one sample (more than {1e3 * SLOW_CALL_S:.0f} ms: in realtime the mux falls "
                "back from it while it is active)", throttle_duration_sec=1.0)
        if raised:
            self.advance_clock(stamp)
            self._diagnostics_if_due()
            return  # not answered: the mux's stale timeout hands over to its fallback
        if not math.isfinite(u):
            self._bad_outputs += 1
            try:
                self.law.reset()  # no state kept from it: the next sample starts afresh
            except Exception as exc:
                self._law_failed("reset", exc)
            self.get_logger().error(f"controller {self.law_name!r} ({self._where()}) computed "
                                    f"a non-finite force ({u}); sample not answered (the mux "
                                    "falls back), law reset", throttle_duration_sec=1.0)
            self.advance_clock(stamp)
            self._diagnostics_if_due()
            return
        if output_stage(u) != u:
            self._implausible_outputs += 1
            self.get_logger().error(f"{self.law_name} computed {u:.6g} N, beyond the graph's "
                                    f"bound {inputs.LIMITS.force:g} N: answered with 0 N",
                                    throttle_duration_sec=1.0)
        force = output_stage(u)
        self._last = (stamp, state, force)
        self._publish(force, stamp)
        self.advance_clock(stamp)  # after the answer: off the loop's path
        self._diagnostics_if_due()

    def _diagnostics_if_due(self) -> None:
        # a law slower than the sample period keeps a sample always waiting, and the
        # executor then never gets to the diagnostics timer: publish them from here
        if time.perf_counter() >= self._diag_due + DIAGNOSTICS_PERIOD_S / 2:
            self._publish_diagnostics()

    def _publish(self, force: float, stamp: int) -> None:
        sec, nsec = divmod(stamp, inputs.NS_PER_S)
        self._pub.publish(self._encode(sec, nsec, force))

    def _publish_diagnostics(self) -> None:
        self._diag_due = time.perf_counter() + DIAGNOSTICS_PERIOD_S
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
                  "law_errors": self._law_errors, "slow_calls": self._slow_calls,
                  "compute_us_median": 1e6 * costs[len(costs) // 2] if costs else math.nan,
                  "compute_us_max": 1e6 * costs[-1] if costs else math.nan,
                  "active": self.active, "command_writers": writers,
                  "plant_clock_ns": (-1 if self._plant_clock.last is None
                                     else self._plant_clock.last),
                  **self._rejects.diagnostics()}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._diag.publish(diagnostic_array(self, status))


LAW = "law"
"""The generic node's own parameter: the registered controller it runs."""


def node_spec(record: ControllerRecord) -> ParamSpec:
    """The node's parameters for ``record``: ``law``, then the law's own."""
    law = Param(LAW, ParamType.STRING, record.name, "the registered controller this node runs "
                "(tsla_controllers.registry)", choices=(record.name,), startup_only=True)
    return ParamSpec(record.name, (law, *record.params), package=registry.PACKAGE,
                     executable=registry.GENERIC_EXECUTABLE, summary=record.description)


_CLASSES: dict[str, type[ControllerNode]] = {}


def node_class(record: ControllerRecord) -> type[ControllerNode]:
    """The node class that runs ``record`` (its own ``node`` class, else
    :class:`ControllerNode`, with the record's spec); one per name and process."""
    cls = _CLASSES.get(record.name)
    if cls is not None and cls.RECORD is record:
        return cls
    base: type[ControllerNode] = ControllerNode
    if record.node:
        import importlib

        module, _, attr = record.node.partition(":")
        base = getattr(importlib.import_module(module), attr)
        if not (isinstance(base, type) and issubclass(base, ControllerNode)):
            raise TypeError(f"controller {record.name!r}: node {record.node} is not a "
                            "ControllerNode subclass")
    spec = node_spec(record)
    doc = (f"``{record.name}``: {record.description}. Topics: see :class:`ControllerNode`.\n\n"
           f"Parameters\n----------\n{spec.doc_section()}")
    cls = cast("type[ControllerNode]", type(f"{record.name.title().replace('_', '')}Node",
                                            (base,), {"SPEC": spec, "RECORD": record,
                                                      "__doc__": doc}))
    _CLASSES[record.name] = cls
    return cls


def law_argument(argv: Sequence[str]) -> str | None:
    """The law a command line names: ``-p law:=NAME`` (or ``--param``) in its
    ``--ros-args``, or a first positional word (``python -m ... NAME --ros-args ...``)."""
    words = list(argv)
    if words and not words[0].startswith("-"):
        return words[0]
    ros = False
    found = None
    it = iter(words)
    for word in it:
        if word == "--ros-args":
            ros = True
        elif word == "--":
            ros = False
        elif ros and word in ("-p", "--param"):
            name, sep, value = next(it, "").partition(":=")
            if sep and name.rpartition(":")[2] == LAW:
                found = value.strip().strip("'\"")
    return found


def run_law(name: str, args: Sequence[str] | None = None) -> int:
    """Run the registered controller ``name`` as a node until SIGINT/SIGTERM; exit code."""
    import sys

    try:
        record = registry.get(name)
    except ValueError as exc:
        print(f"[FATAL] refusing to start: {exc}", file=sys.stderr, flush=True)
        return 2
    return run_node(node_class(record), args)


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers controller --ros-args -p law:=NAME``."""
    import sys

    argv = list(sys.argv if args is None else args)
    name = law_argument(argv[1:])
    if not name:
        print("[FATAL] refusing to start: name the controller: --ros-args -p law:=NAME "
              f"(registered: {', '.join(registry.names())})", file=sys.stderr, flush=True)
        return 2
    if argv[1:2] == [name]:  # the positional form: rclpy must not see the word
        argv = [argv[0], *argv[2:]]
    return run_law(name, argv)


def lqr_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers lqr``."""
    return run_law("lqr", args)


def pi_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers pi``."""
    return run_law("pi", args)


def pid_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers pid``."""
    return run_law("pid", args)


def anfis_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers anfis --ros-args -p model:=PATH``."""
    return run_law("anfis", args)


if __name__ == "__main__":
    # the imported module's classes, not this __main__ copy's: a record's own node class
    # subclasses tsla_controllers.nodes.controller_node.ControllerNode
    from tsla_controllers.nodes import controller_node

    raise SystemExit(controller_node.main())
