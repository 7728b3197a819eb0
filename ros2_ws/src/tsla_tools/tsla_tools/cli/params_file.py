"""ROS 2 parameter files (``--params-file`` YAML) read and checked before any node starts.

A file holds one section per node (``plant:``, ``/plant:``, ``/**/plant:``) or for every
node (``/**:``, or any name with a ``*``), each with a ``ros__parameters`` mapping (nested
mappings are flattened to dotted names: ``model: {pole_mass: 0.2}`` is
``model.pole_mass``). The file is read with the bounded reader
(:mod:`tsla_tools.yamlio`), and checked against the nodes' parameter specs: a section
must name a TS-LA node, a name must be a parameter of its node (of at least one node in a
wildcard section) and a value must be valid for it, typed as the node would type it. The
first problem is a :class:`~tsla_tools.errors.UsageError` naming the file, the section,
the parameter and what to do (the nearest known name for a misspelt one). The graph's nodes
run in the root namespace, so a section for another (``/ns/plant:``), which they would
ignore, is refused, naming the namespace.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import TYPE_CHECKING

from tsla_msgs_py.formats import ParamValues, YamlMapping
from tsla_tools.errors import UsageError, YamlError
from tsla_tools.yamlio import mixed_list, ros_value

if TYPE_CHECKING:
    from tsla_msgs_py.paramspec import ParamSpec

ROS_PARAMETERS = "ros__parameters"
COMMON = ("use_sim_time",)
"""Parameters every rclpy node declares."""


def _flatten(tree: YamlMapping, prefix: str = "", where: str = "") -> ParamValues:
    """Nested mappings as dotted names; a name given twice (``model: {pole_mass: ..}``
    beside ``model.pole_mass: ..``) is refused, as ROS would keep one of them silently."""
    flat: ParamValues = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        inner = (_flatten(value, name + ".", where) if isinstance(value, dict)
                 else {name: ros_value(value)})
        for n, v in inner.items():
            if n in flat:
                raise UsageError(f"{where}{n} is given twice (nested and dotted, e.g. "
                                 f"'model: {{pole_mass: ..}}' beside 'model.pole_mass: ..'); "
                                 "keep one")
            flat[n] = v
    return flat


def _specs(profile: str | None) -> dict[str, ParamSpec]:
    """Node name -> ParamSpec of every node the launcher knows."""
    from tsla_tools.launch.catalog import MODULES, node_spec

    out = {}
    for name in (*MODULES, "replay"):
        spec = node_spec(name, profile)
        if spec is not None:
            out[name] = spec
    return out


def node_of(section: str) -> str | None:
    """The node a section is for (``/ns/plant`` -> ``plant``), None for a wildcard."""
    if "*" in section:
        return None
    return section.rstrip("/").rsplit("/", 1)[-1]


ROOT_NAMESPACES = ("", "/", "**", "/**")
"""Where a section may place its node: the graph's nodes run in the root namespace."""


def namespace_of(section: str) -> str:
    """The namespace part of a section (``/ns/plant`` -> ``/ns``; ``plant``, ``/plant``
    -> ``""``; ``/**`` -> ``""``; ``/**/plant`` -> ``/**``)."""
    name = section.rstrip("/")
    if name in ("**", "/**"):
        return ""
    return name.rsplit("/", 1)[0] if "/" in name else ""


