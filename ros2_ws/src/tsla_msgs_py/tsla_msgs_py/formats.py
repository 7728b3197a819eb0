"""Named types for the outside formats that reach the workspace as plain mappings.

A value read from or written to a file or a ROS interface has no Python type of its own
until it is checked: a JSON object, a YAML mapping, or a node's parameter values. Each of
these boundaries has its alias here, so that a signature says which format it handles;
everything else in the workspace has its own, precise type (a dataclass, a
``TypedDict``, ``dict[str, Publisher]``, ...). No ROS import.

Notes
-----
A JSON object is typed as what JSON can hold (:data:`JsonValue`: numbers, strings,
bools, null, lists and objects of them), so a reader narrows each value before it uses
it (a record's ``from_dict`` reads it with :class:`tsla_tools.analysis.strict_json.Fields`).
The YAML and parameter aliases are ``str`` keys and ``Any`` values: the values are
whatever the format holds, checked where they come in: by the scenario, sweep and
parameter-file readers for YAML, by :class:`tsla_msgs_py.paramspec.ParamSpec` for
parameters.
"""

from __future__ import annotations

from typing import Any, TypeAlias

__all__ = ["JsonObject", "JsonValue", "ParamValues", "YamlMapping"]

# Boundary: JSON files and reports. A value of a decoded (or to-be-encoded) JSON document,
# and an object as ``json.load`` gives it or as a record's ``to_dict`` returns it for
# ``json.dump`` (``from_dict`` takes it back, reading it with
# :class:`tsla_tools.analysis.strict_json.Fields`).
JsonValue: TypeAlias = (
    "bool | int | float | str | list[JsonValue] | dict[str, JsonValue] | None"
)
JsonObject: TypeAlias = "dict[str, JsonValue]"

# Boundary: YAML files (scenarios, sweep specs, parameter files, a bag's metadata.yaml).
# A mapping as ``yaml.safe_load`` (:mod:`tsla_tools.yamlio`) gives it or ``yaml.dump``
# writes it.
YamlMapping: TypeAlias = dict[str, Any]

# Boundary: ROS parameters. Flat parameter name (``model.pole_mass``) -> value, the
# values rclpy's ``Parameter`` carries (bool, int, float, str, or a sequence of one of
# them; a validated array is a tuple). Also such values split by prefix on their way
# into a record (``model.*`` -> ``PendulumParams`` keyword arguments).
ParamValues: TypeAlias = dict[str, Any]
