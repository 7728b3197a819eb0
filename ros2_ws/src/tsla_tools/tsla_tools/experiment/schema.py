"""The scenario's checks: the validation kit (:mod:`tsla_msgs_py.validation`) with the
scenario's error, and the names that become path components.

Each checker takes the value, its key path (``tests.impulse.width``) and a
:class:`Problems` collector; it returns the checked value, or None after recording what
is wrong, so that one pass reports every problem of a file at once
(:meth:`Problems.raise_if_any` raises one :class:`SchemaError` listing them, in the kit's
one format). Types are checked, not coerced (see the kit).
"""

from __future__ import annotations

import re

from tsla_msgs_py import validation
from tsla_msgs_py.validation import (
    boolean,
    brief,
    integer,
    join,
    mapping,
    nearest,
    number,
    number_list,
    string,
    tname,
)
from tsla_tools.errors import SchemaError

__all__ = ["MAX_NAME", "SAFE_NAME", "Problems", "boolean", "brief", "integer", "join",
           "mapping", "nearest", "number", "number_list", "safe_name", "string", "tname"]

SAFE_NAME = re.compile(r"[A-Za-z0-9_.-]+")
"""Names that become path components (stage and test names)."""


class Problems(validation.Problems):
    """The kit's collector, raising the scenario's :class:`SchemaError`."""

    ERROR = SchemaError


MAX_NAME = 100
"""Longest name that becomes a path component [characters]: with the suffixes the tools add
(``_<controller>_<profile>.gif``) it stays well under a file system's 255 bytes."""


def safe_name(v: object, path: str, p: validation.Problems) -> str | None:
    """A name that becomes a path component: ``[A-Za-z0-9_.-]+``, no ``..``, not only dots,
    at most :data:`MAX_NAME` characters."""
    s = string(v, path, p)
    if s is None:
        return None
    if len(s) > MAX_NAME:
        p.add(path, f"{brief(s)} is {len(s)} characters long: a folder name of at most "
              f"{MAX_NAME} keeps every file the experiment writes under it within the file "
              "system's limit; shorten it")
        return None
    if not SAFE_NAME.fullmatch(s) or ".." in s or set(s) == {"."}:
        p.add(path, f"{brief(s)} cannot name a folder: use letters, digits, '_', '-' and '.' "
              "(no '/', no '..'), so that it stays inside --out")
        return None
    return s
