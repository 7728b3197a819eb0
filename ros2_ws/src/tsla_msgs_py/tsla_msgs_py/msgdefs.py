"""Message definitions for bags: the ``ros2msg`` schema text rosbag2 writes, and type lookup.

The schema text follows rosbag2's ``LocalMessageDefinitionSource::get_full_text``: the
type's own ``.msg`` text, then for every dependency not yet written (depth first, each
type's dependencies in sorted order) a ``"\\n"``, a line of 80 ``=``, a line
``MSG: pkg/Type`` (the name as the field spells it, same-package types prefixed with the
package) and that type's text. Dependencies are found with rosbag2's own pattern: the
first token of each line that is not a primitive type.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import sys
from pathlib import Path

from tsla_msgs_py.errors import UnknownTypeError

DELIMITER = "=" * 80 + "\n"

# rosbag2's MSG_FIELD_TYPE_REGEX: the type token at the start of a line ("pkg/Type[] name").
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string"})
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_RE = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")


def split_type(type_name: str) -> tuple[str, str, str]:
    """``"pkg/msg/Type"`` or ``"pkg/Type"`` -> ``(pkg, "msg", Type)``."""
    match = _TYPE_RE.match(type_name)
    if not match:
        raise UnknownTypeError(
            f"message type {type_name!r} is not of the form 'pkg/msg/Type' (or 'pkg/Type')")
    pkg, ns, name = match.groups()
    return pkg, ns or "msg", name


def normalize_type(type_name: str) -> str:
    """``"pkg/Type"`` -> ``"pkg/msg/Type"`` (the form rosbag2 stores as the topic type)."""
    pkg, ns, name = split_type(type_name)
    return f"{pkg}/{ns}/{name}"


def share_directories(package: str) -> list[Path]:
    """Candidate share directories of ``package``: the ament index, then ``sys.prefix/share``."""
    out: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        out.append(Path(get_package_share_directory(package)))
    except Exception:  # not indexed / AMENT_PREFIX_PATH unset: fall back to the venv
        pass
    for prefix in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        if prefix:
            candidate = Path(prefix) / "share" / package
            if candidate not in out:
                out.append(candidate)
    return out


def _find_file(type_name: str, suffix: str) -> Path | None:
    pkg, ns, name = split_type(type_name)
    for share in share_directories(pkg):
        path = share / ns / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


@functools.cache
def msg_text(type_name: str) -> str:
    """The ``.msg`` file text of a type, read verbatim."""
    path = _find_file(type_name, ".msg")
    if path is None:
        pkg = split_type(type_name)[0]
        raise UnknownTypeError(
            f"no .msg definition for {type_name!r}: looked in "
            f"{[str(p) for p in share_directories(pkg)]}; install the package that provides it "
            "or set AMENT_PREFIX_PATH")
    return path.read_text(encoding="utf-8")


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, sorted (rosbag2 keeps a std::set)."""
    deps: set[str] = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        token = match.group(1)
        if token in PRIMITIVE_TYPES:
            continue
        deps.add(token if "/" in token else f"{package}/{token}")
    return sorted(deps)


@functools.cache
def full_text(type_name: str) -> str:
    """The complete ``ros2msg`` schema text of a type, exactly as rosbag2 writes it."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise UnknownTypeError(f"message definition of {type_name!r} nests too deeply")
        text = msg_text(name)
        result = text
        for dep in dependencies(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + "MSG: " + dep + "\n" + append(dep, depth - 1)
        return result

    return append(type_name, 50)


@functools.cache
def type_hash(type_name: str) -> str:
    """The ``RIHS01_…`` type description hash (from the installed ``.json``), or ``""``."""
    path = _find_file(type_name, ".json")
    if path is None:
        return ""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        full = normalize_type(type_name)
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, AttributeError):
        pass
    return ""


@functools.cache
def message_class(type_name: str) -> type:
    """The Python message class of a type name (``importlib`` of ``pkg.msg``)."""
    pkg, ns, name = split_type(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise UnknownTypeError(
            f"cannot import the Python class of {type_name!r} ({exc}); install the package "
            f"that provides {pkg}") from None
    if not isinstance(cls, type):
        raise UnknownTypeError(f"{type_name!r} names {cls!r} in {pkg}.{ns}, not a message class: "
                               "give a message type (pkg/msg/Name)")
    return cls
