"""The controller mux: ``ros2 run tsla_controllers mux`` (live, bumpless switching).

ROS wiring only: the decisions (selection, blending, fallback, input checks) are
:class:`tsla_controllers.mux.MuxCore`.
"""

from __future__ import annotations

import functools
import os
import sys
import threading
import time
from collections.abc import Sequence
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tsla_controllers.mux import EXTERNAL_SILENT_EXIT, MuxCore
from tsla_controllers.node_specs import MUX_SPEC
from tsla_msgs_py import inputs, qos, topics
from tsla_msgs_py.cdr import WrenchEncoder
from tsla_msgs_py.diagnostics import diagnostic_array
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import Reason
from tsla_msgs_py.node import NodeOptions, SpecNode
from tsla_msgs_py.paramspec import documented, yaml_text
from tsla_msgs_py.runtime import run_node

NONE = "none"


@documented(MUX_SPEC)
class MuxNode(SpecNode):
    """Selects which controller drives the plant; switches live and bumplessly.

    Subscribes
    ----------
    ``controllers/<name>/cmd_force`` (geometry_msgs/WrenchStamped, ``qos.LOOP_QOS``:
    RELIABLE, KEEP_LAST 3), per name in ``controllers``.
        Refused (counted per reason and per controller, logged once a second): not
        finite, beyond ``command_limit``, a stamp of no sample the plant published
        (the far future, the past), or a second, different command for one stamp.
    ``joint_states`` (sensor_msgs/JointState, ``qos.LOOP_QOS``)
        The plant's clock (every command must carry one of its stamps) and the applied
        force (``effort[cart]``), to measure the jump at each switch. Malformed, non-finite
        or out-of-clock samples are refused and counted.
    No ``/clock``: with ``use_sim_time`` the node's clock reads the stamp of the last
    valid sample (:mod:`tsla_msgs_py.sim_time`).

    Publishes
    ---------
    ``cmd_force`` (geometry_msgs/WrenchStamped, ``qos.COMMAND_QOS``)
        The selected controller's command, stamp unchanged (lockstep matching works
        through the mux); ``header.frame_id`` = the controller's name.
    ``controllers/active`` (std_msgs/String, ``qos.ACTIVE_QOS``: RELIABLE, TRANSIENT_LOCAL,
    KEEP_LAST 1)
        The controller driving the plant: standby controllers track the applied force, so
        the incoming one starts matched (bumpless).
    ``diagnostics`` (diagnostic_msgs/DiagnosticArray, ``qos.DIAGNOSTICS_QOS``), once a second
        Active and selected controllers, fallback state, a pending switch, switches, the
        jump at the last switch, rejected inputs (``rejected_*``), writers per command topic,
        the controllers listened to (``controllers``) and the external ones (``external``).

    ``active`` is settable live (``ros2 param set /mux active pid``) and takes effect with
    the next real sample; an unknown name is refused with the list of available
    controllers (``ros2 param describe`` lists them: ``additional_constraints``). A switch
    to a controller no node publishes for is taken (it may still be starting), counted
    (``unpublished_switches``) and warned about in one line. While the active controller
    is stale the ``fallback`` drives the plant, until the active one answers again; when
    the driving fallback goes silent too (or the active one is its own fallback), one
    error line, ``driver_silent`` and ``silences`` on diagnostics, and the status ERROR.
    """

    SAMPLE_CLOCK = True  # every time is a sample's stamp; timers on the steady clock

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(MUX_SPEC, **kwargs)
        self._lock = threading.RLock()
        v = self.values
        names = list(v["controllers"])
        self._pub = self.create_publisher(WrenchStamped, topics.CMD_FORCE, qos.COMMAND_QOS)
        self._pub_active = self.create_publisher(String, topics.CONTROLLERS_ACTIVE,
                                                 qos.ACTIVE_QOS)
        self._diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                           qos.DIAGNOSTICS_QOS)
        self._encoders = {n: WrenchEncoder(n) for n in names}  # CDR bytes out
        self.core = MuxCore(names, v["active"], v["fallback"], v["command_timeout"],
                            v["blend_time"], v["command_limit"], self._forward,
                            self._announce, self._log)
        self._writers: dict[str, int] = {}
        for n in names:
            self.create_subscription(WrenchStamped, topics.controller_cmd_topic(n),
                                     functools.partial(self._on_command, n), qos.LOOP_QOS,
                                     raw=True)  # CDR bytes (tsla_msgs_py.cdr)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, qos.LOOP_QOS,
                                 raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(max(v["command_timeout"] / 4, 0.002), self._watch, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self._external = list(v["external"])
        self._started = time.monotonic()
        self._first_sample: float | None = None
        self._looked = 0.0
        self._announce(v["active"])
        self.get_logger().info(f"mux: active={v['active']}, fallback={v['fallback']}, "
                               f"controllers={names}")

    # ------------------------------------------------------------------ parameters
    def check(self, values: ParamValues) -> None:
        names = list(values["controllers"])
        if not names or len(set(names)) != len(names):
            raise ParamError(f"controllers={names}: give distinct names, e.g. -p "
                             f"controllers:={yaml_text([*names[:1], 'mine'])}", "controllers")
        outside = [n for n in values["external"] if n not in names]
        if outside:
            raise ParamError(f"external={outside} are not among controllers={names}: an "
                             "external controller is one the mux listens to", "external")
        allowed_names = self.choices(values)
        for name in ("active", "fallback"):
            allowed = allowed_names[name]
            if values[name] not in allowed:
                raise ParamError(f"{name}={values[name]!r} is not a controller; available: "
                                 f"{', '.join(allowed)}", name, values[name])

    def choices(self, values: ParamValues) -> dict[str, list[str]]:
        """``active``: the graph's controllers and ``none``; ``fallback`` and each of
        ``external``: the controllers."""
        names = list(values["controllers"])
        return {"active": [*names, NONE], "fallback": names, "external": names}

    def apply(self, values: ParamValues, changed: set[str], prepared: None) -> None:
        with self._lock:
            core = self.core
            if "active" in changed:
                core.request_switch(values["active"])
                self._warn_unpublished(values["active"], values["fallback"])
            core.fallback = values["fallback"]
            core.command_timeout = values["command_timeout"]
            core.blend_time = values["blend_time"]
            core.command_limit = values["command_limit"]

    def _warn_unpublished(self, name: str, fallback: str) -> None:
        """A switch to a controller no node publishes for: taken (it may still be starting),
        counted, and one warning line saying who drives meanwhile."""
        if name == NONE:
            return
        topic = topics.controller_cmd_topic(name)
        if self.count_publishers(topic) > 0:
            return
        self.core.note_unpublished_switch(name)
        meanwhile = ("and it is its own fallback: nothing will drive the plant (set fallback "
                     "to a running controller)" if fallback == name else
                     f"until it answers, the fallback {fallback!r} drives the plant")
        self.get_logger().warning(f"active={name!r}: no node publishes {topic} (not running, "
                                  f"or still starting); switching all the same, {meanwhile}")

    # ------------------------------------------------------------------ wiring
    def _forward(self, stamp: int, force: float, who: str) -> None:
        encode = self._encoders.get(who)
        if encode is None:
            encode = self._encoders[who] = WrenchEncoder(who)
        sec, nsec = divmod(stamp, inputs.NS_PER_S)
        self._pub.publish(encode(sec, nsec, force))

    def _announce(self, name: str) -> None:
        self._pub_active.publish(String(data=name))

    def _log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses a severity change at a call site
        if level == "error":
            self.get_logger().error(text)
        elif level == "warning":
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _on_command(self, name: str, msg: bytes) -> None:
        got = inputs.read_force(msg, self.core.command_limit)
        with self._lock:
            if isinstance(got, Reason):
                self.core.reject_command(name, got)
            else:
                self.core.on_command(name, got[0], got[1])

    def _on_state(self, msg: bytes) -> None:
        got = inputs.read_joint_state(msg)
        with self._lock:
            if isinstance(got, Reason):
                self.core.reject_sample(got)
            else:
                self.core.on_sample(got[0], got[5])
        if not isinstance(got, Reason) and self.core.samples.last == got[0]:
            self.advance_clock(got[0])  # a sample on the plant's clock (not one refused)

    def _watch(self) -> None:
        with self._lock:
            self.core.watch()
            if self._first_sample is None and self.core.samples.last is not None:
                self._first_sample = time.monotonic()
        if self._external and self.get_parameter("use_sim_time").value:
            self._check_external()

    def _check_external(self) -> None:
        """Lockstep: end the run (exit :data:`EXTERNAL_SILENT_EXIT`, one line naming it) when
        an external controller is not running, or runs and never answers a sample, for
        ``external_timeout`` wall seconds; otherwise a lockstep loop would wait for it, or run
        on the fallback, for ever."""
        now = time.monotonic()
        if now - self._looked < 0.25:
            return
        self._looked = now
        timeout = self.values["external_timeout"]
        for name in self._external:
            if self.core.channels[name].last_stamp >= 0:
                continue  # it has answered
            topic = topics.controller_cmd_topic(name)
            if self.count_publishers(topic) == 0:
                since, what = self._started, f"no node publishes {topic}"
            elif self._first_sample is not None:
                since, what = self._first_sample, f"it answered no sample on {topic}"
            else:
                continue
            if now - since > timeout:
                line = (f"external controller {name!r} never answered: {what} within "
                        f"{timeout:g} s; start it (docs/external.md) or drop it from "
                        "--external/--controllers. Ending the lockstep run")
                print(f"[FATAL] [mux]: {line}", file=sys.stderr, flush=True)  # one line
                os._exit(EXTERNAL_SILENT_EXIT)

    # ------------------------------------------------------------------ reporting
    def _publish_diagnostics(self) -> None:
        with self._lock:
            core = self.core
            for line in (core.rejects.line(), core.sample_rejects.line()):
                if line:
                    self.get_logger().warning(line)
            values = core.diagnostics()
        writers = {f"{n}_writers": self.count_publishers(topics.controller_cmd_topic(n))
                   for n in core.channels}
        for topic, n in writers.items():
            if n > 1 and self._writers.get(topic, 0) <= 1:
                self.get_logger().error(
                    f"{n} writers on controllers/{topic.removesuffix('_writers')}/cmd_force "
                    "(one controller should write it): conflicting commands are refused")
        self._writers = writers
        values.update(writers)
        values["controllers"] = ",".join(core.channels)
        values["external"] = ",".join(self._external)
        if values["driver_silent"]:
            level = DiagnosticStatus.ERROR
            message = f"{values['silent_controller']} is silent: nothing drives the plant"
        else:
            level = (DiagnosticStatus.WARN if values["fallback_engaged"]
                     else DiagnosticStatus.OK)
            message = f"{values['selected']} drives the plant"
        status = DiagnosticStatus(name="tsla/mux", level=level, message=message)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._diag.publish(diagnostic_array(self, status))


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_controllers mux``."""
    return run_node(MuxNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
