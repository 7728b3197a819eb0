"""Test-side helpers to observe and drive a running graph."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from helpers import spin_until
from sensor_msgs.msg import JointState

from tsla_controllers import registry
from tsla_msgs_py import qos, topics
from tsla_msgs_py.convert import force_to_wrench, joint_state_to_state, wrench_to_force
from tsla_msgs_py.plant_time import run_origin_ns


@dataclass
class Recorder:
    """Collects joint_states samples, commands and diagnostics in the test process."""

    node: Any
    samples: list[tuple[int, np.ndarray, float]] = field(default_factory=list)
    commands: list[tuple[int, float]] = field(default_factory=list)
    command_meta: list[tuple[int, str, float]] = field(default_factory=list)  # stamp, source, wall
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)
    lossy: bool = False
    """Keep only what a loop subscriber would (qos.LOOP_QOS: samples and diagnostics)."""
    background: bool = False
    """Spin the node in a thread of its own (:meth:`close` stops it): for a test that does
    not spin for seconds (it drives a browser) while a lockstep plant runs on. A node that
    subscribes at full rate and is not spun backs up its DDS readers and delays even the
    replies of the test's other service clients."""

    def __post_init__(self) -> None:
        self._executor: Any = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.node.create_subscription(JointState, topics.JOINT_STATES, self._on_state,
                                      qos.LOOP_QOS if self.lossy else qos.STATE_QOS)
        self.per_controller: dict[str, dict[int, float]] = {c: {} for c in registry.NAMES}
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                      qos.DIAGNOSTICS_QOS)
        if self.lossy:
            return
        self.node.create_subscription(WrenchStamped, topics.CMD_FORCE, self._on_cmd,
                                      qos.COMMAND_QOS)
        for c in registry.NAMES:
            self.node.create_subscription(
                WrenchStamped, topics.controller_cmd_topic(c),
                lambda m, c=c: self.per_controller[c].__setitem__(*reversed(wrench_to_force(m))),
                qos.COMMAND_QOS)

    def __enter__(self) -> Recorder:
        """Start the background spin (``background=True``)."""
        if self.background and self._thread is None:
            from rclpy.executors import SingleThreadedExecutor

            self._executor = SingleThreadedExecutor()
            self._executor.add_node(self.node)
            self._thread = threading.Thread(target=self._executor.spin, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._thread is not None:
            self._executor.shutdown(timeout_sec=2.0)
            self._thread.join(timeout=5.0)
            self._thread = None

    def _on_state(self, msg: JointState) -> None:
        state, effort, stamp = joint_state_to_state(msg)
        self.samples.append((stamp, state, effort))

    def _on_cmd(self, msg: WrenchStamped) -> None:
        f, stamp = wrench_to_force(msg)
        self.commands.append((stamp, f))
        self.command_meta.append((stamp, msg.header.frame_id, time.monotonic()))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}

    def matched(self, *topic_names: str) -> bool:
        """Whether this recorder's subscriptions on these topics have matched a publisher
        (the graph's view of a topic says nothing of this participant's own matches)."""
        want = {t.lstrip("/") for t in topic_names}
        subs = [s for s in self.node.subscriptions if s.topic_name.lstrip("/") in want]
        return len(subs) >= len(want) and all(s.get_publisher_count() > 0 for s in subs)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        if self._thread is None:
            return spin_until(self.node, predicate, timeout)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:  # the background thread spins
            if predicate():
                return True
            time.sleep(0.02)
        return predicate()

    def states(self) -> np.ndarray:
        return np.array([s for _, s, _ in self.samples])

    def efforts(self) -> np.ndarray:
        return np.array([e for _, _, e in self.samples])

    def sim_time(self) -> float:
        """Plant time of the newest sample [s]: its stamp (lockstep), or the time since the
        held sample 0 the clock started from (realtime stamps are system time:
        :func:`~tsla_msgs_py.plant_time.run_origin_ns`)."""
        if not self.samples:
            return -1.0
        return (self.samples[-1][0] - self.origin()) * 1e-9

    def origin(self) -> int:
        """The run's origin [ns] from the samples received so far (0 in lockstep)."""
        return run_origin_ns(sorted(t for t, _, _ in self.samples))

    def stamps(self) -> np.ndarray:
        return np.array([t for t, _, _ in self.samples])

    def times(self) -> np.ndarray:
        """Plant time of every sample [s]: the stamp (lockstep), or the time since the held
        sample 0 the clock started from (realtime; earlier re-sends of it are negative)."""
        stamps = self.stamps()
        return (stamps - self.origin()) * 1e-9 if stamps.size else stamps


class EchoController:
    """A controller inside the test process: answers each sample with law(state)."""

    def __init__(self, node: Any, law: Callable[[np.ndarray], float],
                 topic: str = topics.CMD_FORCE) -> None:
        self.law = law
        self.pub = node.create_publisher(WrenchStamped, topic, qos.COMMAND_QOS)
        node.create_subscription(JointState, topics.JOINT_STATES, self._on_state, qos.STATE_QOS)

    def _on_state(self, msg: JointState) -> None:
        state, _, stamp = joint_state_to_state(msg)
        self.pub.publish(force_to_wrench(self.law(state), stamp))


def wait_connected(node: Any, topic: str, subscribers: int = 0, publishers: int = 0,
                   timeout: float = 20.0) -> bool:
    return spin_until(node, lambda: node.count_subscribers(topic) >= subscribers
                      and node.count_publishers(topic) >= publishers, timeout)



class Pacer:
    """Stands in for the disturbance node in lockstep (``sync_disturbance``): the plant
    waits for this test's (zero) disturbance on every sample, so the test can act at an
    exact plant time before it lets the loop go on."""

    def __init__(self, node: Any) -> None:
        from tsla_msgs_py.convert import disturbance_to_wrench

        self._make = disturbance_to_wrench
        self.pending: list[int] = []
        self.pub = node.create_publisher(WrenchStamped, topics.DISTURBANCE,
                                         qos.DISTURBANCE_QOS)
        node.create_subscription(JointState, topics.JOINT_STATES,
                                 lambda m: self.pending.append(joint_state_to_state(m)[2]),
                                 qos.STATE_QOS)

    def release(self, hook: Callable[[int], None] | None = None) -> None:
        if self.pub.get_subscription_count() == 0:
            return  # not matched to the plant yet: a disturbance now would be lost for good
        pending, self.pending = self.pending, []
        for stamp in pending:
            if hook is not None:
                hook(stamp)
            self.pub.publish(self._make(0.0, 0.0, stamp))
