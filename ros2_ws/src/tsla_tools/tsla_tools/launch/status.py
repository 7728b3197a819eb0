"""The status line of a running graph, built so that it tells the truth and never dies.

:class:`StatusView` reads ``joint_states`` and ``diagnostics`` in the supervisor (``tsla
up``, ``tsla status``). It takes the newest sample when it is asked for the line
(:meth:`StatusView.poll`), from a subscription no executor wakes for
(:mod:`tsla_msgs_py.polled`; BEST_EFFORT, depth 1): at 1 kHz a subscription woken for every
sample made the supervisor's process take a core's share from the loop for a line it
redraws five times a second. A message it cannot read is counted, never raised: a
malformed ``JointState`` published by anyone on the domain must not stop the supervisor
(and with it every node). The line shows the plant's own flags (diverged, tripped,
watchdog), a frozen loop (no new sample for a second), the mux's fallback, a driving
fallback that has gone silent, an active controller no node publishes for, the rejected
inputs every node counts, and a second writer of ``joint_states``. Its time is plant time
(:mod:`tsla_msgs_py.plant_time`: realtime stamps are system time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

Sink = Callable[[object, Mapping[str, int | None]], None]
"""``(message, message info)``, as :class:`tsla_msgs_py.polled.PolledSubscription` hands
them."""


class SampleSource(Protocol):
    """Where the view takes ``joint_states`` samples from when it polls (a
    :class:`~tsla_msgs_py.polled.PolledSubscription`)."""

    def take(self, sink: Sink, limit: int | None = None) -> int: ...

    def destroy(self) -> None: ...

FROZEN_AFTER_S = 1.0
"""No new ``joint_states`` sample for this long [s, wall] and the loop is shown FROZEN."""


class StatusView:
    """Reads joint_states and diagnostics on ``node``; formats one status line.

    ``samples``: where the newest ``joint_states`` sample is taken from at each
    :meth:`poll` (default: a polled BEST_EFFORT depth-1 subscription of ``node``,
    :data:`tsla_msgs_py.qos.OBSERVER_QOS`). Diagnostics come through ``node``'s executor.
    """

    def __init__(self, node: Node, samples: SampleSource | None = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from tsla_msgs_py import qos, topics
        from tsla_msgs_py.plant_time import PlantTime

        self.node = node
        self.state: tuple[int, list[float]] | None = None
        """(plant time of the newest sample [ns since the first: the stamp in lockstep,
        :mod:`tsla_msgs_py.plant_time`], its state) or None before any."""
        self._plant_time = PlantTime()
        self.state_wall = math.nan
        self.malformed = 0
        self.diag: dict[str, dict[str, str]] = {}
        self._js_topic = topics.JOINT_STATES
        if samples is None:
            from sensor_msgs.msg import JointState

            from tsla_msgs_py.polled import PolledSubscription

            samples = PolledSubscription(node, JointState, topics.JOINT_STATES,
                                         qos.OBSERVER_QOS)
        self._samples: SampleSource | None = samples
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                 qos.DIAGNOSTICS_QOS)

    def poll(self) -> None:
        """Take the newest ``joint_states`` sample, if one came since the last poll."""
        if self._samples is not None:
            self._samples.take(lambda msg, _info: self._on_state(msg))

    def close(self) -> None:
        """Destroy the sample subscription (before its node)."""
        if self._samples is not None:
            self._samples.destroy()
            self._samples = None

    def _on_state(self, msg: JointState) -> None:
        from tsla_msgs_py.convert import joint_state_to_state

        try:
            state, _, stamp = joint_state_to_state(msg)
        except (ValueError, TypeError, IndexError, AttributeError):
            self.malformed += 1
            return
        if not all(math.isfinite(v) for v in state):
            self.malformed += 1
            return
        t_ns = self._plant_time.since(stamp)
        if self.state is None or t_ns != self.state[0]:
            self.state_wall = time.monotonic()
        self.state = (t_ns, [float(v) for v in state])

    def _on_diag(self, msg: DiagnosticArray) -> None:
        try:
            for st in msg.status:
                self.diag[str(st.name)] = {str(kv.key): str(kv.value) for kv in st.values}
        except (TypeError, AttributeError):
            self.malformed += 1

    # ---------------------------------------------------------------- what the line says
    def frozen_for(self) -> float:
        """Wall seconds since the last new sample (0 while samples flow; nan before any)."""
        return time.monotonic() - self.state_wall if self.state is not None else math.nan

    def alarms(self) -> list[str]:
        """Everything the operator must see, worst first (after a :meth:`poll`)."""
        self.poll()
        plant = self.diag.get("tsla/plant", {})
        mux = self.diag.get("tsla/mux", {})
        out: list[str] = []
        if plant.get("diverged") == "True":
            out.append("DIVERGED (frozen until ~/reset)")
        if plant.get("fallen") == "True":
            out.append(f"FALLEN (|phi| > 90 deg at t={plant.get('fallen_at_s', '?')} s)")
        if plant.get("tripped") == "True":
            out.append("TRIPPED (track limit)")
        if plant.get("watchdog_active") == "True":
            out.append("WATCHDOG (no fresh command: force 0)")
        frozen = self.frozen_for()
        if self.state is not None and frozen > FROZEN_AFTER_S:
            out.append(f"FROZEN (no new sample for {frozen:.0f} s)")
        if mux.get("driver_silent") == "True":
            out.append(f"SILENT ({mux.get('silent_controller', '?')} drives and answers "
                       "nothing: no controller drives the plant)")
        elif mux.get("fallback_engaged") == "True":
            out.append(f"FALLBACK ({mux.get('active', '?')} stale, "
                       f"{mux.get('selected', '?')} drives)")
        active = mux.get("switch_pending") or mux.get("active", "")  # the one asked for
        if active and active != "none" and mux.get(f"{active}_writers") == "0":
            out.append(f"NO PUBLISHER for the active controller {active} "
                       f"({mux.get('unpublished_switches', '?')} switch(es) to an unpublished "
                       "controller)")
        try:
            writers = int(plant.get("joint_states_writers", "1"))
        except ValueError:
            writers = 1
        if writers > 1 or plant.get("second_plant") == "True":
            out.append(f"SECOND WRITER on joint_states ({writers} publishers): another graph "
                       "on this ROS_DOMAIN_ID?")
        rejected = self.rejected()
        if rejected:
            out.append("rejected: " + ", ".join(f"{n} {c}" for n, c in rejected.items()))
        if self.malformed:
            out.append(f"unreadable messages seen here: {self.malformed}")
        return out

    def rejected(self) -> dict[str, int]:
        """Per node, the sum of its ``rejected*`` diagnostics counters (non-zero only)."""
        out: dict[str, int] = {}
        for name, values in self.diag.items():
            total = 0
            for key, value in values.items():
                if key.startswith("rejected") and not key.endswith("_reason"):
                    try:
                        total += int(float(value))
                    except (ValueError, OverflowError):  # "nan" and "inf" are not counts
                        continue
            if total:
                out[name.removeprefix("tsla/")] = total
        return out

    def controllers(self) -> list[str]:
        """One line per controller the mux listens to, external ones as built-ins: its
        kind, its writers, whether it drives, and what the mux refused from it."""
        mux = self.diag.get("tsla/mux", {})
        names = [n for n in mux.get("controllers", "").split(",") if n]
        external = {n for n in mux.get("external", "").split(",") if n}
        out = []
        for name in names:
            own = self.diag.get(f"tsla/controller/{name}", {})
            role = ("drives" if mux.get("selected") == name else
                    "active (stale: fallback drives)" if mux.get("active") == name else
                    "standby")
            kind = "external" if name in external else "started"
            extra = f", {own['samples']} samples" if "samples" in own else ""
            out.append(f"{name}: {kind}, {role}, {mux.get(f'{name}_writers', '?')} writer(s), "
                       f"{mux.get(f'from_{name}_rejected', '0')} rejected{extra}")
        return out

    def line(self) -> str:
        """The status line (after a :meth:`poll`)."""
        self.poll()
        plant = self.diag.get("tsla/plant", {})
        mux = self.diag.get("tsla/mux", {})
        from tsla_plant.latency import delay_summary  # here: tsla_plant loads numpy

        if self.state is None:
            head = "waiting for joint_states ..."
        else:
            stamp, s = self.state
            phi = math.degrees(math.remainder(s[2] - math.pi, 2 * math.pi))
            head = (f"t={stamp * 1e-9:8.2f}s  active={mux.get('selected', '?'):<6} "
                    f"x={s[0]:+.4f} m  phi={phi:+7.3f} deg  "
                    f"rate={plant.get('rate_hz_achieved', '?')} Hz  "
                    f"latency={plant.get('latency_ms_median', '?')} ms (p99 "
                    f"{plant.get('latency_ms_p99', '?')})  "
                    f"delay={delay_summary(plant)}  "
                    f"misses={plant.get('deadline_misses', '?')}")
        alarms = self.alarms()
        return head + ("  | " + " | ".join(alarms) if alarms else "")

