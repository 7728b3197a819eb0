"""The supervisor's status line without DDS: a fake node hands the view's own callbacks
real ``DiagnosticArray`` messages, a fake polled source its ``JointState`` samples (and
junk); a fake wall clock.

No rclpy: the QoS module (the one import of the view that needs rclpy) is replaced by a
stand-in for the constructor; the messages are plain generated Python classes.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

import tsla_msgs_py
from tsla_msgs_py import topics
from tsla_tools.launch import status
from tsla_tools.launch.status import FROZEN_AFTER_S, StatusView


class FakeNode:
    """Records ``create_subscription`` calls: topic -> (message type, callback, qos)."""

    def __init__(self) -> None:
        self.subs: dict[str, tuple[type, Callable[[Any], None], object]] = {}

    def create_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None],
                            qos: object) -> object:
        self.subs[topic] = (msg_type, callback, qos)
        return object()


class FakeSource:
    """Stands in for the polled ``joint_states`` subscription: what is queued is taken at
    the view's next poll."""

    def __init__(self) -> None:
        self.queue: list[Any] = []
        self.destroyed = False

    def take(self, sink: Callable[[Any, dict[str, int | None]], None],
             limit: int | None = None) -> int:
        taken, self.queue = self.queue, []
        for msg in taken:
            sink(msg, {})
        return len(taken)

    def destroy(self) -> None:
        self.destroyed = True


class FakeTime:
    """Stands in for the module ``time`` inside ``status``: ``monotonic`` is set by hand."""

    def __init__(self, t: float = 50.0) -> None:
        self.t = t

    def monotonic(self) -> float:
        return self.t


@dataclass
class Rig:
    view: StatusView
    node: FakeNode
    clock: FakeTime
    source: FakeSource

    def state(self, msg: Any) -> None:
        """A sample arrives and the view polls (as ``tsla up`` does every 50 ms)."""
        self.source.queue.append(msg)
        self.view.poll()

    def diag(self, msg: Any) -> None:
        self.node.subs[topics.DIAGNOSTICS][1](msg)

    def publish(self, name: str, **values: object) -> None:
        """One node's diagnostics, the way the nodes publish them (``str(value)``)."""
        st = DiagnosticStatus(name=name, values=[KeyValue(key=k, value=str(v))
                                                 for k, v in values.items()])
        self.diag(DiagnosticArray(status=[st]))


QOS = SimpleNamespace(OBSERVER_QOS="observer-qos", DIAGNOSTICS_QOS="diagnostics-qos")


@pytest.fixture
def rig(monkeypatch: pytest.MonkeyPatch) -> Iterator[Rig]:
    monkeypatch.setitem(sys.modules, "tsla_msgs_py.qos", QOS)
    monkeypatch.setattr(tsla_msgs_py, "qos", QOS, raising=False)
    clock = FakeTime()
    monkeypatch.setattr(status, "time", clock)
    node = FakeNode()
    source = FakeSource()
    yield Rig(StatusView(node, samples=source), node, clock, source)


def joint_state(stamp_ns: int, x: float = 0.0, theta: float = math.pi, xdot: float = 0.0,
                thetadot: float = 0.0, names: tuple[str, str] = ("cart", "pole")) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = list(names)
    msg.position = [x, theta] if names[0] == "cart" else [theta, x]
    msg.velocity = [xdot, thetadot] if names[0] == "cart" else [thetadot, xdot]
    msg.effort = [0.0, 0.0]
    return msg


# ---------------------------------------------------------------------------- wiring, line
def test_diagnostics_come_through_the_executor_and_samples_only_when_polled(
        rig: Rig) -> None:
    assert rig.node.subs[topics.DIAGNOSTICS][0] is DiagnosticArray
    assert rig.node.subs[topics.DIAGNOSTICS][2] == "diagnostics-qos"
    assert topics.JOINT_STATES not in rig.node.subs  # no executor wakes for a sample
    rig.source.queue.append(joint_state(2_000_000_000, x=0.25))
    assert rig.view.state is None  # queued, not yet taken
    assert "x=+0.2500 m" in rig.view.line()  # the line polls first
    rig.view.close()
    assert rig.source.destroyed


