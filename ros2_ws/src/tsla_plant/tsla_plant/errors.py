"""Errors of the plant package. Each names the offending value and what to do."""

from __future__ import annotations

from collections.abc import Sequence

from tsla_msgs_py.errors import ValidationError


class PlantError(Exception):
    """Base class of every error raised by :mod:`tsla_plant`."""


class ParameterError(PlantError, ValueError):
    """A physical or numerical parameter is out of its valid range."""

    def __init__(self, name: str, value: object, requirement: str) -> None:
        self.name = name
        self.value = value
        self.requirement = requirement
        super().__init__(f"parameter {name}={value!r} is invalid: it must be {requirement}")


class DisturbanceError(PlantError, ValueError):
    """A disturbance definition is invalid; the message names the field and its value."""


class PlantConfigError(ParameterError, ValidationError):
    """A set of flat plant parameters has problems (:meth:`PlantConfig.from_flat`); the
    message names the source and every problem, ``problems`` lists ``(name, message)``.
    ``name`` and ``requirement`` are the first problem's (``value`` is None)."""

    def __init__(self, source: str, problems: Sequence[tuple[str, str]]) -> None:
        first = problems[0] if problems else ("", "")
        self.name, self.value, self.requirement = first[0], None, first[1]
        ValidationError.__init__(self, source, problems)
