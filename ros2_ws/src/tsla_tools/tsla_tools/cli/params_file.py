"""ROS 2 parameter files (``--params-file`` YAML) read and checked before any node starts.

A file holds one section per node (``plant:``, ``/plant:``, ``/**/plant:``) or for every
node (``/**:``, or any name with a ``*``), each with a ``ros__parameters`` mapping (nested
mappings are flattened to dotted names: ``model: {pole_mass: 0.2}`` is
``model.pole_mass``). The file is read with the bounded reader
(:mod:`tsla_tools.yamlio`), and checked against the nodes' parameter specs: a section
must name a TS-LA node, a name must be a parameter of its node (of at least one node in a
wildcard section) and a value must be valid for it, typed as the node would type it. Every
problem is reported at once (the validation kit, :mod:`tsla_msgs_py.validation`) in one
:class:`~tsla_tools.errors.ParamsFileError` (a :class:`~tsla_tools.errors.UsageError`)
naming the file, then each problem's key path (``plant.ros__parameters.rate_hx``) and what
to do (the nearest known name for a misspelt one). The graph's nodes run in the root
namespace, so a section for another (``/ns/plant:``), which they would ignore, is refused,
naming the namespace.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from tsla_msgs_py.formats import ParamValues, YamlMapping
from tsla_msgs_py.validation import Problems, join, nearest
from tsla_tools.errors import ParamsFileError, UsageError, YamlError
from tsla_tools.yamlio import mixed_list, ros_value

if TYPE_CHECKING:
    from tsla_msgs_py.paramspec import ParamSpec

ROS_PARAMETERS = "ros__parameters"
COMMON = ("use_sim_time",)
"""Parameters every rclpy node declares."""


def _flatten(tree: YamlMapping, p: Problems, where: str, prefix: str = "") -> ParamValues:
    """Nested mappings as dotted names; a name given twice (``model: {pole_mass: ..}``
    beside ``model.pole_mass: ..``) is refused, as ROS would keep one of them silently."""
    flat: ParamValues = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        inner = (_flatten(value, p, where, name + ".") if isinstance(value, dict)
                 else {name: ros_value(value)})
        for n, v in inner.items():
            if n in flat:
                p.add(join(where, n), "is given twice (nested and dotted, e.g. "
                      "'model: {pole_mass: ..}' beside 'model.pole_mass: ..'); keep one")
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
    problems = Problems(ParamsFileError)
    source = f"parameter file {p}"
    shape = f"'<node or /**>: {{{ROS_PARAMETERS}: {{name: value}}}}' sections"
    if not isinstance(data, dict):
        problems.add("", f"expected {shape}, got {type(data).__name__}")
        problems.raise_if_any(source)
        raise AssertionError("unreachable")
    out: dict[str, ParamValues] = {}
    for section, body in data.items():
        if not isinstance(body, dict) or ROS_PARAMETERS not in body:
            problems.add(str(section), f"this section lacks {ROS_PARAMETERS}; expected {shape}")
            continue
        where = join(str(section), ROS_PARAMETERS)
        params = body[ROS_PARAMETERS]
        for extra in (k for k in body if k != ROS_PARAMETERS):
            problems.add(join(str(section), str(extra)), f"is beside {ROS_PARAMETERS}; put "
                         f"parameters under {ROS_PARAMETERS}")
        if not isinstance(params, dict):
            problems.add(where, "must be a mapping of parameter names to values, got "
                         f"{type(params).__name__}")
            continue
        out[str(section)] = _flatten(params, problems, where)
        for key, value in out[str(section)].items():
            if mixed_list(value):
                problems.add(join(where, key), f"{key}={value!r} mixes integers and decimals, "
                             "which ROS's parser refuses (no node would start); write every "
                             "element with a decimal point, e.g. 0.0 for 0")
    problems.raise_if_any(source)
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
    problems = Problems(ParamsFileError)
    for section, params in sections.items():
        node = node_of(section)
        ns = namespace_of(section)
        where = join(section, ROS_PARAMETERS)
        if ns not in ROOT_NAMESPACES:
            what = f"node {node!r}" if node is not None else "its nodes"
            fix = f"'/{node}' (or '/**/{node}')" if node is not None else "'/**'"
            problems.add(section, f"this section is for {what} in the namespace {ns!r}, but "
                         "the graph's nodes run in the root namespace, so it would be ignored; "
                         f"write {fix}")
            continue
        if node is not None and node not in specs:
            problems.add(section, "this section names no TS-LA node; known: "
                         f"{', '.join(specs)}, or /** for every node", hint=nearest(node, specs))
            continue
        targets = [specs[node]] if node is not None else list(specs.values())
        for key, value in params.items():
            if key in COMMON:
                continue
            owners = [s for s in targets if key in s]
            if not owners:
                names = (specs[node].names if node is not None else
                         sorted({n for s in specs.values() for n in s.names}))
                owner = f"of {node}" if node is not None else "of any TS-LA node"
                problems.add(join(where, key), f"{key!r} is not a parameter {owner}; fix the "
                             "name (the README lists every node's parameters)",
                             hint=nearest(key, names))
            for spec in owners:
                try:
                    spec[key].convert(value)
                except ValueError as exc:
                    problems.add(join(where, key), str(exc))
                    break
    problems.raise_if_any(f"parameter file {path}")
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