def test_by_default_samples_come_from_a_polled_best_effort_subscription(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import tsla_msgs_py.polled

    monkeypatch.setitem(sys.modules, "tsla_msgs_py.qos", QOS)
    monkeypatch.setattr(tsla_msgs_py, "qos", QOS, raising=False)
    made: list[tuple[object, ...]] = []

    class Polled(FakeSource):
        def __init__(self, *args: object) -> None:
            super().__init__()
            made.append(args)

    monkeypatch.setattr(tsla_msgs_py.polled, "PolledSubscription", Polled)
    node = FakeNode()
    StatusView(node)
    assert made == [(node, JointState, topics.JOINT_STATES, "observer-qos")]


def test_nothing_yet(rig: Rig) -> None:
    assert rig.view.line() == "waiting for joint_states ..."
    assert rig.view.alarms() == [] and math.isnan(rig.view.frozen_for())
    rig.clock.t += 1e6
    assert rig.view.alarms() == []  # no sample ever: not FROZEN


def test_head_shows_time_selected_controller_position_and_wrapped_angle(rig: Rig) -> None:
    # theta = -pi + 0.1 is the upright plus 0.1 rad, one turn away: phi = 0.1 rad
    rig.state(joint_state(12_500_000_000, x=0.1234, theta=-math.pi + 0.1))
    rig.publish("tsla/mux", selected="pid", active="pid", fallback_engaged=False)
    rig.publish("tsla/plant", rate_hz_achieved=199.8, latency_ms_median=0.4,
                latency_ms_p99=1.5, deadline_misses=3)
    line = rig.view.line()
    assert line.startswith("t=   12.50s  active=pid    x=+0.1234 m  phi= +5.730 deg  ")
    assert "rate=199.8 Hz" in line and "latency=0.4 ms (p99 1.5)" in line
    assert line.endswith("misses=3")  # no alarm: nothing after the head
    assert rig.view.state is not None and rig.view.state[0] == 12_500_000_000


def test_joints_are_read_by_name(rig: Rig) -> None:
    rig.state(joint_state(1, x=-0.5, theta=math.pi - 0.2, names=("pole", "cart")))
    assert "x=-0.5000 m" in rig.view.line() and "phi=-11.459 deg" in rig.view.line()


# ---------------------------------------------------------------------------- alarms
PLANT_OK = {"diverged": False, "fallen": False, "fallen_at_s": -1.0, "tripped": False,
            "watchdog_active": False, "joint_states_writers": 1, "second_plant": False}


@pytest.mark.parametrize("plant, mux, alarm", [
    ({"diverged": True}, {}, "DIVERGED (frozen until ~/reset)"),
    ({"fallen": True, "fallen_at_s": 3.25}, {}, "FALLEN (|phi| > 90 deg at t=3.25 s)"),
    ({"tripped": True}, {}, "TRIPPED (track limit)"),
    ({"watchdog_active": True}, {}, "WATCHDOG (no fresh command: force 0)"),
    ({}, {"fallback_engaged": True, "active": "lqr", "selected": "pid"},
     "FALLBACK (lqr stale, pid drives)"),
    ({"joint_states_writers": 2}, {}, "SECOND WRITER on joint_states (2 publishers): "
                                      "another graph on this ROS_DOMAIN_ID?"),
    ({"second_plant": True}, {}, "SECOND WRITER on joint_states (1 publishers): "
                                 "another graph on this ROS_DOMAIN_ID?"),
    ({}, {"driver_silent": True, "silent_controller": "pid", "fallback_engaged": True,
          "selected": "pid"},
     "SILENT (pid drives and answers nothing: no controller drives the plant)"),
    ({}, {"lqr_writers": 0, "unpublished_switches": 2},
     "NO PUBLISHER for the active controller lqr (2 switch(es) to an unpublished "
     "controller)"),
    ({}, {"switch_pending": "pid", "pid_writers": 0, "lqr_writers": 1,
          "unpublished_switches": 1},
     "NO PUBLISHER for the active controller pid (1 switch(es) to an unpublished "
     "controller)"),
])
def test_each_flag_raises_its_alarm(rig: Rig, plant: dict[str, object],
                                    mux: dict[str, object], alarm: str) -> None:
    rig.state(joint_state(5_000_000))
    rig.publish("tsla/plant", **{**PLANT_OK, **plant})
    rig.publish("tsla/mux", **{"active": "lqr", "selected": "lqr",
                               "fallback_engaged": False, **mux})
    assert rig.view.alarms() == [alarm]
    assert rig.view.line().endswith("  | " + alarm)
    # the next diagnostics replace the last ones: the alarm goes when the flag does
    rig.publish("tsla/plant", **PLANT_OK)
    rig.publish("tsla/mux", active="lqr", selected="lqr", fallback_engaged=False)
    assert rig.view.alarms() == []
    rig.publish("tsla/plant", **{**PLANT_OK, **plant})
    rig.publish("tsla/mux", **{"active": "lqr", "selected": "lqr", **mux})
    rig.publish("tsla/plant")  # a status without the flag at all: the latest one counts
    rig.publish("tsla/mux")
    assert rig.view.alarms() == []


def test_all_alarms_worst_first(rig: Rig) -> None:
    rig.state(joint_state(5_000_000))
    rig.clock.t += 2.5
    rig.publish("tsla/plant", diverged=True, fallen=True, fallen_at_s=1.5, tripped=True,
                watchdog_active=True, joint_states_writers=3, rejected_commands_stale=2)
    rig.publish("tsla/mux", fallback_engaged=True, active="pi", selected="pid")
    rig.state(None)
    got = rig.view.alarms()
    assert [a.split(" ")[0] for a in got] == ["DIVERGED", "FALLEN", "TRIPPED", "WATCHDOG",
                                             "FROZEN", "FALLBACK", "SECOND", "rejected:",
                                             "unreadable"]
    assert got[4] == "FROZEN (no new sample for 2 s)" and got[-2] == "rejected: plant 2"
    assert got[-1] == "unreadable messages seen here: 1"


def test_missing_plant_fields_read_as_no_alarm(rig: Rig) -> None:
    rig.publish("tsla/plant", fallen=True)  # no fallen_at_s
    rig.publish("tsla/mux", fallback_engaged=True)  # no names
    assert rig.view.alarms() == ["FALLEN (|phi| > 90 deg at t=? s)", "FALLBACK (? stale, ? drives)"]


def test_frozen_after_a_second_without_a_new_sample(rig: Rig) -> None:
    rig.state(joint_state(1_000))
    assert rig.view.frozen_for() == 0.0
    rig.clock.t += 0.5
    rig.state(joint_state(1_000))  # the same sample again is no progress
    assert rig.view.frozen_for() == 0.5 and rig.view.alarms() == []
    rig.clock.t += FROZEN_AFTER_S - 0.5  # exactly one second: not yet
    assert rig.view.alarms() == []
    rig.clock.t += 0.25
    rig.state(joint_state(1_000))
    assert rig.view.alarms() == ["FROZEN (no new sample for 1 s)"]
    rig.clock.t += 3.5
    assert rig.view.alarms() == ["FROZEN (no new sample for 5 s)"]  # 4.75 s, rounded
    rig.state(joint_state(2_000))  # a new sample: it flows again
    assert rig.view.frozen_for() == 0.0 and rig.view.alarms() == []


def test_rejected_counters_summed_per_node(rig: Rig) -> None:
    rig.publish("tsla/mux", rejected_stale=3, rejected_future=0,
                rejected_samples_malformed=2, from_lqr_rejected=5, switches=7)
    rig.publish("tsla/plant", rejected_commands_conflict=1.0, last_rejected_reason="x",
                rejected_reason="stale", rejected_last_reason=2,  # a *_reason is no counter
                rejected_disturbances_stale="n/a")
    rig.publish("tsla/controller/lqr", rejected_stale=0)  # all zero: not listed
    rig.publish("tsla/disturbance", rejected_future=4)
    assert rig.view.rejected() == {"mux": 5, "plant": 1, "disturbance": 4}
    assert rig.view.alarms() == ["rejected: mux 5, plant 1, disturbance 4"]


# ---------------------------------------------------------------------------- hostile input
def _js(**fields: Any) -> SimpleNamespace:
    base: dict[str, Any] = {"header": SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=0)),
                            "name": ["cart", "pole"], "position": [0.0, 3.0],
                            "velocity": [0.0, 0.0], "effort": []}
    return SimpleNamespace(**{**base, **fields})


