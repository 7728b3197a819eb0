"""Errors of the plant package. Each names the offending value and what to do."""

from __future__ import annotations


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
