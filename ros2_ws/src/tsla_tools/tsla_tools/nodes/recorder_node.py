"""``ros2 run tsla_tools recorder``: records any topics of the graph into a rosbag2 MCAP bag."""

from __future__ import annotations

import bisect
import functools
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock as ClockMsg

from tsla_msgs_py import msgdefs
from tsla_msgs_py.cdr import decode_clock
from tsla_msgs_py.convert import stamp_to_ns
from tsla_msgs_py.diagnostics import diagnostic_array
from tsla_msgs_py.errors import (
    CdrError,
    CdrUnsupportedError,
    MessageDefinitionError,
    NodeConfigError,
)
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import NS_PER_S, read_with_rclpy
from tsla_msgs_py.node import NodeOptions, SpecNode, overrides
from tsla_msgs_py.paramspec import documented
from tsla_msgs_py.qos import DIAGNOSTICS_QOS, RECORDER_DEPTH
from tsla_msgs_py.runtime import run_node
from tsla_msgs_py.topics import CLOCK, DIAGNOSTICS
from tsla_tools.bag.writer import BagWriter
from tsla_tools.errors import BagError
from tsla_tools.nodes.recorder_stop import FINAL_DRAIN_S, spin_then_drain
from tsla_tools.nodes.specs import RECORDER_SPEC

SUBSCRIPTION_DEPTH = RECORDER_DEPTH
CLOCK_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
"""The recorder's ``/clock`` reader (with ``use_sim_time``): as deep as its other readers.
It keeps every ``/clock`` between two batches, so that each message is timed by the
``/clock`` received just before it (at depth 1, 30 % of a lockstep run's joint_states were
timed by a ``/clock`` up to 26 samples old, on the ``make bench`` machine)."""
CLOCK_LOG = 2 * RECORDER_DEPTH
"""(reception, sim time) pairs of ``/clock`` kept to time messages with sim time."""
DRAIN_BATCH = 256
"""Messages taken from one subscription at most per drain (so that the timers still run
under a flood)."""


