"""Errors of the controllers package; each names the offending value and what to do."""

from __future__ import annotations


class ControllerError(Exception):
    """Base class of every error raised by :mod:`tsla_controllers`."""


class GainError(ControllerError, ValueError):
    """A gain, weight or limit is invalid."""

    def __init__(self, name: str, value: object, requirement: str) -> None:
        self.name = name
        self.value = value
        super().__init__(f"{name}={value!r} is invalid: it must be {requirement}")
