"""One validation kit for every reader of a user file (no ROS import).

A reader walks the decoded document (YAML, JSON, flat parameters) with the checkers below.
Each takes the value, its key path in the document (``tests[2].magnitude``,
``parameters.model.pole_mass.max``) and a :class:`Problems` collector; it returns the
checked value, or None after recording what is wrong, so that one pass finds every problem
of a document. :meth:`Problems.raise_if_any` then raises them all as one
:class:`~tsla_msgs_py.errors.ValidationError` (or the reader's subclass of it, which is
also its package's own error class), formatted the same way everywhere::

    scenario bad.yaml: 3 problems (nothing was run):
      tests.impuls: unknown key (did you mean 'impulse'?)
      training.epochs: 'ten' is not an integer; use an integer 1 <= value <= 10000
      tests.impulse.width: 90 is out of range; use 0 < value <= 60 [s]

Types are checked, not coerced: ``true`` is not a number, ``"30"`` is not a number,
``5.0`` is not an integer (unless a reader asks for ``whole_floats``); an int is accepted
where a float is expected. One exception, for PyYAML's YAML 1.1 resolver: an unquoted
``1e12`` arrives as the string ``"1e12"`` (YAML 1.1 floats need a dot), so a string that
is exactly a number with an exponent is read as that number.

The "did you mean" hint of every reader (and of the command line, the registry and the
parameter specs) is :func:`nearest`, with the one cutoff :data:`CUTOFF`.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import ClassVar

from tsla_msgs_py.errors import ValidationError

__all__ = ["CUTOFF", "Problems", "ValidationError", "absorb", "boolean", "brief", "closest",
           "did_you_mean", "integer", "join", "mapping", "nearest", "number", "number_list",
           "string", "tname", "unknown_keys"]

CUTOFF = 0.6
"""Similarity (:class:`difflib.SequenceMatcher` ratio) a known name needs to be offered as
"did you mean": ``lqrr`` -> ``lqr`` (0.86), ``nmcp`` -> ``nmpc`` (0.75), ``pdi`` -> ``pid``
(0.67), while ``mpc`` is not offered for ``lqr`` (0)."""
_EXPONENT_NUMBER = re.compile(r"[-+]?[0-9]+(?:\.[0-9]*)?[eE][-+]?[0-9]+")
_SHOWN_KEY = 60
"""Longest key shown in a path [characters] (a message stays one short line)."""


# -- the hint -------------------------------------------------------------------------


def closest(name: object, known: Iterable[str], n: int = 1) -> list[str]:
    """Up to ``n`` names of ``known`` close to ``name``, the closest first (may be empty)."""
    return difflib.get_close_matches(str(name), list(known), n=n, cutoff=CUTOFF)


def nearest(name: object, known: Iterable[str]) -> str | None:
    """The name of ``known`` closest to ``name`` (for "did you mean"), or None."""
    close = closest(name, known)
    return close[0] if close else None


def did_you_mean(name: object, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the nearest known name, or ``""``: the hint's one text."""
    near = nearest(name, known)
    return "" if near is None else f" (did you mean {near!r}?)"


# -- the collector --------------------------------------------------------------------


class Problems:
    """Collects ``(key path, message)`` pairs in document order.

    ``error`` is the class :meth:`raise_if_any` raises (a subclass of
    :class:`ValidationError`); a reader gives its own, or a subclass sets :attr:`ERROR`.
    """

    ERROR: ClassVar[type[ValidationError]] = ValidationError

    def __init__(self, error: type[ValidationError] | None = None) -> None:
        self.items: list[tuple[str, str]] = []
        self.error = self.ERROR if error is None else error

    def add(self, path: str, message: str, *, hint: str | None = None) -> None:
        """One problem at ``path``; ``hint`` (a known name) ends it with "did you mean"."""
        self.items.append((path, message + ("" if hint is None else
                                            f" (did you mean {hint!r}?)")))

    def __len__(self) -> int:
        return len(self.items)

    def text(self, source: str) -> str:
        """The error's text for the problems so far (:meth:`ValidationError.format`)."""
        return ValidationError.format(source, self.items, self.error.NOTE)

    def raise_if_any(self, source: str) -> None:
        """Raise every problem so far as one error naming ``source``; nothing if none."""
        if self.items:
            raise self.error(source, self.items)


def absorb(p: Problems, path: str, exc: Exception) -> None:
    """Record ``exc`` (a check of another module that raised) as problems at ``path``: each
    of a :class:`ValidationError`'s under ``path``, else its text."""
    if isinstance(exc, ValidationError):
        for sub, message in exc.problems:
            p.add(join(path, sub) if sub else path, message)
    else:
        p.add(path, str(exc))


# -- paths and values in messages -----------------------------------------------------