@documented(RECORDER_SPEC)
class Recorder(SpecNode):
    """Records topics of the graph into a rosbag2-compatible MCAP bag directory.

    Subscribes (serialized, ``raw=True``: no deserialization) to every topic the graph
    shows that matches ``topics`` — any message type whose ``.msg`` definition and Python
    package are installed — and re-scans the graph every ``discovery_period`` seconds for
    new ones. It publishes only ``/diagnostics`` (status ``tsla/recorder``, every 0.5 s):
    ``messages``, ``count:<topic>`` per recorded topic, and ``matched:<topic>``, the
    publishers its subscription has matched (the launcher releases a held plant once every
    publisher of the graph is matched, so that no first message is lost to the bag).

    QoS: like rosbag2's ``adapt_request_to_offers``: RELIABLE if every publisher offers
    RELIABLE (else BEST_EFFORT), TRANSIENT_LOCAL if every publisher offers it (else
    VOLATILE), KEEP_LAST with a deep queue (10000) so bursts are not dropped. The
    publishers' offered profiles are stored per topic (``offered_qos_profiles``) for replay.

    Times: ``publish_time`` = the DDS source timestamp (publisher's send time).
    ``log_time`` = receive time: the DDS reception timestamp (system clock) — the
    most precise receive time, and what rosbag2's node clock gives without sim time; with
    ``use_sim_time`` it is the sim time at reception: the newest ``/clock`` the recorder's
    own ``/clock`` reader received before the message (what rosbag2's node clock reads in
    a callback that runs on reception).
    That reader also drives the node's clock (rclpy's second ``/clock`` reader is not made:
    :mod:`tsla_msgs_py.sim_time`).

    Messages are taken in batches (every recorded topic drained at each wake-up, wake-ups
    at most every ``recorder_stop.BATCH_PERIOD`` = 4 ms): nothing is dropped (depth 10000) and the
    times above do not depend on when the batch runs.

    ``topics`` and ``discovery_period`` can be changed while running; the others are
    fixed at start (read-only: a change is refused). A topic whose type cannot be resolved
    (no Python package or ``.msg`` definition installed) is skipped with one warning line;
    the rest of the bag is unaffected.

    Stopping: SIGINT or SIGTERM closes the bag (summary, footer, metadata.yaml) at once:
    the messages already queued are written (those received before the stop), newer
    ones are not taken, and the graph is not waited for; a watchdog bounds the stop
    (:func:`~tsla_tools.nodes.recorder_stop.spin_then_drain`).
    """

    SAMPLE_CLOCK = True  # its clock follows its own /clock reader; steady timers

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(RECORDER_SPEC, **kwargs)
        v = self.values
        self._topics = self._normalize(v["topics"])
        self._discovery_period = v["discovery_period"]
        try:
            self.writer = BagWriter(v["output"], compression=v["compression"],
                                    chunk_size=v["chunk_size"], chunk_period=v["chunk_period"])
        except (BagError, ValueError) as exc:
            raise NodeConfigError(f"output={v['output']!r}: {exc}") from None
        self._use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._subs: dict[str, Subscription] = {}
        self._classes: dict[str, type] = {}
        # (reception wall time, sim time) [ns] of the /clock messages taken, in reception
        # order; complete up to _clock_complete_ns (every /clock received before it is in)
        self._clock_walls: list[int] = []
        self._clock_sims: list[int] = []
        self._clock_complete_ns = -1
        self._clock_sub: Subscription | None = None
        if self._use_sim_time:
            # its own reader of /clock, timed by DDS: a message's sim time is the graph's
            # clock at its reception, whenever the (batched) drain writes it; when /clock
            # is recorded, this reader records it too (one reader: the plant writes /clock
            # just before every sample)
            # (rclpy's hints know only message-only callbacks; it passes the message
            # info to a callback that takes two arguments)
            self._clock_sub = self.create_subscription(
                ClockMsg, CLOCK, self._on_clock, CLOCK_READER_QOS,  # type: ignore[arg-type]
                raw=True)
        self._skipped: set[str] = set()
        self._last_scan = 0.0
        self.received = 0
        self.counts: dict[str, int] = {}
        self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self._discover()
        # Discovery and chunk flushing run on the steady clock: with use_sim_time the ROS
        # clock stands still until /clock flows, and in lockstep /clock waits for us.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.1, self._tick, clock=steady)
        self.create_timer(0.5, self._publish_counts, clock=steady)
        self.get_logger().info(
            f"recording {'all topics' if not self._topics else sorted(self._topics)} "
            f"into {self.writer.path}")

    # -- parameters ---------------------------------------------------------------------------
    def apply(self, values: ParamValues, changed: set[str], prepared: None) -> None:
        self._topics = self._normalize(values["topics"])
        self._discovery_period = values["discovery_period"]

    def _normalize(self, topics: Sequence[str]) -> set[str]:
        ns = self.get_namespace().rstrip("/")
        out = set()
        for t in topics:
            t = t.strip()
            if t:
                out.add(t if t.startswith("/") else f"{ns}/{t}")
        return out

    # -- discovery and recording ----------------------------------------------------------------
    def _wanted(self, name: str) -> bool:
        if self._topics:
            return name in self._topics
        return not any(part.startswith("_") for part in name.split("/"))

    def _tick(self) -> None:
        self.writer.flush_if_due()
        if time.monotonic() - self._last_scan >= self._discovery_period:
            self._discover()

    def _discover(self) -> None:
        self._last_scan = time.monotonic()
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self._skipped or not self._wanted(name):
                continue
            if len(types) != 1:
                self.get_logger().warning(f"not recording {name}: it has several types {types}")
                self._skipped.add(name)
                continue
            type_name = types[0]
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # subscribe once a publisher shows up (its QoS is what we store)
            try:
                cls = msgdefs.message_class(type_name)
                msgdefs.full_text(type_name)
            except (BagError, MessageDefinitionError) as exc:
                # an unknown type must not escape this timer callback: it would stop the
                # recorder (and lose the bag's end) for one topic it cannot record
                self.get_logger().warning(f"not recording {name}: {exc}")
                self._skipped.add(name)
                continue
            profiles = [i.qos_profile for i in infos]
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
            latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                reliability=(ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                            else DurabilityPolicy.VOLATILE))
            digest = msgdefs.type_hash(type_name) or str(getattr(infos[0], "topic_type_hash", ""))
            self.writer.add_topic(name, type_name, qos=profiles, type_hash=digest)
            self._classes[name] = cls
            if name == CLOCK and self._clock_sub is not None and reliable and not latched:
                self._subs[name] = self._clock_sub  # it records /clock too (_note_clock)
            else:
                self._subs[name] = self.create_subscription(
                    cls, name, functools.partial(self._on_message, name), qos, raw=True)
            self.get_logger().info(f"recording {name} [{type_name}]")

    def _on_message(self, topic: str, data: bytes, info: Mapping[str, int | None]) -> None:
        """Write one message, then everything queued on every recorded topic.

        ``info``: rclpy's message info (``source_timestamp``, ``received_timestamp`` [ns],
        sequence numbers). The drain takes straight from the subscriptions
        (``take_message``, what the executor does) instead of returning to the executor
        once per message: rclpy's Python executor rebuilds its wait set and wraps each
        callback in a task, which was half the recorder's time in a lockstep run
        (``make bench``, profile), and :func:`spin_then_drain` lets messages gather for
        :data:`~tsla_tools.nodes.recorder_stop.BATCH_PERIOD` between
        wake-ups. Times do not suffer: they are the DDS
        reception stamps (or, with sim time, the sim time at reception)."""
        self._drain_clock()  # the clock log first: it times this message
        self._write(topic, data, info)
        self._drain_topics()

    def _on_clock(self, data: bytes, info: Mapping[str, int | None]) -> None:
        self._note_clock(data, info)
        self._drain_clock()
        self._drain_topics()

    def _drain_topics(self) -> None:
        for topic, sub in self._subs.items():
            if sub is self._clock_sub:
                continue  # drained by _drain_clock
            self._take_all(sub, self._classes[topic],
                           functools.partial(self._write, topic))

    def _drain_clock(self) -> None:
        """Take every queued ``/clock`` (not one batch: the clock log must reach each
        message it times)."""
        if self._clock_sub is None:
            return
        start = time.time_ns()
        while self._take_all(self._clock_sub, ClockMsg, self._note_clock) == DRAIN_BATCH:
            pass
        self._clock_complete_ns = start
        if len(self._clock_walls) > CLOCK_LOG:
            del self._clock_walls[:-CLOCK_LOG // 2], self._clock_sims[:-CLOCK_LOG // 2]
        if self._clock_sims:
            self.advance_clock(self._clock_sims[-1])

    @staticmethod
    def _take_all(sub: Subscription, cls: type,
                  sink: Callable[[bytes, Mapping[str, int | None]], None]) -> int:
        """Take what is queued on ``sub`` (at most :data:`DRAIN_BATCH`) into ``sink``;
        return how many."""
        n = 0
        with sub.handle:
            while n < DRAIN_BATCH:
                got = sub.handle.take_message(cls, True)
                if got is None:
                    break
                sink(got[0], got[1])
                n += 1
        return n

    def _note_clock(self, data: bytes, info: Mapping[str, int | None]) -> None:
        """One ``/clock`` message: remember (reception wall time, sim time) [ns]."""
        received = int(info.get("received_timestamp") or time.time_ns())
        sim = _clock_ns(data)
        if sim is not None:
            self._clock_walls.append(received)
            self._clock_sims.append(sim)
        if self._subs.get(CLOCK) is self._clock_sub:
            self._write(CLOCK, data, info)

    def sim_time_at(self, received_ns: int) -> int | None:
        """The sim time [ns] the graph's clock showed when a message was received at wall
        time ``received_ns`` (the newest ``/clock`` received at or before it), or None if
        none was: what the node's clock reads in a callback that runs on reception."""
        i = bisect.bisect_right(self._clock_walls, received_ns)
        return self._clock_sims[i - 1] if i else None

    def _write(self, topic: str, data: bytes, info: Mapping[str, int | None]) -> None:
        received = int(info.get("received_timestamp") or time.time_ns())
        log_ns = received
        if self._use_sim_time:
            if received > self._clock_complete_ns and topic != CLOCK:
                self._drain_clock()  # a /clock received before it may still be queued
            sim = self.sim_time_at(received)
            log_ns = self.get_clock().now().nanoseconds if sim is None else sim
        pub_ns = int(info.get("source_timestamp") or received)
        self.writer.write(topic, data, log_ns, pub_ns)
        self.received += 1
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _publish_counts(self) -> None:
        status = DiagnosticStatus(name="tsla/recorder", level=DiagnosticStatus.OK,
                                  message=f"{self.received} messages into {self.writer.path}")
        status.values = [KeyValue(key="messages", value=str(self.received))] + [
            KeyValue(key=f"count:{topic}", value=str(n)) for topic, n in self.counts.items()] + [
            KeyValue(key=f"matched:{topic}", value=str(sub.get_publisher_count()))
            for topic, sub in self._subs.items()]
        self._diag.publish(diagnostic_array(self, status))

    def take_queued(self, cutoff_ns: int, budget_s: float = FINAL_DRAIN_S) -> int:
        """Write every message queued on the recorded topics that was received at or
        before ``cutoff_ns`` (wall clock ns, what DDS stamps on reception), and stop
        taking new ones: a subscription is left at its first message received later.
        Takes at most ``budget_s`` seconds; returns how many messages it wrote."""
        deadline = time.monotonic() + budget_s
        before = self.received
        self._drain_clock()
        pending = [(t, s) for t, s in self._subs.items() if s is not self._clock_sub]
        timed_out = False
        for topic, sub in pending:
            cls, sink = self._classes[topic], functools.partial(self._write, topic)
            with sub.handle:
                while True:
                    if time.monotonic() > deadline:
                        timed_out = True
                        break
                    got = sub.handle.take_message(cls, True)
                    if got is None:
                        break
                    received = got[1].get("received_timestamp")
                    if received is not None and int(received) > cutoff_ns:
                        break  # received after the stop: not recorded
                    sink(got[0], got[1])
            if timed_out:
                break
        taken = self.received - before
        if timed_out:
            self.get_logger().warning(
                f"stopped taking queued messages after {budget_s:g} s ({taken} taken): "
                "the rest of the queue is not in the bag")
        return taken

    @property
    def bag_closed(self) -> bool:
        """Whether the bag is finished (summary, footer, metadata.yaml written)."""
        return self.writer.closed

    def close(self) -> None:
        """Finish the bag (idempotent; the stop's watchdog may call it from its thread)."""
        if not self.writer.closed:
            self.writer.close()
            self.get_logger().info(
                f"closed {self.writer.directory}: {self.writer.message_count} messages")


def _clock_ns(data: bytes) -> int | None:
    """The sim time [ns] of a ``/clock`` message's CDR bytes (1 us, against rclpy's 10:
    :mod:`tsla_msgs_py.cdr`), or None for bytes that are not a Clock (recorded all the same,
    but they time nothing)."""
    try:
        sec, nsec = decode_clock(data)
    except CdrUnsupportedError:  # XCDR2: rclpy reads it (None if it cannot either)
        msg = read_with_rclpy(data, "rosgraph_msgs.msg", "Clock")
        return stamp_to_ns(msg.clock) if isinstance(msg, ClockMsg) else None
    except CdrError:
        return None
    return sec * NS_PER_S + nsec


def record(output: str, topics: Sequence[str] = (), compression: str = "zstd",
           discovery_period: float = 1.0) -> int:
    """``tsla record``: run the recorder in this process until SIGINT/SIGTERM."""
    params = overrides({"output": str(output), "topics": list(topics) or [""],
                        "compression": compression,
                        "discovery_period": float(discovery_period)})
    return run_node(lambda: Recorder(parameter_overrides=params), args=[],
                    body=spin_then_drain)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_tools recorder``."""
    return run_node(Recorder, args, body=spin_then_drain)


if __name__ == "__main__":
    sys.exit(main())
