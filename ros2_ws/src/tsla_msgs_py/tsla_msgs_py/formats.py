"""Named types for the outside formats that reach the workspace as plain mappings.

A value read from or written to a file or a ROS interface has no Python type of its own
until it is checked: a JSON object, a YAML mapping, or a node's parameter values. Each of
these boundaries has one alias here, so that a signature says which format it handles;
everything else in the workspace has its own, precise type (a dataclass, a
``TypedDict``, ``dict[str, Publisher]``, ...). No ROS import.

Notes
-----
The three aliases are one type underneath (``str`` keys, ``Any`` values): the values
are whatever the format holds (numbers, strings, bools, lists, nested mappings),
checked where they come in: by a record's ``from_dict`` for JSON, by the scenario,
sweep and parameter-file readers for YAML, by
:class:`tsla_msgs_py.paramspec.ParamSpec` for parameters.
"""

from __future__ import annotations

from typing import Any, TypeAlias

__all__ = ["JsonObject", "ParamValues", "YamlMapping"]

# Boundary: JSON files and reports. An object as ``json.load`` gives it, or as a record's
# ``to_dict`` returns it for ``json.dump`` (``from_dict`` takes it back).
JsonObject: TypeAlias = dict[str, Any]

# Boundary: YAML files (scenarios, sweep specs, parameter files, a bag's metadata.yaml).
# A mapping as ``yaml.safe_load`` (:mod:`tsla_tools.yamlio`) gives it or ``yaml.dump``
# writes it.
YamlMapping: TypeAlias = dict[str, Any]

# Boundary: ROS parameters. Flat parameter name (``model.pole_mass``) -> value, the
# values rclpy's ``Parameter`` carries (bool, int, float, str, or a sequence of one of
# them; a validated array is a tuple). Also such values split by prefix on their way
# into a record (``model.*`` -> ``PendulumParams`` keyword arguments).
ParamValues: TypeAlias = dict[str, Any]
