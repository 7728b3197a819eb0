"""Strict JSON for the records the tools write (metrics.json, model metadata, ``--json``).

Encoding (:data:`INF_ENCODING`): strict JSON has no literal for the infinities or NaN, so
``inf``/``-inf`` are written as the strings ``"inf"``/``"-inf"`` (the paper's "∞", e.g.
the steady-state error of a drifting cart) and NaN as ``null``. :func:`jsonable` applies
the encoding; :class:`Fields` reads a decoded object back into typed values, one key at a
time, naming the key path of anything missing, mistyped or unknown (a record's
``from_dict`` is built on it). No global "decode every 'inf' string" pass: a float field
accepts ``"inf"``, a string field keeps it.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

# The JSON types live in tsla_msgs_py.formats; named here too for the modules that still
# import them from this one.
from tsla_msgs_py.formats import JsonObject as JsonObject
from tsla_msgs_py.formats import JsonValue as JsonValue
from tsla_tools.errors import RecordError

INF_ENCODING = ('non-finite floats are written as the strings "inf" and "-inf" (the '
                'paper\'s "∞", e.g. the steady-state error of a drifting cart); NaN as null')
"""How :func:`jsonable` encodes the values strict JSON has no literal for."""

_MISSING = object()


def jsonable(obj: object) -> JsonValue:
    """``obj`` with inf -> ``"inf"``/``"-inf"``, NaN -> None, numpy scalars/arrays -> Python,
    Paths -> str, tuples -> lists (so ``json.dumps(..., allow_nan=False)`` succeeds)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, bool):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str):
        return obj
    tolist = getattr(obj, "tolist", None)  # numpy scalars and arrays (no numpy import here)
    if callable(tolist):
        return jsonable(tolist())
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def dumps(obj: object, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (:func:`jsonable` first; ``allow_nan=False``)."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)


def write_json(path: str | os.PathLike[str], obj: object) -> Path:
    """Write ``obj`` as strict JSON (UTF-8, trailing newline); parents are created."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dumps(obj) + "\n", encoding="utf-8")
    return out


MAX_JSON_BYTES = 64 * 1024 * 1024
"""Largest JSON file :func:`read_json` reads."""


def read_json(path: str | os.PathLike[str], what: str = "JSON file",
              max_bytes: int = MAX_JSON_BYTES) -> object:
    """Parse a JSON file, bounded in size and nesting (measured before parsing).

    Raises
    ------
    RecordError
        Missing, unreadable, too big, too deeply nested or malformed (named in the message).
    """
    from tsla_controllers.anfis.io.files import MAX_JSON_DEPTH, json_depth_error

    p = Path(path)
    try:
        if p.stat().st_size > max_bytes:
            raise RecordError(f"{what} {p} is more than {max_bytes} bytes; is it the right "
                              "file?")
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{what} {p} cannot be read: {exc}") from None
    deep = json_depth_error(text, MAX_JSON_DEPTH)
    if deep is not None:
        raise RecordError(f"{what} {p}: {deep}")
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise RecordError(f"{what} {p} is not valid JSON: {exc}") from None


def _tname(v: object) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number", type(None): "null"}.get(type(v),
                                                                          type(v).__name__)


class Fields:
    """Typed reading of one JSON object; every error names ``source: key.path``.

    ``Fields(obj, "training")`` checks that ``obj`` is an object; each getter takes a key
    (and a default, else the key is required); :meth:`done` refuses the keys no getter
    asked for (a record reads exactly the shape it writes).
    """

    def __init__(self, data: object, where: str = "top level", source: str = "<record>"
                 ) -> None:
        self.where = where
        self.source = source
        if not isinstance(data, dict):
            raise self.error("", f"expected an object, got {_tname(data)}")
        self.data: dict[str, object] = data
        self._seen: set[str] = set()

    def path(self, key: str) -> str:
        return key if self.where in ("", "top level") else (f"{self.where}.{key}" if key
                                                            else self.where)

    def error(self, key: str, msg: str) -> RecordError:
        where = self.path(key) or "top level"
        return RecordError(f"{self.source}: {where}: {msg}")

    def raw(self, key: str, default: object = _MISSING) -> object:
        self._seen.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise self.error(key, "missing")
            return default
        return self.data[key]

    def schema(self, expected: str) -> str:
        got = self.raw("schema")
        if got != expected:
            raise self.error("schema", f"{got!r} is not supported (this program reads "
                             f"{expected!r}); rewrite the file with this version of tsla")
        return expected

    def float_(self, key: str, default: object = _MISSING) -> float:
        return self.as_float(self.raw(key, default), key)

    def opt_float(self, key: str, default: object = None) -> float | None:
        v = self.raw(key, default)
        return None if v is None else self.as_float(v, key)

    def as_float(self, v: object, key: str) -> float:
        """A number, ``"inf"``/``"-inf"`` or null (NaN)."""
        if v is None:
            return math.nan
        if v == "inf":
            return math.inf
        if v == "-inf":
            return -math.inf
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(key, f"expected a number, got {_tname(v)} {v!r}")
        return float(v)

    def int_(self, key: str, default: object = _MISSING) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"expected an integer, got {_tname(v)} {v!r}")
        return v

    def opt_int(self, key: str, default: object = None) -> int | None:
        v = self.raw(key, default)
        return None if v is None else self.int_(key, v)

    def str_(self, key: str, default: object = _MISSING) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise self.error(key, f"expected a string, got {_tname(v)} {v!r}")
        return v

    def opt_str(self, key: str, default: object = None) -> str | None:
        v = self.raw(key, default)
        return None if v is None else self.str_(key, v)

    def bool_(self, key: str, default: object = _MISSING) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {_tname(v)} {v!r}")
        return v

    def list_(self, key: str, default: object = _MISSING) -> list[object]:
        v = self.raw(key, default)
        if not isinstance(v, list):
            raise self.error(key, f"expected a list, got {_tname(v)}")
        return v

    def floats(self, key: str, default: object = _MISSING) -> tuple[float, ...]:
        return tuple(self.as_float(v, f"{key}[{i}]")
                     for i, v in enumerate(self.list_(key, default)))

    def strs(self, key: str, default: object = _MISSING) -> tuple[str, ...]:
        out = []
        for i, v in enumerate(self.list_(key, default)):
            if not isinstance(v, str):
                raise self.error(f"{key}[{i}]", f"expected a string, got {_tname(v)}")
            out.append(v)
        return tuple(out)

    def obj(self, key: str, default: object = _MISSING) -> Fields:
        return Fields(self.raw(key, default), self.path(key), self.source)

    def opt_obj(self, key: str) -> Fields | None:
        v = self.raw(key, None)
        return None if v is None else Fields(v, self.path(key), self.source)

    def objs(self, key: str, default: object = _MISSING) -> Iterator[Fields]:
        for i, v in enumerate(self.list_(key, default)):
            yield Fields(v, f"{self.path(key)}[{i}]", self.source)

    def done(self) -> None:
        """Refuse keys no getter read."""
        unknown = sorted(set(self.data) - self._seen)
        if unknown:
            raise self.error("", f"unknown keys {unknown}; this reader knows "
                             f"{sorted(self._seen)}")

