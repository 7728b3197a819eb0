"""Per-node parameter overrides of ``tsla up``: ``-p``-style ``--set NODE:NAME=VALUE``.

Each item is parsed and checked against the node's parameter spec
(:func:`tsla_tools.launch.catalog.node_spec`) before any node starts, so a misspelt
name or an invalid value is refused at once, in one line, instead of by the node's
process a moment later.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from tsla_msgs_py import validation
from tsla_msgs_py.formats import ParamValues
from tsla_tools.errors import UsageError
from tsla_tools.launch.catalog import MODULES, node_spec

if TYPE_CHECKING:
    from tsla_msgs_py.paramspec import ParamSpec

PARAMETER_LIST = "the README, section 'Node parameters'"
"""Where every parameter of every node is listed (``tsla`` has no command for it)."""


def unknown_name(spec: ParamSpec, name: str) -> str:
    """Why ``name`` is refused for ``spec``'s node: the nearest known name (the validation
    kit's hint) and where the full list is, instead of every name the node has."""
    return (f"{name!r} is not a parameter of {spec.node}"
            f"{validation.did_you_mean(name, spec.names)}; every parameter of "
            f"{spec.node}: see {PARAMETER_LIST}")


def parse_node_params(items: Sequence[str]) -> dict[str, ParamValues]:
    """``NODE:NAME=VALUE`` strings (``--set plant:initial_state=[0,0,3.0,0]``) -> dict.

    Every name and value is checked against the node's parameter spec now, before any
    node starts: an unknown name is refused with the nearest known one, a bad value with
    its range.

    Raises
    ------
    UsageError
        Naming the ``--set`` item and what is wrong.
    """
    from tsla_tools import yamlio
    from tsla_tools.yamlio import mixed_list, ros_value

    out: dict[str, ParamValues] = {}
    for item in items:
        node, sep, rest = item.partition(":")
        key, eq, value = rest.partition("=")
        if not sep or not eq or node not in MODULES or not key:
            raise UsageError(f"--set {item!r}: use NODE:NAME=VALUE with NODE one of "
                             f"{', '.join(MODULES)}")
        try:
            out.setdefault(node, {})[key] = ros_value(yamlio.loads(value, f"--set {item!r}"))
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    for node, params in out.items():
        spec = node_spec(node, params.get("hardware.profile"))
        if spec is None:
            continue
        for key, value in params.items():
            if key not in spec:
                if key == "use_sim_time":
                    continue
                raise UsageError(f"--set {node}:{key}=...: {unknown_name(spec, key)}")
            try:
                spec[key].convert(value)
            except ValueError as exc:
                raise UsageError(f"--set {node}:{key}={value!r}: {exc}") from None
            if mixed_list(value):  # [0, 0, 3.0, 0]: ROS's parser refuses a list of two types
                params[key] = [float(v) for v in value]
    return out


def merge(a: Mapping[str, ParamValues], b: Mapping[str, ParamValues]
          ) -> dict[str, ParamValues]:
    """Per-node parameters of ``a`` updated with those of ``b`` (``b`` wins)."""
    out = {k: dict(v) for k, v in a.items()}
    for k, v in b.items():
        out.setdefault(k, {}).update(v)
    return out
