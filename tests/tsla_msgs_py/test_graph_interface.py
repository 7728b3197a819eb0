"""Every node uses the topic names of ``tsla_msgs_py.topics`` and the QoS profiles of
``tsla_msgs_py.qos``, and its class docstring names what it really uses (in-process nodes)."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tsla_controllers import registry
from tsla_msgs_py import qos, topics
from tsla_msgs_py.node import overrides

pytestmark = pytest.mark.ros
OWN = {"/parameter_events"}  # rclpy's


def rooted(name: str) -> str:
    return "/" + name.lstrip("/")


def endpoints(node: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    pubs = {p.topic_name: p.qos_profile for p in node.publishers if p.topic_name not in OWN}
    subs = {s.topic_name: s.qos_profile for s in node.subscriptions}
    # a realtime plant's inputs: its own subscriptions, taken by its tick thread
    subs.update({s.topic_name: s.qos_profile for s in getattr(node, "polled_subscriptions", ())})
    return pubs, subs


@pytest.fixture
def built(rclpy_context: None) -> Iterator[Callable[..., Any]]:
    made: list[Any] = []

    def build(cls: type, **params: Any) -> Any:
        node = cls(parameter_overrides=overrides(params))
        made.append(node)
        return node

    yield build
    for node in made:
        node.close()
        node.destroy_node()


def anfis_model(tmp_path: Path) -> str:
    from tsla_controllers.anfis import genfis_grid, save_model

    model = genfis_grid(np.array([[-1.0] * 4, [1.0] * 4]), 2)
    return str(save_model(model, tmp_path / "m.json"))


def check_docstring(node: Any, pubs: dict[str, Any], subs: dict[str, Any],
                    depths_of: list[Any] | None = None) -> None:
    """Every topic is named in the class docstring, and every ``KEEP_LAST N`` it claims is
    the depth of one of its endpoints (``depths_of``: those QoS profiles, default the
    endpoints given)."""
    doc = " ".join(c.__doc__ or "" for c in type(node).__mro__ if c.__module__.startswith("tsla"))
    for name in [*pubs, *subs]:
        rel = name.lstrip("/")
        generic = re.sub(r"^controllers/[a-z]+/", "controllers/<name>/", rel)
        assert f"``{rel}``" in doc or f"``{generic}``" in doc or f"``/{rel}``" in doc, (
            type(node).__name__, name)
    depths = {p.depth for p in (depths_of or [*pubs.values(), *subs.values()])}
    for claimed in re.findall(r"KEEP_LAST (\d+)", doc):
        assert int(claimed) in depths, (type(node).__name__, claimed, depths)


def test_plant(built) -> None:
    from tsla_plant.plant_node import PlantNode

    seen: dict[str, Any] = {}
    seen_subs: dict[str, Any] = {}
    for mode in ("realtime", "lockstep"):
        node = built(PlantNode, mode=mode, min_subscribers=1)
        pubs, subs = endpoints(node)
        want = {rooted(topics.JOINT_STATES): qos.STATE_QOS,
                rooted(topics.DIAGNOSTICS): qos.DIAGNOSTICS_QOS}
        if mode == "lockstep":
            want[topics.CLOCK] = qos.CLOCK_QOS
        assert pubs == want
        # lockstep: through the executor; realtime: the tick thread's (tsla_msgs_py.polled)
        inputs = qos.LOOP_QOS if mode == "lockstep" else qos.TICK_QOS
        assert subs == {rooted(topics.CMD_FORCE): inputs, rooted(topics.DISTURBANCE): inputs}
        seen.update(pubs)
        seen_subs.update({f"{name} ({mode})": q for name, q in subs.items()})
    node = built(PlantNode, **{"hardware.profile": "ip02"})  # sensors: true_state too
    pubs, _ = endpoints(node)
    assert pubs[rooted(topics.TRUE_STATE)] == qos.STATE_QOS
    seen.update(pubs)
    # the docstring covers both modes and the profiles
    check_docstring(node, seen, {n.split(" ")[0]: q for n, q in seen_subs.items()},
                    depths_of=[*seen.values(), *seen_subs.values()])


def test_controllers(built, tmp_path: Path) -> None:
    from tsla_controllers.nodes.controller_node import node_class

    for name in registry.NAMES:
        params = {"model": anfis_model(tmp_path)} if registry.get(name).needs_model else {}
        node = built(node_class(registry.get(name)), **params)
        assert node.get_name() == name
        pubs, subs = endpoints(node)
        assert pubs == {rooted(topics.controller_cmd_topic(name)): qos.COMMAND_QOS,
                        rooted(topics.DIAGNOSTICS): qos.DIAGNOSTICS_QOS}
        assert subs == {rooted(topics.JOINT_STATES): qos.LOOP_QOS,
                        rooted(topics.CONTROLLERS_ACTIVE): qos.ACTIVE_QOS}
        check_docstring(node, pubs, subs)


def test_mux(built) -> None:
    from tsla_controllers.node_specs import MUX_SPEC
    from tsla_controllers.nodes.mux_node import MuxNode

    node = built(MuxNode)  # by default it listens to the built-ins (a graph names its own)
    pubs, subs = endpoints(node)
    assert pubs == {rooted(topics.CMD_FORCE): qos.COMMAND_QOS,
                    rooted(topics.CONTROLLERS_ACTIVE): qos.ACTIVE_QOS,
                    rooted(topics.DIAGNOSTICS): qos.DIAGNOSTICS_QOS}
    assert subs == {**{rooted(topics.controller_cmd_topic(n)): qos.LOOP_QOS
                       for n in MUX_SPEC["controllers"].default},
                    rooted(topics.JOINT_STATES): qos.LOOP_QOS}
    check_docstring(node, pubs, subs)


def test_disturbance(built) -> None:
    from tsla_tools.nodes.disturbance_node import DisturbanceNode

    node = built(DisturbanceNode)
    assert node.get_name() == topics.DISTURBANCE_NODE
    pubs, subs = endpoints(node)
    assert pubs == {rooted(topics.DISTURBANCE): qos.DISTURBANCE_QOS,
                    rooted(topics.DIAGNOSTICS): qos.DIAGNOSTICS_QOS}
    assert subs == {rooted(topics.JOINT_STATES): qos.LOOP_QOS}
    check_docstring(node, pubs, subs)


def test_recorder_and_replay(built, tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import state_to_joint_state
    from tsla_tools.bag import BagWriter
    from tsla_tools.nodes.recorder_node import Recorder
    from tsla_tools.nodes.replay_node import Replay

    rec = built(Recorder, output=str(tmp_path / "rec"), topics=["nothing_here"])
    assert rec.get_name() == topics.RECORDER_NODE
    assert endpoints(rec) == ({rooted(topics.DIAGNOSTICS): qos.DIAGNOSTICS_QOS}, {})
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        w.add_topic(rooted(topics.JOINT_STATES), topics.TYPE_JOINT_STATE, qos=qos.STATE_QOS)
        w.write(rooted(topics.JOINT_STATES),
                serialize_message(state_to_joint_state((0, 0, 3, 0), 1, 0)), 1, 1)
    play = built(Replay, bag=str(bag), clock=True)
    assert play.get_name() == topics.REPLAY_NODE
    pubs, subs = endpoints(play)
    assert subs == {} and pubs[topics.CLOCK] == qos.CLOCK_QOS
    # the recorded offer: RELIABLE, VOLATILE, KEEP_LAST with the recorded depth (1000)
    assert pubs[rooted(topics.JOINT_STATES)] == qos.STATE_QOS
