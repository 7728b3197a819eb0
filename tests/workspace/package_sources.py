"""The four packages' modules as source files, for the tests that read them with :mod:`ast`."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "ros2_ws" / "src"
PACKAGES = ("tsla_msgs_py", "tsla_plant", "tsla_controllers", "tsla_tools")


@functools.cache
def modules() -> dict[str, Path]:
    """Dotted module name -> its file, for every module of the packages."""
    found: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in sorted((SRC / pkg / pkg).rglob("*.py")):
            parts = list(path.relative_to(SRC / pkg).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


@functools.cache
def tree(module: str) -> ast.Module:
    path = modules()[module]
    return ast.parse(path.read_text(), str(path))


def absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` in ``module`` names, relative levels resolved."""
    if not node.level:
        return node.module or ""
    parts = module.split(".")
    if modules()[module].name != "__init__.py":
        parts = parts[:-1]
    parts = parts[:len(parts) - node.level + 1]
    return ".".join(parts + ([node.module] if node.module else []))


def where(module: str, node: ast.AST | None = None) -> str:
    """``path:line`` of a node of ``module``, relative to the repository, for messages."""
    path = modules()[module].relative_to(ROOT)
    line = getattr(node, "lineno", None)
    return f"{path}:{line}" if line else str(path)
