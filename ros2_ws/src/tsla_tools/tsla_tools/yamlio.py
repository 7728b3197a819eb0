"""Reading YAML that users hand us (scenarios, parameter files, bag metadata), bounded.

PyYAML's ``safe_load`` builds no arbitrary objects, but it still accepts two hostile
inputs: an alias bomb ("billion laughs"), whose aliases share nodes so that it loads in
microseconds and expands to gigabytes only when something walks it (a report, a JSON
dump); and nesting so deep that the recursive composer overflows the stack. Here a file
is read with a size cap, composed into a node graph, and measured before anything is
constructed: the *expanded* node count and scalar text (each alias counted as the whole
subtree it names), the depth and cycles, each against a limit. A key given twice in one
mapping, which PyYAML would silently resolve to the last, is refused naming both lines. A
file within the limits loads exactly as ``yaml.safe_load`` would load it.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

from tsla_tools.errors import YamlError

MAX_BYTES = 4 * 1024 * 1024
"""Largest YAML file read [bytes]."""
MAX_NODES = 200_000
"""Largest expanded node count (scalars, sequences and mappings, aliases expanded)."""
MAX_DEPTH = 64
"""Deepest nesting of sequences and mappings."""
MAX_EXPANDED_BYTES = 4 * MAX_BYTES
"""Most scalar text once aliases are expanded [characters]: a few aliases of one long
string stay under the node count but not under this."""


def _measure(root: yaml.Node, source: str, max_nodes: int, max_depth: int,
             max_text: int = MAX_EXPANDED_BYTES) -> int:
    """Expanded size of the node graph, iteratively (no recursion), refusing cycles."""
    size: dict[int, tuple[int, int]] = {}  # id -> (expanded nodes, expanded scalar text)
    on_path: set[int] = set()
    # stack entries: (node, depth, children pushed?)
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, expanded = stack.pop()
        key = id(node)
        if expanded:
            on_path.discard(key)
            kids = [size[id(c)] for c in _children(node)]
            total = 1 + sum(n for n, _ in kids)
            text = (len(node.value) if isinstance(node, yaml.ScalarNode)
                    else sum(t for _, t in kids))
            if total > max_nodes:
                raise YamlError(f"{source}: the YAML expands to more than {max_nodes} nodes "
                                "(an alias bomb?); remove the repeated aliases or shrink "
                                "the file")
            if text > max_text:
                raise YamlError(f"{source}: the YAML expands to more than {max_text} "
                                "characters of text (an alias bomb?); remove the repeated "
                                "aliases or shrink the file")
            size[key] = (total, text)
            continue
        if key in size:
            continue
        if key in on_path:
            raise YamlError(f"{source}: a YAML alias refers to one of its own parents (a "
                            "recursive structure); remove that alias")
        if depth > max_depth:
            raise YamlError(f"{source}: the YAML nests deeper than {max_depth} levels; "
                            "flatten it")
        on_path.add(key)
        stack.append((node, depth, True))
        for child in _children(node):
            if id(child) in on_path:
                raise YamlError(f"{source}: a YAML alias refers to one of its own parents "
                                "(a recursive structure); remove that alias")
            if id(child) not in size:
                stack.append((child, depth + 1, False))
    return size[id(root)][0]


def _refuse_duplicate_keys(root: yaml.Node, source: str) -> None:
    """A key given twice in one mapping (PyYAML keeps the last one without a word) is
    refused, naming it and both lines; the graph is acyclic (:func:`_measure` ran)."""
    seen_nodes: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen_nodes:
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[tuple[str, str], int] = {}
            for key, _value in node.value:
                if not isinstance(key, yaml.ScalarNode) or key.value == "<<":
                    continue
                line = key.start_mark.line + 1
                tag_value = (key.tag, key.value)
                if tag_value in first:
                    raise YamlError(f"{source}: the key {key.value!r} is given twice in one "
                                    f"mapping (lines {first[tag_value]} and {line}); YAML "
                                    "would keep only the last: keep one of them")
                first[tag_value] = line
        stack.extend(_children(node))


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def loads(text: str, source: str = "<yaml>", *, max_nodes: int = MAX_NODES,
          max_depth: int = MAX_DEPTH) -> object:
    """Parse YAML text (one document) within the limits; ``None`` for an empty document.

    Raises
    ------
    YamlError
        Malformed YAML, more than one document, or a limit exceeded; the message names
        ``source`` and what to do.
    """
    loader = yaml.SafeLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise YamlError(f"{source}: the YAML nests too deeply to read; flatten it") from None
        except yaml.YAMLError as exc:
            raise YamlError(f"{source} is not valid YAML: {exc}") from None
        if node is None:
            return None
        _measure(node, source, max_nodes, max_depth)
        _refuse_duplicate_keys(node, source)
        try:
            return loader.construct_document(node)
        except yaml.YAMLError as exc:
            raise YamlError(f"{source} is not valid YAML: {exc}") from None
    finally:
        loader.dispose()


def load(path: str | os.PathLike[str], what: str = "YAML file", *,
         max_bytes: int = MAX_BYTES, max_nodes: int = MAX_NODES,
         max_depth: int = MAX_DEPTH) -> object:
    """Read and parse a YAML file within the limits (see :func:`loads`).

    ``what`` names the file's role in messages ("scenario", "parameter file", ...).

    Raises
    ------
    YamlError
        The file is missing, not a regular file, larger than ``max_bytes``, not UTF-8,
        malformed, or beyond a limit.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise YamlError(f"{what} {p} does not exist; check the path") from None
    except OSError as exc:
        raise YamlError(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    if not p.is_file():
        raise YamlError(f"{what} {p} is not a regular file")
    if st.st_size > max_bytes:
        raise YamlError(f"{what} {p} is {st.st_size} bytes, more than the {max_bytes}-byte "
                        "limit; is it the right file?")
    try:
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise YamlError(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise YamlError(f"{what} {p} is more than the {max_bytes}-byte limit")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlError(f"{what} {p} is not UTF-8 text (byte {exc.start})") from None
    return loads(text, f"{what} {p}", max_nodes=max_nodes, max_depth=max_depth)


_EXPONENT_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def ros_value(value: object) -> object:
    """A parameter value as the nodes' parser (rcl's) types it: ``1e6``, ``1.0e6`` and
    ``1e+6`` are numbers there (C's ``strtod``) but strings in PyYAML's YAML 1.1, which
    needs a dot and a signed exponent (``1.0e+6``); lists element by element."""
    if isinstance(value, str) and _EXPONENT_NUMBER.fullmatch(value):
        return float(value)
    if isinstance(value, list):
        return [ros_value(v) for v in value]
    return value


def mixed_list(value: object) -> bool:
    """A list of integers and decimals together: ROS's parser refuses the whole file
    ("Sequence should be of same type"), so every node of the graph would fail to start."""
    if not isinstance(value, list):
        return False
    kinds = {type(v) for v in value}
    return int in kinds and float in kinds
