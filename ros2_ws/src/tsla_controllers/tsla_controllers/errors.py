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

    def __init__(self, name: object, known: tuple[str, ...], nearest: str | None = None
                 ) -> None:
        self.name = name
        self.known = known
        if nearest is None:  # an errors module imports no kit: the kit's match, repeated
            import difflib

            close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
            nearest = close[0] if close else None
        hint = f" (did you mean {nearest!r}?)" if nearest else ""
        super().__init__(f"controller {name!r} is unknown{hint}; known: {', '.join(known)}")


class BatchControllerError(ControllerError, ValueError):
    """A controller cannot be batched; the message names it and what to do."""
