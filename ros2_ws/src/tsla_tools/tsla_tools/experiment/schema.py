"""Checking a decoded YAML/JSON document against a schema, collecting every problem.

Each checker takes the value, its key path (``tests.impulse.width``) and a
:class:`Problems` collector; it returns the checked value, or None after recording what
is wrong, so that one pass reports every problem of a file at once
(:meth:`Problems.raise_if_any` raises one :class:`SchemaError` listing them). Types are
checked, not coerced: ``true`` is not a number, ``"30"`` is not a number, ``5.0`` is not
an integer; an int is accepted where a float is expected. One exception, for PyYAML's
YAML 1.1 resolver: an unquoted ``1e12`` arrives as the string ``"1e12"`` (YAML 1.1 floats
need a dot), so a string that is exactly a number with an exponent is read as that number.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping, Sequence

from tsla_tools.errors import SchemaError

SAFE_NAME = re.compile(r"[A-Za-z0-9_.-]+")
"""Names that become path components (stage and test names)."""
_EXPONENT_NUMBER = re.compile(r"[-+]?[0-9]+(?:\.[0-9]*)?[eE][-+]?[0-9]+")


class Problems:
    """Collects ``(key path, message)`` pairs."""

    def __init__(self) -> None:
        self.items: list[tuple[str, str]] = []

    def add(self, path: str, message: str) -> None:
        self.items.append((path, message))

    def __len__(self) -> int:
        return len(self.items)

    def raise_if_any(self, source: str) -> None:
        if self.items:
            raise SchemaError(source, self.items)


def join(path: str, key: str | int) -> str:
    """``join("tests", "impulse")`` -> ``tests.impulse``; ``join("stage1", 0)`` -> ``stage1[0]``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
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
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number", type(None): "null"}.get(type(v),
                                                                          type(v).__name__)


def nearest(name: str, known: Sequence[str]) -> str | None:
    close = difflib.get_close_matches(str(name), list(known), n=1, cutoff=0.6)
    return close[0] if close else None


def mapping(v: object, path: str, p: Problems, known: Sequence[str],
            required: Sequence[str] = ()) -> Mapping[str, object] | None:
    """A mapping whose keys are all in ``known`` and which has every ``required`` key."""
    if not isinstance(v, dict):
        p.add(path, f"expected a mapping of {', '.join(known)}, got {tname(v)}")
        return None
    for key in v:
        if key not in known:
            hint = nearest(str(key), known)
            shown = str(key) if len(str(key)) <= 60 else str(key)[:60] + "..."
            p.add(join(path, shown), "unknown key" + (f"; did you mean {hint!r}?" if hint
                                                      else f"; known: {', '.join(known)}"))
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
           *, lo_open: bool = False, hi_open: bool = False, unit: str = "") -> float | None:
    """A finite number in the range (ints are accepted; NaN, inf, bools, strings are not)."""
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
    if below or above or math.isinf(f):
        p.add(path, f"{shown} is out of range; use {rng}")
        return None
    return f


def integer(v: object, path: str, p: Problems, lo: int | None = None,
            hi: int | None = None) -> int | None:
    """An integer (not a bool, not ``5.0``) in ``[lo, hi]``."""
    rng = ("an integer" if lo is None and hi is None else "an integer " + _range_text(
        -math.inf if lo is None else lo, math.inf if hi is None else hi, False, False, ""))
    if isinstance(v, bool) or not isinstance(v, int):
        p.add(path, f"{brief(v)} is not an integer; use {rng}")
        return None
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        p.add(path, f"{brief(v)} is out of range; use {rng}")
        return None
    return v


def string(v: object, path: str, p: Problems,
           choices: Sequence[str] | None = None) -> str | None:
    """A string (one of ``choices`` if given, with a 'did you mean')."""
    if not isinstance(v, str):
        what = f"one of {', '.join(choices)}" if choices else "a string"
        p.add(path, f"{brief(v)} is not a string; use {what}")
        return None
    if choices is not None and v not in choices:
        hint = nearest(v, choices)
        p.add(path, f"{brief(v)} is not one of {', '.join(choices)}"
              + (f"; did you mean {hint!r}?" if hint else ""))
        return None
    return v


def boolean(v: object, path: str, p: Problems) -> bool | None:
    if not isinstance(v, bool):
        p.add(path, f"{brief(v)} is not true or false")
        return None
    return v


MAX_NAME = 100
"""Longest name that becomes a path component [characters]: with the suffixes the tools add
(``_<controller>_<profile>.gif``) it stays well under a file system's 255 bytes."""


def safe_name(v: object, path: str, p: Problems) -> str | None:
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
