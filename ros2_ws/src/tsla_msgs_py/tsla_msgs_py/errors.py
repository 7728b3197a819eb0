"""Errors of the interface package (no ROS import). Each names the value and what to do."""

from __future__ import annotations

from collections.abc import Sequence


class MsgsError(Exception):
    """Base class of every error raised by :mod:`tsla_msgs_py`; each also subclasses the
    builtin its callers catch (``ValueError``, ``OSError``, ``LookupError``, ``RuntimeError``)."""


class ParamError(MsgsError, ValueError):
    """A node parameter's value is invalid (wrong type, out of range, not a choice).

    The message names the parameter, the value, the requirement and what to do.

    Attributes
    ----------
    name : str
        The parameter.
    value : object
        The refused value.
    """

    def __init__(self, message: str, name: str = "", value: object = None) -> None:
        super().__init__(message)
        self.name = name
        self.value = value


class NodeConfigError(MsgsError, ValueError):
    """A node cannot start with its configuration; ``run_node`` prints it as one line and
    exits with code 2. The message names the parameter and value."""


class CdrError(MsgsError, ValueError):
    """Bytes are not the CDR of the message they should be (:mod:`tsla_msgs_py.cdr`): the
    message says where, in bytes, they stop making sense."""


class CdrUnsupportedError(CdrError):
    """CDR in an encapsulation :mod:`tsla_msgs_py.cdr` does not read (XCDR2): hand the
    bytes to rclpy's ``deserialize_message`` instead."""


class MessageError(MsgsError, ValueError):
    """A message does not follow the graph's conventions."""


class MessageDefinitionError(MsgsError, LookupError, OSError):
    """A message type or its ``.msg`` definition cannot be found."""


class UnknownTypeError(MessageDefinitionError):
    """A message type cannot be resolved (no ``.msg`` file or no Python module)."""


class StaleReadmeError(MsgsError, ValueError):
    """The README's parameter section differs from the specs."""


class ParameterServiceError(MsgsError, RuntimeError):
    """The target node's parameter service did not answer."""


class ValidationError(MsgsError, ValueError):
    """A document (a file's decoded YAML, a set of parameters) has problems.

    The one error of :mod:`tsla_msgs_py.validation`, in one format everywhere: a first line
    naming the document and how many problems it has, then one line per problem,
    ``  key.path[0]: message (did you mean 'x'?)``, in document order. Each package raises
    it as a subclass of its own error class too (``class SchemaError(ScenarioError,
    ValidationError)``), so the ``except`` clauses of either kind catch it.

    Attributes
    ----------
    source : str
        The document (a file's path, ``sweep file x.yaml``, ``plant parameters``).
    problems : list of (str, str)
        ``(key path, message)`` in document order; the message ends with the hint, if any.
    """

    NOTE = ""
    """What the first line adds after the count (``nothing was run``), or nothing."""

    def __init__(self, source: str, problems: Sequence[tuple[str, str]]) -> None:
        self.source = source
        self.problems = [(str(path), str(message)) for path, message in problems]
        super().__init__(self.format(source, self.problems, self.NOTE))

    @staticmethod
    def format(source: str, problems: Sequence[tuple[str, str]], note: str = "") -> str:
        """The error's text: ``source: N problems (note):`` then ``  path: message`` each."""
        n = len(problems)
        head = f"{source}: {n} problem{'' if n == 1 else 's'}" + (f" ({note})" if note else "")
        lines = [f"  {path}: {message}" if path else f"  {message}"
                 for path, message in problems]
        return "\n".join([head + ":", *lines])
