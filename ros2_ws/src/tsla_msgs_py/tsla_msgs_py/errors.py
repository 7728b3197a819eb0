"""Errors of the interface package (no ROS import). Each names the value and what to do."""

from __future__ import annotations


class ParamError(ValueError):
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


class NodeConfigError(ValueError):
    """A node cannot start with its configuration; ``run_node`` prints it as one line and
    exits with code 2. The message names the parameter and value."""


class CdrError(ValueError):
    """Bytes are not the CDR of the message they should be (:mod:`tsla_msgs_py.cdr`): the
    message says where, in bytes, they stop making sense."""


class CdrUnsupportedError(CdrError):
    """CDR in an encapsulation :mod:`tsla_msgs_py.cdr` does not read (XCDR2): hand the
    bytes to rclpy's ``deserialize_message`` instead."""
