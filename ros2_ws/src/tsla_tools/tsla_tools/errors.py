"""Errors of the tools package. Each names the offending value or path and what to do."""

from __future__ import annotations


class ToolError(Exception):
    """Base class of the errors the ``tsla`` commands report (exit code 2, no traceback)."""


class UsageError(ToolError, ValueError):
    """A command-line value is invalid."""


class BagError(ToolError, OSError):
    """A bag directory or file cannot be written or read."""


class UndecodableMessageError(ToolError, ValueError):
    """A recorded message does not deserialize as its channel's type (a cut message, or a
    second channel of the topic with another type). Readers skip it and count it."""


class ScenarioError(ToolError, ValueError):
    """A scenario file is malformed."""


class DomainBusyError(ToolError, RuntimeError):
    """Another graph runs on this ROS domain."""


class SweepRunError(ToolError, RuntimeError):
    """A sweep cannot run as asked (output directory, resume, size, scheduler); the message
    says why."""


class SweepTooLargeError(SweepRunError):
    """The sweep exceeds its ``confirm_above`` size and was not confirmed (``--yes``)."""
