"""The JSON form of a controller configuration that embeds the plant (no ROS): the
pendulum parameters and the actuator as their own dicts, Q as a list; shared by the MPC
and NMPC configurations."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, fields
from typing import Any

from tsla_controllers.errors import GainError
from tsla_msgs_py.formats import JsonObject
from tsla_plant.actuator import ActuatorParams
from tsla_plant.params import PendulumParams


def config_to_dict(config: Any) -> JsonObject:
    """A dataclass configuration with ``params``, ``actuator`` and ``Q`` as plain JSON."""
    data = asdict(config)
    data["params"] = config.params.to_dict()
    data["actuator"] = config.actuator.to_dict()
    data["Q"] = list(config.Q)
    return data


def config_values(cls: type, data: Mapping[str, Any], what: str) -> dict[str, Any]:
    """The constructor arguments of ``cls`` from :func:`config_to_dict`'s form: unknown keys
    refused (naming them), ``params`` and ``actuator`` rebuilt."""
    known = {f.name for f in fields(cls)}
    unknown = set(data) - known
    if unknown:
        raise GainError(what, sorted(unknown), f"keys among {sorted(known)}")
    values = dict(data)
    if "params" in values:
        values["params"] = PendulumParams.from_mapping(values["params"])
    if "actuator" in values:
        values["actuator"] = ActuatorParams.from_mapping(values["actuator"])
    return values
