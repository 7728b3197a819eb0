"""Model files on disk: bounded reading (size, encoding, JSON nesting) and atomic writing."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from tsla_controllers.anfis.errors import ModelFileError, ModelFormatError

MAX_FILE_BYTES = 10 * 1024 * 1024
"""Model files larger than this (10 MiB) are refused."""
MAX_JSON_DEPTH = 32
"""Deepest nesting of JSON arrays/objects accepted in a model file (a model needs 6, its
training metadata a few more); deeper files are refused before they are parsed, so a
hostile ``[[[[...]]]]`` cannot exhaust the parser's recursion."""

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)


def json_depth_error(text: str, max_depth: int = MAX_JSON_DEPTH) -> str | None:
    """Where ``text`` nests JSON arrays/objects deeper than ``max_depth``, or None.

    Counts ``[``/``{`` against ``]``/``}`` outside strings, without recursion (vectorised):
    returns ``"line L column C: nesting deeper than N levels"`` at the first bracket past
    the limit.
    """
    blanked = _JSON_STRING.sub(lambda m: '"' + " " * (len(m.group(0)) - 2) + '"', text)
    raw = np.frombuffer(blanked.encode("utf-32-le"), dtype=np.uint32)
    step = np.zeros(raw.size, dtype=np.int64)
    step[(raw == ord("[")) | (raw == ord("{"))] = 1
    step[(raw == ord("]")) | (raw == ord("}"))] = -1
    depth = np.cumsum(step)
    over = np.flatnonzero(depth > max_depth)
    if over.size == 0:
        return None
    pos = int(over[0])
    line = text.count("\n", 0, pos) + 1
    column = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return f"line {line} column {column}: nesting deeper than {max_depth} levels"


def read_text(path: str | os.PathLike[str]) -> str:
    """The UTF-8 text of a model file of at most :data:`MAX_FILE_BYTES`.

    Raises
    ------
    ModelFileError
        Missing, not a regular file, unreadable.
    ModelFormatError
        Too big or not UTF-8.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ModelFileError(f"model file {str(p)!r} does not exist; check the path") from None
    except OSError as exc:
        raise ModelFileError(f"model file {str(p)!r} cannot be accessed: {exc}") from None
    if not p.is_file():
        raise ModelFileError(f"model file {str(p)!r} is not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise ModelFormatError(f"{p}: file is {st.st_size} bytes, more than the "
                               f"{MAX_FILE_BYTES}-byte limit for a model file; is it the "
                               "right file?")
    try:
        with open(p, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ModelFileError(f"model file {str(p)!r} cannot be read: {exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ModelFormatError(f"{p}: file is more than the {MAX_FILE_BYTES}-byte limit")
    try:
        return data.decode("utf-8-sig")  # a byte-order mark (Windows editors) is dropped
    except UnicodeDecodeError as exc:
        raise ModelFormatError(f"{p}: not UTF-8 text (byte {exc.start}); a model file is "
                               "JSON or MATLAB .fis text") from None


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write atomically (a temporary file beside it, then a rename); returns the path."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        if p.parent and not p.parent.exists():
            p.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
    except OSError as exc:
        raise ModelFileError(f"cannot write model file {str(p)!r}: {exc}") from None
    return p


