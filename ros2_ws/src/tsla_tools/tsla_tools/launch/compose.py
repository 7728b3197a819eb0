"""Several nodes of a graph in one process, under one executor (``tsla up --compose``).

Each node of the loop (plant, controllers, mux, disturbance) in its own process costs
the machine a process wake-up, a DDS take and a deserialisation per message and node;
at 1 kHz on two cores, six such processes need more CPU than there is. Composed, they
share one DDS participant and one rclpy ``EventsExecutor`` (C++ event queue; the Python
executors are a trap here, their wait set is rebuilt per callback over every entity of
every node: ``benchmarks/raw_composed.py``). The nodes are the same classes, built with
the same parameters; only the process boundary goes. The recorder and the view stay in
processes of their own (the recorder needs message info, which the ``EventsExecutor``
does not give, and must not slow the loop). So does a realtime plant
(:meth:`tsla_tools.launch.graph.Graph.composed`): its deadline thread would wait for the
GIL of the executor thread that runs every other node (measured at 1 kHz: 85 % of the
rate and 14 % deadline misses composed with it, 99 % and under 1 % apart).

Run as ``python -m tsla_tools.launch.compose PLAN.json``: the plan
(:class:`ComposePlan`) lists the nodes in start order with their ``-p`` parameters.
SIGINT/SIGTERM stop the executor, then every node is closed and destroyed (the plant
first: the reverse of the start order).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Unpack

from tsla_msgs_py.formats import JsonObject, ParamValues
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import UsageError

if TYPE_CHECKING:
    from rclpy.node import Node

    from tsla_msgs_py.node import NodeOptions

COMPOSABLE = ("plant", "mux", "disturbance")
"""Nodes besides the controllers that can run composed (not the recorder, not the view)."""


@dataclass(frozen=True)
class ComposedNode:
    """One node of a composed process: its name and its start-up parameters."""

    name: str
    params: ParamValues = field(default_factory=dict)

    def to_dict(self) -> JsonObject:
        return {"name": self.name, "params": dict(self.params)}

    @classmethod
    def from_dict(cls, d: object, where: str = "node", source: str = "compose plan"
                  ) -> ComposedNode:
        f = Fields(d, where, source)
        return cls(name=f.str_("name"), params=dict(f.obj("params", {}).data))


@dataclass(frozen=True)
class ComposePlan:
    """What one composed process runs: its nodes in start order, and an optional ROS 2
    parameter file given to every node (as ``--params-file`` would be)."""

    nodes: tuple[ComposedNode, ...]
    params_file: str | None = None

    def to_dict(self) -> JsonObject:
        return {"nodes": [n.to_dict() for n in self.nodes], "params_file": self.params_file}

    @classmethod
    def from_dict(cls, d: object, source: str = "compose plan") -> ComposePlan:
        f = Fields(d, source=source)
        return cls(nodes=tuple(ComposedNode.from_dict(n.data, n.where, source)
                               for n in f.objs("nodes")),
                   params_file=f.opt_str("params_file"))

    def write(self, path: Path) -> Path:
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def read(cls, path: Path) -> ComposePlan:
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise UsageError(f"compose plan {path} is not readable: {exc}") from None


def composable(name: str) -> bool:
    """Whether node ``name`` can run in a composed process."""
    from tsla_controllers import registry

    return name in COMPOSABLE or registry.known(name)


class NodeClass(Protocol):
    """A node class: built with rclpy's keyword arguments."""

    def __call__(self, **kwargs: Unpack[NodeOptions]) -> Node: ...


def node_class(name: str) -> NodeClass:
    """The node class of ``name`` (imported on demand, like ``python -m`` would)."""
    from tsla_controllers import registry

    if name == "plant":
        from tsla_plant.plant_node import PlantNode

        return PlantNode
    if name == "mux":
        from tsla_controllers.nodes.mux_node import MuxNode

        return MuxNode
    if name == "disturbance":
        from tsla_tools.nodes.disturbance_node import DisturbanceNode

        return DisturbanceNode
    if registry.known(name):
        from tsla_controllers.nodes import controller_node

        return controller_node.node_class(registry.get(name))
    raise UsageError(f"node {name!r} cannot run composed: composable are "
                     f"{', '.join([*COMPOSABLE, *registry.names()])}")


def factories(plan: ComposePlan) -> list[Callable[[], Node]]:
    """One builder per node of ``plan`` (called after ``rclpy.init``)."""
    from tsla_msgs_py.node import overrides

    cli = ["--ros-args", "--params-file", plan.params_file] if plan.params_file else None

    def builder(node: ComposedNode) -> Callable[[], Node]:
        cls = node_class(node.name)
        return lambda: cls(parameter_overrides=overrides(node.params), cli_args=cli)

    return [builder(n) for n in plan.nodes]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tsla_tools.launch.compose PLAN.json``; exit code."""
    from tsla_msgs_py.runtime import run_nodes, spin_all

    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) != 1:
        print("usage: python -m tsla_tools.launch.compose PLAN.json", file=sys.stderr)
        return 2
    try:
        plan = ComposePlan.read(Path(argv[0]))
        builders = factories(plan)
    except UsageError as exc:
        print(f"[FATAL] refusing to start: {exc}", file=sys.stderr, flush=True)
        return 2
    return run_nodes(builders, spin_all, args=[])


if __name__ == "__main__":
    raise SystemExit(main())
