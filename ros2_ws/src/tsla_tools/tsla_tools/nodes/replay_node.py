"""``ros2 run tsla_tools replay``: plays a bag back with ``ros2 bag play`` semantics."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from typing import Unpack

from rclpy.duration import Duration
from rclpy.publisher import Publisher
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)
from rosgraph_msgs.msg import Clock

from tsla_msgs_py import msgdefs
from tsla_msgs_py.convert import ns_to_stamp
from tsla_msgs_py.errors import MessageDefinitionError, NodeConfigError
from tsla_msgs_py.node import NodeOptions, SpecNode, overrides
from tsla_msgs_py.paramspec import documented
from tsla_msgs_py.qos import CLOCK_QOS
from tsla_msgs_py.runtime import run_node
from tsla_msgs_py.topics import CLOCK
from tsla_tools.bag.reader import BagReader, TopicInfo
from tsla_tools.errors import BagError, ReplayConfigError
from tsla_tools.nodes.specs import REPLAY_SPEC

NS_PER_S = 1_000_000_000
DEFAULT_DEPTH = 10  # rosbag2's default_history() when the recorded profiles agree

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE,
                "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
               "volatile": DurabilityPolicy.VOLATILE}


def playback_qos(info: TopicInfo) -> QoSProfile:
    """Offer what the original publishers offered (rosbag2's adapt_offer_to_recorded_offers):
    their reliability and durability when all agree, KEEP_LAST with the recorded depth
    (at least 10); RELIABLE/VOLATILE depth 10 when nothing was recorded or they disagree."""
    profiles = info.qos_profiles
    reliability, durability, depth = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 10
    if profiles:
        rel = {str(p.get("reliability", "")) for p in profiles}
        dur = {str(p.get("durability", "")) for p in profiles}
        if len(rel) == 1 and len(dur) == 1:
            reliability = _RELIABILITY.get(rel.pop(), ReliabilityPolicy.RELIABLE)
            durability = _DURABILITY.get(dur.pop(), DurabilityPolicy.VOLATILE)
        depths = [int(p.get("depth") or 0) for p in profiles]
        depth = max([DEFAULT_DEPTH, *depths])
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=durability)


@documented(REPLAY_SPEC)
class Replay(SpecNode):
    """Republishes a bag's messages with their original spacing (``ros2 bag play``).

    Publishes every recorded topic (or those in ``topics``) with its recorded type and
    the QoS its original publishers offered (see :func:`playback_qos`), and with
    ``clock`` also ``/clock`` (rosgraph_msgs/Clock, ``qos.CLOCK_QOS``, bag time, at
    ``clock_hz``). Message *k* is sent at ``t0 + (log_time_k - log_time_first) / rate`` on
    the wall (monotonic) clock; serialized bytes are sent as recorded (no
    re-serialization). Subscribes to nothing. Exits when done (never with ``loop``), or on
    SIGINT/SIGTERM. Every parameter is read at start-up.

    Before the first message it waits (:meth:`wait_for_match`, at most ``match_timeout``)
    until every publisher has matched every QoS-compatible subscriber the graph has on
    its topic, and neither the graph's nodes nor its subscribers on the played topics
    changed for ``match_settle`` (a recorder that subscribes when it discovers a topic,
    like ``tsla record``, is then in), then ``delay`` more; one log line says how long it
    waited.
    """

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(REPLAY_SPEC, **kwargs)
        p = self.values
        self.rate: float = p["rate"]
        self.loop: bool = p["loop"]
        self.clock_hz: float = p["clock_hz"]
        self.start_offset_ns = int(p["start_offset"] * NS_PER_S)
        self.delay: float = p["delay"]
        self.wait_subscribers: int = p["wait_subscribers"]
        self.match_timeout: float = p["match_timeout"]
        self.match_settle: float = p["match_settle"]
        self.waited_s = 0.0
        try:
            self.reader = BagReader(p["bag"])
            topics = self.reader.topics()
        except BagError as exc:
            raise NodeConfigError(f"bag={p['bag']!r}: {exc}") from None
        wanted = [t for t in p["topics"] if t.strip()]
        self.selected = {t if t.startswith("/") else "/" + t for t in wanted}
        unknown = self.selected - set(topics)
        if unknown:
            raise ReplayConfigError(f"topics {sorted(unknown)} are not in the bag "
                                    f"{p['bag']}; it has {sorted(topics)}")
        if not self.selected:
            self.selected = set(topics)
        if self.start_offset_ns > 0:
            self._check_start_offset(p["bag"], p["start_offset"])
        self.publishers_: dict[str, Publisher] = {}
        for name in sorted(self.selected):
            info = topics[name]
            try:
                cls = msgdefs.message_class(info.type)
            except MessageDefinitionError as exc:
                raise NodeConfigError(f"cannot play {name}: {exc}") from None
            self.publishers_[name] = self.create_publisher(cls, name, playback_qos(info))
        self.clock_pub = None
        if p["clock"]:
            self.clock_pub = self.create_publisher(Clock, CLOCK, CLOCK_QOS)
        self.published = 0
        self.passes = 0

    def _check_start_offset(self, bag: str, offset: float) -> None:
        """Refuse a ``start_offset`` at or past the end of the played topics (it would
        publish nothing and exit 0)."""
        first = last = None
        for m in self.reader.messages(self.selected):
            first = m.log_time_ns if first is None else first
            last = m.log_time_ns
        length = 0.0 if first is None or last is None else (last - first) / NS_PER_S
        if offset >= length:
            raise ReplayConfigError(
                f"start_offset={offset:g} s is past the end of the bag {bag}, whose played "
                f"topics span {length:.3f} s; give an offset below that")

    def _match_state(self) -> tuple[dict[str, tuple[int, int]], tuple[str, ...]]:
        """Per played topic: (QoS-compatible subscribers the graph shows, subscribers this
        node's publisher has matched); and the nodes the graph shows."""
        out: dict[str, tuple[int, int]] = {}
        pubs = dict(self.publishers_)
        if self.clock_pub is not None:
            pubs[CLOCK] = self.clock_pub
        for name, pub in pubs.items():
            expected = 0
            for info in self.get_subscriptions_info_by_topic(name):
                compat, _ = qos_check_compatible(pub.qos_profile, info.qos_profile)
                if compat != QoSCompatibility.ERROR:
                    expected += 1
            out[name] = (expected, pub.get_subscription_count())
        nodes = tuple(sorted(f"{ns.rstrip('/')}/{n}"
                             for n, ns in self.get_node_names_and_namespaces()))
        return out, nodes

    def wait_for_match(self, stop: threading.Event, poll: float = 0.02) -> float:
        """Wait until every publisher has matched the graph's subscribers, at most
        ``match_timeout``; log and return the time waited [s].

        Ready: on every played topic (and ``/clock``), the publisher has matched at least
        every QoS-compatible subscription the graph shows there (and ``wait_subscribers``),
        and neither those subscriptions nor the graph's nodes changed for
        ``match_settle``: discovery is mutual, so once this node has seen the other nodes
        they have seen its publishers, and a recorder that subscribes on discovery has
        had a settle period to do so.
        """
        start = time.monotonic()
        deadline = start + self.match_timeout
        state, nodes = self._match_state()
        changed = start

        def need(expected: int) -> int:
            return max(expected, self.wait_subscribers)

        while not stop.is_set():
            now = time.monotonic()
            ready = all(m >= need(e) for e, m in state.values())
            if ready and now - changed >= self.match_settle:
                break
            if now >= deadline:
                short = {t: f"{m} of {need(e)}" for t, (e, m) in state.items() if m < need(e)}
                why = f"subscribers unmatched: {short}" if short else "the graph still changing"
                self.get_logger().warning(f"match_timeout={self.match_timeout:g} s passed with "
                                          f"{why}; playing anyway")
                break
            time.sleep(poll)
            new, new_nodes = self._match_state()
            if new_nodes != nodes or ({t: e for t, (e, _) in new.items()}
                                      != {t: e for t, (e, _) in state.items()}):
                changed = time.monotonic()
            state, nodes = new, new_nodes
        self.waited_s = time.monotonic() - start
        matched = sum(m for _, m in state.values())
        self.get_logger().info(
            f"waited {self.waited_s:.3f} s for the subscribers (graph settled "
            f"{changed - start:.3f} s in): {matched} matched on {len(state)} topic(s)")
        return self.waited_s

    def _publish_clock(self, bag_ns: int) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=ns_to_stamp(bag_ns)))

    def play(self, stop: threading.Event) -> int:
        """Play (all passes); returns the number of messages published."""
        self.wait_for_match(stop)
        if stop.wait(self.delay):
            return self.published
        first_ns: int | None = None
        clock_period_ns = int(NS_PER_S / self.clock_hz)
        while not stop.is_set():
            wall0 = time.monotonic_ns()
            t0: int | None = None
            next_clock = wall0
            played_any = False
            for m in self.reader.messages(self.selected):
                if first_ns is None:
                    first_ns = m.log_time_ns
                if m.log_time_ns < first_ns + self.start_offset_ns:
                    continue
                if t0 is None:
                    t0 = m.log_time_ns
                    self._publish_clock(t0)
                target = send_at_ns(wall0, t0, m.log_time_ns, self.rate)
                while True:
                    now = time.monotonic_ns()
                    if stop.is_set():
                        return self.published
                    if self.clock_pub is not None and now >= next_clock:
                        self._publish_clock(t0 + int((now - wall0) * self.rate))
                        next_clock += clock_period_ns
                    if now >= target:
                        break
                    wake = min(target, next_clock) if self.clock_pub is not None else target
                    time.sleep(min(0.05, max(0.0, (wake - now) / NS_PER_S)))
                self.publishers_[m.topic].publish(m.data)
                self.published += 1
                played_any = True
            self.passes += 1
            if self.reader.truncated:
                self.get_logger().warning(f"bag is truncated: {self.reader.error}")
            if not self.loop or not played_any:
                break
        for pub in self.publishers_.values():
            pub.wait_for_all_acked(Duration(seconds=2))
        return self.published


