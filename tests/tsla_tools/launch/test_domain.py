"""One graph per domain: who is the newcomer when two graphs meet (no ROS: a fake graph)."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from tsla_tools.errors import DomainBusyError, ToolError
from tsla_tools.launch.domain import (
    launcher_name,
    launcher_started_ns,
    newcomer_error,
    refuse_if_busy,
)


@dataclass
class FakeNode:
    """What discovery shows: node names, and the joint_states publishers."""

    names: list[str] = field(default_factory=list)
    state_publishers: int = 0

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        return [(n, "/") for n in self.names]

    def count_publishers(self, topic: str) -> int:
        assert topic == "/joint_states"
        return self.state_publishers


GRAPH = ["lqr", "pi", "pid", "mux", "disturbance", "plant"]


def test_the_launcher_name_carries_its_start_time() -> None:
    assert launcher_name(1234) == "tsla_up_1234"
    assert launcher_started_ns("tsla_up_1234") == 1234
    assert launcher_started_ns(launcher_name()) is not None
    for other in ("tsla_up", "tsla_up_", "tsla_up_12a", "plant", "tsla_status"):
        assert launcher_started_ns(other) is None


def test_one_graph_alone_is_no_newcomer() -> None:
    node = FakeNode([launcher_name(10), *GRAPH])
    assert newcomer_error(node, launcher_name(10)) is None


def test_the_younger_of_two_launched_graphs_stops_the_older_goes_on() -> None:
    node = FakeNode([launcher_name(10), *GRAPH, launcher_name(20), *GRAPH])
    err = newcomer_error(node, launcher_name(20))
    assert isinstance(err, DomainBusyError) and isinstance(err, ToolError)
    assert "a second plant and a second mux" in str(err)
    assert newcomer_error(node, launcher_name(10)) is None


def test_a_restarted_node_still_shown_by_discovery_is_no_newcomer() -> None:
    # the killed mux stays in discovery until its lease ends, beside the restarted one
    node = FakeNode([launcher_name(10), *GRAPH, "mux"])
    assert newcomer_error(node, launcher_name(10), {"mux": 1}) is None
    assert newcomer_error(node, launcher_name(10)) is not None  # not restarted: a newcomer
    # restarted once, but three muxes: one is someone else's
    node = FakeNode([launcher_name(10), *GRAPH, "mux", "mux"])
    err = newcomer_error(node, launcher_name(10), {"mux": 1})
    assert err is not None and "a second mux" in str(err)
    # a restart of the mux excuses no second plant
    node = FakeNode([launcher_name(10), *GRAPH, "plant"])
    assert newcomer_error(node, launcher_name(10), {"mux": 2}) is not None


def test_a_graph_started_by_hand_counts_as_the_older(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", "7")
    node = FakeNode([*GRAPH, launcher_name(20), "plant"])  # someone's ros2 run plant
    err = newcomer_error(node, launcher_name(20))
    assert err is not None
    assert "ROS_DOMAIN_ID=7" in str(err) and "a second plant" in str(err)
    assert "ROS_DOMAIN_ID=8 tsla up" in str(err)  # the way out


def test_before_start_any_plant_mux_or_state_publisher_is_someone_elses(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", "100")
    refuse_if_busy(FakeNode(["tsla_status"]), wait=0.0)  # no graph: fine
    with pytest.raises(DomainBusyError, match=r"ROS_DOMAIN_ID=100 \(nodes mux found\)"):
        refuse_if_busy(FakeNode(["mux"]), wait=0.0)
    with pytest.raises(DomainBusyError,
                       match=r"ROS_DOMAIN_ID=100 \(a joint_states publisher found\)"):
        refuse_if_busy(FakeNode(["my_sim"], state_publishers=1), wait=0.0)