def join(path: str, key: str | int) -> str:
    """``join("tests", "impulse")`` -> ``tests.impulse``; ``join("stage1", 0)`` -> ``stage1[0]``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    if path and key.startswith("["):
        return f"{path}{key}"
    return f"{path}.{key}" if path else key


def brief(v: object, limit: int = 60) -> str:
    """``repr(v)``, cut to about ``limit`` characters (a message stays one short line)."""
    text = repr(v)
    if len(text) <= limit:
        return text
    size = f"{len(v)} items" if isinstance(v, (list, dict)) else f"{len(text)} characters"
    return f"{text[:limit]}... ({size})"


def tname(v: object) -> str:
    """``a string``, ``an integer``, ... for messages."""
    names: dict[type, str] = {dict: "a mapping", list: "a list", str: "a string",
                              bool: "a boolean", int: "an integer", float: "a number",
                              type(None): "null"}
    return names.get(type(v), type(v).__name__)


# -- the checkers ---------------------------------------------------------------------


def unknown_keys(keys: Iterable[object], path: str, p: Problems, known: Sequence[str],
                 what: str = "key") -> None:
    """Record every one of ``keys`` (a mapping's) not in ``known`` (with the nearest known
    one, else the list of them)."""
    for key in keys:
        if key in known:
            continue
        shown = str(key) if len(str(key)) <= _SHOWN_KEY else str(key)[:_SHOWN_KEY] + "..."
        hint = nearest(key, known)
        p.add(join(path, shown), f"unknown {what}" + (f"; known: {', '.join(known)}"
                                                      if hint is None else ""), hint=hint)


def mapping(v: object, path: str, p: Problems, known: Sequence[str],
            required: Sequence[str] = ()) -> Mapping[str, object] | None:
    """A mapping whose keys are all in ``known`` and which has every ``required`` key."""
    if not isinstance(v, dict):
        p.add(path, f"expected a mapping of {', '.join(known)}, got {tname(v)}")
        return None
    unknown_keys(v, path, p, known)
    for key in required:
        if key not in v:
            p.add(join(path, key), "missing")
    return v


def _range_text(lo: float, hi: float, lo_open: bool, hi_open: bool, unit: str) -> str:
    if lo == -math.inf and hi == math.inf:
        return "a finite number" + (f" [{unit}]" if unit else "")
    left = "" if lo == -math.inf else f"{lo:g} {'<' if lo_open else '<='} "
    right = "" if hi == math.inf else f" {'<' if hi_open else '<='} {hi:g}"
    return f"{left}value{right}" + (f" [{unit}]" if unit else "")


def number(v: object, path: str, p: Problems, lo: float = -math.inf, hi: float = math.inf,
           *, lo_open: bool = False, hi_open: bool = False, unit: str = "",
           allow_inf: bool = False) -> float | None:
    """A number in the range: finite unless ``allow_inf`` (then an infinite end of an open
    range is accepted, ``track_limit: .inf``); ints are accepted; NaN, bools and strings
    are not."""
    rng = _range_text(lo, hi, lo_open, hi_open, unit)
    shown = brief(v)
    if isinstance(v, str) and _EXPONENT_NUMBER.fullmatch(v.strip()):
        shown, v = v.strip(), float(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        p.add(path, f"{shown} is not a number; use {rng}")
        return None
    f = float(v)
    if math.isnan(f):
        p.add(path, f"NaN is not allowed; use {rng}")
        return None
    below = f <= lo if lo_open else f < lo
    above = f >= hi if hi_open else f > hi
    if below or above or (math.isinf(f) and not allow_inf):
        p.add(path, f"{shown} is out of range; use {rng}")
        return None
    return f


def integer(v: object, path: str, p: Problems, lo: int | None = None, hi: int | None = None,
            *, whole_floats: bool = False) -> int | None:
    """An integer (not a bool; not ``5.0`` unless ``whole_floats``) in ``[lo, hi]``."""
    rng = ("an integer" if lo is None and hi is None else "an integer " + _range_text(
        -math.inf if lo is None else lo, math.inf if hi is None else hi, False, False, ""))
    if whole_floats and isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        p.add(path, f"{brief(v)} is not an integer; use {rng}")
        return None
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        p.add(path, f"{brief(v)} is out of range; use {rng}")
        return None
    return v


def string(v: object, path: str, p: Problems,
           choices: Sequence[str] | None = None) -> str | None:
    """A string (one of ``choices`` if given, with a "did you mean")."""
    if not isinstance(v, str):
        what = f"one of {', '.join(choices)}" if choices else "a string"
        p.add(path, f"{brief(v)} is not a string; use {what}")
        return None
    if choices is not None and v not in choices:
        p.add(path, f"{brief(v)} is not one of {', '.join(choices)}", hint=nearest(v, choices))
        return None
    return v


def boolean(v: object, path: str, p: Problems) -> bool | None:
    """``true`` or ``false`` (not 0/1, not a string)."""
    if not isinstance(v, bool):
        p.add(path, f"{brief(v)} is not true or false")
        return None
    return v


def number_list(v: object, path: str, p: Problems, lo: float = -math.inf,
                hi: float = math.inf, *, lo_open: bool = False, hi_open: bool = False,
                unit: str = "", min_len: int = 1) -> tuple[float, ...] | None:
    """A list of at least ``min_len`` numbers, each checked like :func:`number`."""
    if not isinstance(v, list):
        p.add(path, f"expected a list of numbers, got {tname(v)}")
        return None
    if len(v) < min_len:
        p.add(path, f"needs at least {min_len} value{'s' if min_len != 1 else ''}")
        return None
    before = len(p)
    out = [number(x, join(path, i), p, lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
           for i, x in enumerate(v)]
    if len(p) > before:
        return None
    return tuple(float(x) for x in out if x is not None)
