"""The JSON form of a controller configuration that embeds the plant (no ROS): the
pendulum parameters and the actuator as their own dicts, Q as a list; shared by the MPC
and NMPC configurations."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, fields
from typing import TYPE_CHECKING, Any, Protocol

from tsla_controllers.errors import GainError
from tsla_msgs_py.formats import JsonObject
from tsla_plant.actuator import ActuatorParams
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    class PlantConfig(DataclassInstance, Protocol):
        """A dataclass configuration that embeds the plant (``MpcConfig``, ``NmpcConfig``)."""

        @property
        def params(self) -> PendulumParams: ...

        @property
        def actuator(self) -> ActuatorParams: ...

        @property
        def Q(self) -> Sequence[float]: ...


def config_to_dict(config: PlantConfig) -> JsonObject:
    """A dataclass configuration with ``params``, ``actuator`` and ``Q`` as plain JSON."""
    data = asdict(config)
    data["params"] = config.params.to_dict()
    data["actuator"] = config.actuator.to_dict()
    data["Q"] = list(config.Q)
    return data


def config_values(cls: type, data: Mapping[str, object], what: str) -> dict[str, Any]:
    """The constructor arguments of ``cls`` from :func:`config_to_dict`'s form: unknown keys
    refused (naming them), ``params`` and ``actuator`` rebuilt. The other values are as
    ``data`` gives them, for ``cls`` to check: its keyword arguments, of the types it names."""
    known = {f.name for f in fields(cls)}
    unknown = set(data) - known
    if unknown:
        raise GainError(what, sorted(unknown), f"keys among {sorted(known)}")
    values = dict(data)
    for key, record in (("params", PendulumParams), ("actuator", ActuatorParams)):
        if key in data:
            given = data[key]
            if not isinstance(given, Mapping):
                raise GainError(f"{what} {key}", given, "a mapping of its fields")
            values[key] = record.from_mapping(given)
    return values