def read_params_file(path: str | Path) -> dict[str, ParamValues]:
    """Section -> flat parameters, shape-checked (not yet against the specs).

    Raises
    ------
    UsageError
        The file is missing, not YAML, beyond the reader's limits, or not shaped like a
        ROS 2 parameter file.
    """
    from tsla_tools import yamlio

    p = Path(path)
    try:
        data = yamlio.load(p, "parameter file")
    except YamlError as exc:
        raise UsageError(str(exc)) from None
    shape = f"'<node or /**>: {{{ROS_PARAMETERS}: {{name: value}}}}' sections"
    if not isinstance(data, dict):
        raise UsageError(f"parameter file {p}: expected {shape}, got "
                         f"{type(data).__name__}")
    out: dict[str, ParamValues] = {}
    for section, body in data.items():
        if not isinstance(body, dict) or ROS_PARAMETERS not in body:
            raise UsageError(f"parameter file {p}: section {section!r} lacks "
                             f"{ROS_PARAMETERS}; expected {shape}")
        params = body[ROS_PARAMETERS]
        if not isinstance(params, dict):
            raise UsageError(f"parameter file {p}: {section}.{ROS_PARAMETERS} must be a "
                             f"mapping of parameter names to values, got "
                             f"{type(params).__name__}")
        extra = [k for k in body if k != ROS_PARAMETERS]
        if extra:
            raise UsageError(f"parameter file {p}: section {section!r} has {extra[0]!r} "
                             f"beside {ROS_PARAMETERS}; put parameters under "
                             f"{ROS_PARAMETERS}")
        out[str(section)] = _flatten(params, where=f"parameter file {p}: {section}: ")
        for key, value in out[str(section)].items():
            if mixed_list(value):
                raise UsageError(f"parameter file {p}: {section}: {key}={value!r} mixes "
                                 "integers and decimals, which ROS's parser refuses (no node "
                                 "would start); write every element with a decimal point, "
                                 "e.g. 0.0 for 0")
    return out


def check_params_file(path: str | Path, aliases: dict[str, str] | None = None
                      ) -> dict[str, ParamValues]:
    """Read ``path`` (:func:`read_params_file`) and check it against the node specs.

    ``aliases`` maps node names given with ``-r __node:=`` to the node they run
    (``{"view2": "view"}``).

    Raises
    ------
    UsageError
        Naming the file, the section and the parameter (module docstring).
    """
    sections = read_params_file(path)
    profile = None
    for section, params in sections.items():
        if node_of(section) in (None, "plant") and isinstance(
                params.get("hardware.profile"), str):
            profile = params["hardware.profile"]
    try:
        specs = _specs(profile)
    except ValueError as exc:
        raise UsageError(f"parameter file {path}: {exc}") from None
    for alias, runs in (aliases or {}).items():
        specs[alias] = specs[runs]
    for section, params in sections.items():
        node = node_of(section)
        ns = namespace_of(section)
        if ns not in ROOT_NAMESPACES:
            what = f"node {node!r}" if node is not None else "its nodes"
            fix = f"'/{node}' (or '/**/{node}')" if node is not None else "'/**'"
            raise UsageError(f"parameter file {path}: section {section!r} is for {what} in "
                             f"the namespace {ns!r}, but the graph's nodes run in the root "
                             f"namespace, so it would be ignored; write {fix}")
        if node is not None and node not in specs:
            close = difflib.get_close_matches(node, list(specs), n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise UsageError(f"parameter file {path}: section {section!r} names no TS-LA "
                             f"node; {hint}known: {', '.join(specs)}, or /** for every node")
        targets = [specs[node]] if node is not None else list(specs.values())
        for key, value in params.items():
            if key in COMMON:
                continue
            owners = [s for s in targets if key in s]
            if not owners:
                if node is not None:
                    problem = str(specs[node].unknown_error(key)).split("; known:")[0]
                else:
                    names = sorted({n for s in specs.values() for n in s.names})
                    close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
                    problem = (f"{key!r} is not a parameter of any TS-LA node"
                               + (f" (did you mean {close[0]!r}?)" if close else ""))
                raise UsageError(f"parameter file {path}: {section}: {problem}; fix the "
                                 "name (the README lists every node's parameters)")
            for spec in owners:
                try:
                    spec[key].convert(value)
                except ValueError as exc:
                    raise UsageError(f"parameter file {path}: {section}: {exc}") from None
    return sections


def params_for(sections: dict[str, ParamValues], node: str) -> ParamValues:
    """The flat parameters a node gets: wildcard sections, then its own."""
    out: ParamValues = {}
    for section, params in sections.items():
        if node_of(section) is None:
            out.update(params)
    for section, params in sections.items():
        if node_of(section) == node:
            out.update(params)
    return out
