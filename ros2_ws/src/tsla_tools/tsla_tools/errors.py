"""Errors of the tools package. Each names the offending value or path and what to do."""

from __future__ import annotations

from tsla_msgs_py.errors import NodeConfigError, ValidationError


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


class SchemaError(ScenarioError, ValidationError):
    """A scenario has problems; ``problems`` lists ``(key path, message)`` in file order
    (the kit's one format, :class:`tsla_msgs_py.errors.ValidationError`)."""

    NOTE = "nothing was run"


class SweepSpecError(ScenarioError):
    """A sweep file is invalid; the message lists every problem with its key path."""


class SweepSchemaError(SweepSpecError, ValidationError):
    """A sweep file has problems; ``problems`` lists ``(key path, message)`` in file order."""

    NOTE = "nothing was run"


class TeacherSchemaError(ScenarioError, ValidationError):
    """A teacher scenario has problems; ``problems`` lists ``(key path, message)`` in file
    order."""

    NOTE = "nothing was run"


class ParamsFileError(UsageError, ValidationError):
    """A ROS parameter file has problems; ``problems`` lists ``(section.name, message)`` in
    file order."""

    NOTE = "nothing was run"


class YamlError(ToolError, ValueError):
    """A YAML file is unreadable, malformed or beyond the limits; the message names it."""


class RecordError(ToolError, ValueError):
    """A record read from JSON is malformed; the message names the source and key path."""


class OutputDirError(ToolError, OSError):
    """An output directory the command must not write into (the message says why)."""


class MetricsError(ToolError, ValueError):
    """The input arrays are inconsistent; the message names the array and its shape."""


class StudyError(ToolError, ValueError):
    """A study definition is invalid; the message names the field and its value."""


class TrainDataError(ToolError, ValueError):
    """Training data cannot be read, paired, or are too few."""


class ExcitationError(TrainDataError):
    """The training data cannot determine the model's consequents (``--force`` overrides)."""


class ReportError(ToolError, ValueError):
    """The results directory or the metrics are unusable (the message says why)."""


class StudentError(ToolError, ValueError):
    """A student model is missing, unreadable or trained for another setup."""


class GraphError(ToolError, RuntimeError):
    """The graph could not be started, or a node died."""


class ServiceError(ToolError, RuntimeError):
    """A node did not answer a control within the timeout."""


class DisturbError(ToolError):
    """The disturbance node is absent or refused the request."""


class ReplayConfigError(ToolError, NodeConfigError):
    """A replay parameter is invalid; the message says which and why."""
