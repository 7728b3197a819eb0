"""The loop survives what others publish, on a realtime graph and in lockstep.

One graph per mode (lqr active; pi and pid on hot standby; anfis with a model; mux;
disturbance) balances from a small tilt while this test, a stranger on the domain,
publishes what a misbehaving node would. After each attack: every node is still running,
the plant's true pendulum stayed up (its own ``max_abs_phi_deg_window`` diagnostics) and
the counter that names the attack moved.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from helpers import spin_until
from sensor_msgs.msg import JointState

from tsla_msgs_py import qos, topics
from tsla_msgs_py.convert import ns_to_stamp
from tsla_msgs_py.params_client import get_parameters, set_parameters
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TILT = [0.0, 0.0, math.pi + 0.05, 0.0]
UP_DEG = 10.0  # "the pendulum stays up": |phi| of the true state below this throughout

FAR_FUTURE = (2**31 - 1) * 10**9
"""A stamp far ahead of the plant's clock in both modes [ns]: 68 years of lockstep plant
time, 2038-01-19 on the realtime (system) clock: the last second a
``builtin_interfaces/Time`` holds (``sec`` is int32; a larger one wraps into the past)."""


class Stranger:
    """The test's node: watches diagnostics and the samples, publishes the attacks."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.diag: dict[str, dict[str, str]] = {}
        self.max_phi: list[float] = []
        self.last_stamp = -1
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                 qos.DIAGNOSTICS_QOS)
        node.create_subscription(JointState, topics.JOINT_STATES, self._on_js, qos.LOOP_QOS)
        self.js = node.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        self.cmd: dict[str, Any] = {}
        self.spoof: list[float] | None = None  # positions to spoof on the next sample
        self.spoof_every = 0.3  # [s] between spoofs
        self.spoofs = 0
        self._last_spoof = -math.inf

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diag[st.name] = {kv.key: kv.value for kv in st.values}
            if st.name == "tsla/plant":
                self.max_phi.append(float(self.diag[st.name].get("max_abs_phi_deg_window",
                                                                 "nan")))

    def _on_js(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if 0 <= stamp < FAR_FUTURE and len(msg.position) == 2:  # ours are not counted
            self.last_stamp = max(self.last_stamp, stamp)
            now = time.monotonic()
            if self.spoof is not None and now - self._last_spoof >= self.spoof_every:
                # from the callback: the sample's stamp is still the loop's current one
                # (in lockstep the next sample follows within a millisecond or two)
                self._last_spoof = now
                self.spoofs += 1
                self.js.publish(joint_state(stamp, self.spoof, [0.0, 0.0]))

    def command_pub(self, topic: str) -> Any:
        if topic not in self.cmd:
            self.cmd[topic] = self.node.create_publisher(WrenchStamped, topic,
                                                         qos.COMMAND_QOS)
        return self.cmd[topic]

    def counter(self, status: str, key: str) -> int:
        try:
            return int(float(self.diag.get(status, {}).get(key, "0")))
        except ValueError:
            return 0

    def spin(self, seconds: float) -> None:
        spin_until(self.node, lambda: False, seconds)

    def wait(self, predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
        return spin_until(self.node, predicate, timeout)

    def attack(self, publish: Callable[[], None], predicate: Callable[[], bool],
               timeout: float = 20.0) -> bool:
        """Publish (again every 0.5 s) until ``predicate``: the loop's subscriptions keep a
        short history, so a stranger's message can be displaced by the plant's own before a
        node takes it (by design: a backlog is dropped, not served late)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            publish()
            if spin_until(self.node, predicate, 0.5):
                return True
        return False


def joint_state(stamp: int, position: list[float], velocity: list[float],
                names: tuple[str, ...] = ("cart", "pole")) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp)
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = position, velocity, [0.0] * len(position)
    return msg


def wrench(stamp: int, force: float) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(stamp)
    msg.wrench.force.x = force
    return msg


@pytest.fixture(scope="module", params=["realtime", "lockstep"])
def graph(request: pytest.FixtureRequest, rclpy_context: None,
          tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Graph, Stranger]]:
    import rclpy

    from tsla_controllers.anfis import genfis_grid, save_model

    tmp = tmp_path_factory.mktemp(f"hostile-{request.param}")
    X = np.array([[-1.0] * 4, [1.0] * 4])
    model = genfis_grid(X, 2)
    model.consequents[:, :4] = -np.array([-34.641, -20.726, 67.034, 13.088])
    path = save_model(model, tmp / "anfis.json")
    node = rclpy.create_node(f"stranger_{request.param}")
    stranger = Stranger(node)
    plant: dict[str, Any] = {"initial_state": TILT}
    if request.param == "lockstep":
        plant["min_subscribers"] = 7  # 4 controllers, mux, disturbance, this test
    spec = GraphSpec(mode=request.param, controllers=["lqr", "pi", "pid", "anfis"],
                     active="lqr", anfis_model=str(path), node_params={"plant": plant},
                     log_dir=str(tmp / "logs"))
    with Graph(spec) as g:
        assert stranger.wait(lambda: stranger.counter("tsla/plant", "ticks") > 200, 90), \
            g.log_tail("plant")
        yield g, stranger
    node.destroy_node()


def _still_balancing(g: Graph, s: Stranger, seconds: float = 2.0) -> None:
    n = len(s.max_phi)
    s.wait(lambda: len(s.max_phi) >= n + max(1, int(seconds)), seconds + 10)
    g.check_alive()  # every node still runs
    assert s.max_phi[-1] < UP_DEG, s.max_phi[-5:]
    assert s.diag["tsla/plant"]["diverged"] == "False"


def test_malformed_joint_states_are_ignored(graph: tuple[Graph, Stranger]) -> None:
    g, s = graph
    before = s.counter("tsla/controller/lqr", "rejected_malformed")
    mux_before = s.counter("tsla/mux", "rejected_samples_malformed")

    def publish() -> None:
        stamp = max(s.last_stamp, 0)
        s.js.publish(joint_state(stamp, [0.1], [0.0]))
        s.js.publish(joint_state(stamp, [0.1, 3.0], [0.0, 0.0], names=("foo", "bar")))

    assert s.attack(publish, lambda: (
        s.counter("tsla/controller/lqr", "rejected_malformed") >= before + 2
        and s.counter("tsla/mux", "rejected_samples_malformed") >= mux_before + 2)), s.diag
    _still_balancing(g, s)


def test_a_joint_state_from_the_far_future_is_not_adopted(graph: tuple[Graph, Stranger]
                                                         ) -> None:
    g, s = graph
    assert s.attack(lambda: s.js.publish(joint_state(FAR_FUTURE, [0.0, math.pi], [0.0, 0.0])),
                    lambda: s.counter("tsla/controller/lqr", "rejected_future") >= 1
                    and s.counter("tsla/mux", "rejected_samples_future") >= 1), s.diag
    _still_balancing(g, s)


def test_far_future_commands_neither_freeze_the_mux_nor_block_a_switch(
        graph: tuple[Graph, Stranger]) -> None:
    g, s = graph
    def publish() -> None:
        for name in ("lqr", "pi"):
            s.command_pub(topics.controller_cmd_topic(name)).publish(wrench(FAR_FUTURE, 1.0))

    assert s.attack(publish, lambda: s.counter("tsla/mux", "rejected_future") >= 2), s.diag
    _still_balancing(g, s)
    switches = s.counter("tsla/mux", "switches")
    assert set_parameters(s.node, "mux", {"active": "pid"})[0].successful
    assert s.wait(lambda: s.counter("tsla/mux", "switches") > switches)
    assert s.diag["tsla/mux"]["selected"] in ("pid", "lqr")
    assert set_parameters(s.node, "mux", {"active": "lqr"})[0].successful
    assert s.wait(lambda: s.diag["tsla/mux"]["selected"] == "lqr")
    _still_balancing(g, s)


def test_nan_samples_leave_no_nan_in_the_pid(graph: tuple[Graph, Stranger]) -> None:
    g, s = graph

    def publish() -> None:
        for _ in range(5):
            s.js.publish(joint_state(max(s.last_stamp, 0), [math.nan, math.nan], [0.0, 0.0]))

    assert s.attack(publish, lambda: s.counter("tsla/controller/pid", "rejected_nonfinite")
                    >= 5), s.diag.get("tsla/controller/pid")
    s.spin(1.5)
    assert s.counter("tsla/controller/pid", "nonfinite_outputs") == 0
    assert s.counter("tsla/controller/pi", "nonfinite_outputs") == 0
    _still_balancing(g, s)


def test_an_absurd_force_never_reaches_the_physics(graph: tuple[Graph, Stranger]) -> None:
    g, s = graph
    pub = s.command_pub(topics.CMD_FORCE)
    assert s.attack(lambda: pub.publish(wrench(max(s.last_stamp, 0), 1e300)),
                    lambda: s.counter("tsla/plant", "rejected_implausible") >= 1), s.diag
    _still_balancing(g, s)


def test_a_spoofed_sample_for_the_current_stamp_is_a_conflict(graph: tuple[Graph, Stranger]
                                                             ) -> None:
    g, s = graph
    before = s.counter("tsla/controller/lqr", "rejected_conflict")
    # A spoof must reach the controller while its stamp is the loop's current one: it is
    # sent from the stranger's sample callback, one every 0.3 s until the counter moves
    # (a spoof that arrives first is taken, and the real sample is then the conflict:
    # either way the counter moves, and one spoofed step must not topple the pendulum).
    s.spoof = [0.0, math.pi + 0.5]
    try:
        assert s.wait(lambda: s.counter("tsla/controller/lqr", "rejected_conflict") > before,
                      30.0), (s.spoofs, s.diag.get("tsla/controller/lqr"))
    finally:
        s.spoof = None
    print(f"conflict counted after {s.spoofs} spoofs")
    _still_balancing(g, s)
    assert float(s.diag["tsla/plant"]["max_abs_x_m_window"]) < 0.5


def test_floods_are_dropped_without_delaying_the_loop(graph: tuple[Graph, Stranger]) -> None:
    g, s = graph
    pub = s.command_pub(topics.controller_cmd_topic("lqr"))
    # 2.5 kHz on each of the two topics for 3 s (the bench floods each topic at 5 kHz for
    # 10 s on an otherwise idle machine: benchmarks/bench_flood.py)
    start = time.monotonic()
    end = start + 3.0
    n = 0
    while time.monotonic() < end:
        pub.publish(wrench(max(s.last_stamp, 0), math.inf))
        s.js.publish(joint_state(1, [0.0, math.pi], [0.0, 0.0]))  # stale: plant time 1 ns
        n += 1
        if n % 20 == 0:
            s.spin(0.001)
            ahead = start + n / 2500.0 - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
    assert s.wait(lambda: s.counter("tsla/mux", "rejected_nonfinite") > 0)
    assert s.wait(lambda: s.counter("tsla/controller/lqr", "rejected_stale") > 0)
    print(f"flood: {n} +inf commands and {n} stale samples in 3 s")
    _still_balancing(g, s)


def test_a_model_that_would_crash_the_anfis_node_is_refused(graph: tuple[Graph, Stranger],
                                                            tmp_path: Path) -> None:
    g, s = graph
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    res = set_parameters(s.node, "anfis", {"model": str(deep)})[0]
    assert not res.successful and "deep.json" in res.reason
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "tsla-anfis", "version": 1}))
    assert not set_parameters(s.node, "anfis", {"model": str(bad)})[0].successful
    assert get_parameters(s.node, "anfis", ["model"])["model"] != str(deep)
    _still_balancing(g, s)
