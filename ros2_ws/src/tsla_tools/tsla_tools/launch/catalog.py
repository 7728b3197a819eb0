"""The nodes the launcher can start: their modules, their parameter specs, and how a
parameter value is written on their command line (``-p name:=value``).

No ROS import: the parameter-file check (:mod:`tsla_tools.cli.params_file`) and the
``--set`` check (:mod:`tsla_tools.launch.overrides`) use it before anything starts.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

from tsla_controllers import registry

if TYPE_CHECKING:
    from tsla_msgs_py.paramspec import ParamSpec

NODE_MODULES: dict[str, list[str]] = {
    "plant": ["tsla_plant.plant_node"],
    "mux": ["tsla_controllers.nodes.mux_node"],
    "disturbance": ["tsla_tools.nodes.disturbance_node"],
    "recorder": ["tsla_tools.nodes.recorder_node"],
    "view": ["tsla_tools.nodes.view_node"],
    "foxglove": ["tsla_tools.nodes.foxglove_node"],
}
"""``python -m <module> [args]`` of every node the launcher can start besides the
controllers."""


class _Modules(Mapping[str, list[str]]):
    """:data:`NODE_MODULES` and every registered controller (the generic controller node with
    the law's name), read from the registry when looked up."""

    def __getitem__(self, name: str) -> list[str]:
        if name in NODE_MODULES:
            return NODE_MODULES[name]
        if registry.known(name):
            return [registry.GENERIC_MODULE, name]
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter([*NODE_MODULES, *registry.names()])

    def __len__(self) -> int:
        return len(NODE_MODULES) + len(registry.names())


MODULES: Mapping[str, list[str]] = _Modules()
"""``python -m <module> [args]`` of every node the launcher can start."""


def yaml_value(value: object) -> str:
    """A value as ``-p name:=value`` text (YAML flow syntax, floats kept as floats)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(yaml_value(v) for v in value) + "]"
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    return str(value)


def node_spec(name: str, profile: str | None = None) -> ParamSpec | None:
    """The parameter spec of the node ``name`` starts, or None.

    ``profile``: the plant's hardware profile (its defaults depend on it).
    """
    if name == "plant":
        from tsla_plant.node_spec import plant_spec

        return plant_spec(profile or "ideal")
    if name == "mux":
        from tsla_controllers.node_specs import MUX_SPEC

        return MUX_SPEC
    if registry.known(name):
        from tsla_controllers.nodes.controller_node import node_spec as controller_spec

        return controller_spec(registry.get(name))
    if name == "view":
        from tsla_tools.view.spec import VIEW_SPEC

        return VIEW_SPEC
    if name == "foxglove":
        from tsla_tools.view.foxglove import FOXGLOVE_SPEC

        return FOXGLOVE_SPEC
    from tsla_tools.nodes import specs

    return {s.node: s for s in specs.SPECS}.get(name)
