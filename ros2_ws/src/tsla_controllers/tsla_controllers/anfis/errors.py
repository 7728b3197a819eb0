"""Errors of the ANFIS package. Each message names the offending value or path and what to do."""

from __future__ import annotations

from tsla_controllers.errors import ControllerError


class AnfisError(ControllerError, ValueError):
    """Base class: an ANFIS model, its data or a training option is invalid."""


class TrainingDataError(AnfisError):
    """Training or checking data have the wrong shape, are too few, or are not finite."""


class ModelFormatError(AnfisError):
    """A model file (JSON or MATLAB ``.fis``) is malformed, truncated, mistyped or too big.

    The message says which file, where in it (a JSON path such as ``inputs[2].mfs[0].params``
    or a ``.fis`` line number), what was expected, and what was found.
    """


class ModelFileError(ControllerError, OSError):
    """A model file cannot be read or written (missing, permissions, not a regular file)."""
