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


class UnknownControllerError(ControllerError, ValueError):
    """A controller name is not in :mod:`tsla_controllers.registry`."""

    def __init__(self, name: object, known: tuple[str, ...], nearest: str | None) -> None:
        """``nearest``: the known name closest to ``name``, or None
        (:func:`tsla_controllers.registry.nearest`, the validation kit's match)."""
        self.name = name
        self.known = known
        hint = f" (did you mean {nearest!r}?)" if nearest else ""
        super().__init__(f"controller {name!r} is unknown{hint}; known: {', '.join(known)}")


class BatchControllerError(ControllerError, ValueError):
    """A controller cannot be batched; the message names it and what to do."""