def send_at_ns(wall0_ns: int, first_log_ns: int, log_ns: int, rate: float) -> int:
    """When a message is sent [ns, monotonic]: ``wall0 + (log_time - first log_time) /
    rate``, to absolute deadlines (a late message does not delay the ones after it); a
    message logged before the first one played goes at once."""
    return wall0_ns + int(max(0, log_ns - first_log_ns) / rate)


def play_until_done(node: Replay, stop: threading.Event) -> None:
    """The replay's ``run_node`` body: play (all passes), or until SIGINT/SIGTERM."""
    n = node.play(stop)
    node.get_logger().info(f"published {n} messages in {node.passes} pass(es)")


def replay(bag: str, rate: float = 1.0, loop: bool = False, clock: bool = False,
           topics: Sequence[str] = (), start_offset: float = 0.0, delay: float = 0.0,
           match_timeout: float = 10.0, match_settle: float = 3.5) -> int:
    """``tsla replay``: play a bag in this process."""
    params = overrides({"bag": str(bag), "rate": float(rate), "loop": bool(loop),
                        "clock": bool(clock), "topics": list(topics) or [""],
                        "start_offset": float(start_offset), "delay": float(delay),
                        "match_timeout": float(match_timeout),
                        "match_settle": float(match_settle)})
    return run_node(lambda: Replay(parameter_overrides=params), args=[], body=play_until_done)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_tools replay``."""
    return run_node(Replay, args, body=play_until_done)


if __name__ == "__main__":
    sys.exit(main())

__all__ = ["BagError", "Replay", "main", "playback_qos", "replay", "send_at_ns"]