BAD_STATES = [
    None, object(), 42, "joint_states",
    _js(name=["a", "b"]), _js(name=None), _js(name=7), _js(position=[0.0]),
    _js(velocity=[]), _js(position=[math.nan, 3.0]), _js(velocity=[0.0, math.inf]),
    _js(position=["x", 3.0]), _js(position=None), _js(header=None),
    _js(header=SimpleNamespace(stamp=SimpleNamespace(sec="now", nanosec=0))),
    _js(effort=None),
]


def test_unreadable_samples_are_counted_and_keep_the_last_good_state(rig: Rig) -> None:
    rig.state(joint_state(7_000_000_000, x=0.25))
    good = rig.view.line()
    for i, msg in enumerate(BAD_STATES, start=1):
        rig.state(msg)
        assert rig.view.malformed == i, msg
    assert rig.view.state == (7_000_000_000, [0.25, 0.0, math.pi, 0.0])
    assert rig.view.line() == f"{good}  | unreadable messages seen here: {len(BAD_STATES)}"


BAD_DIAGS = [
    None, 5, SimpleNamespace(status=None), SimpleNamespace(status=3),
    SimpleNamespace(status=[SimpleNamespace(name="tsla/x", values=None)]),
    SimpleNamespace(status=[SimpleNamespace(name="tsla/x", values=[SimpleNamespace(key="k")])]),
    SimpleNamespace(status=[SimpleNamespace(values=[])]),
]


def test_unreadable_diagnostics_are_counted_never_raised(rig: Rig) -> None:
    for i, msg in enumerate(BAD_DIAGS, start=1):
        rig.diag(msg)
        assert rig.view.malformed == i, msg
    assert rig.view.line() == ("waiting for joint_states ...  | unreadable messages seen "
                               f"here: {len(BAD_DIAGS)}")


@pytest.mark.parametrize("values", [
    {"rejected_stale": "nan"}, {"rejected_stale": ""}, {"rejected_stale": "many"},
    {"joint_states_writers": "two"}, {"joint_states_writers": "nan"},
    {"joint_states_writers": ""}, {"diverged": "maybe"}, {"fallen_at_s": "{}"},
    {"rate_hz_achieved": "\u00e9\u00e8", "deadline_misses": "-"},
])
def test_odd_diagnostics_values_never_raise(rig: Rig, values: dict[str, str]) -> None:
    rig.state(joint_state(1))
    rig.publish("tsla/plant", **values)
    rig.publish("tsla/mux", **values)
    assert rig.view.alarms() == []
    assert rig.view.line().startswith("t=")


@pytest.mark.parametrize("value", ["inf", "-inf", "1e400"])
def test_an_infinite_rejected_counter_never_raises(rig: Rig, value: str) -> None:
    rig.state(joint_state(1))
    rig.publish("tsla/stranger", rejected_stale=value)  # anyone on the domain may publish
    assert "waiting" not in rig.view.line()


def test_realtime_stamps_show_the_time_since_the_first_sample(rig: Rig) -> None:
    """Realtime stamps are system time (epoch): the line counts from the first sample."""
    start = 1_766_620_800_000_000_000
    rig.state(joint_state(start))
    rig.state(joint_state(start + 2_250_000_000))
    assert rig.view.line().startswith("t=    2.25s  ")
    assert rig.view.state is not None and rig.view.state[0] == 2_250_000_000
