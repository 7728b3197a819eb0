"""Controller names live in one place: the registry's records.

A literal list, tuple, set or dict of two or more controller names anywhere in the product is
a second registry that a plugin cannot join. The scan below finds such literals in every
Python file of the workspace's packages and of ``examples/``; the built-ins' own records
(``node_specs.py``), their entry points (``setup.py``) and the paper's printed values
(``report/paper.py``: the paper's tables are keyed by the controllers it ran) are the only
places allowed to hold one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = (ROOT / "ros2_ws" / "src", ROOT / "examples")
"""The product and its examples (``benchmarks/`` measures fixed graphs on purpose)."""
ALLOWED = {
    "ros2_ws/src/tsla_controllers/tsla_controllers/node_specs.py",
    "ros2_ws/src/tsla_controllers/setup.py",
    "ros2_ws/src/tsla_tools/tsla_tools/report/paper.py",
}


def _names() -> set[str]:
    from tsla_controllers import registry

    return {r.name for r in registry.records()}


def name_lists(tree: ast.AST, names: set[str]) -> list[tuple[int, list[str]]]:
    """Line and names of every literal collection holding two or more of ``names``."""
    found = []
    for node in ast.walk(tree):
        items: list[ast.expr | None]
        if isinstance(node, (ast.List, ast.Tuple, ast.Set)):
            items = list(node.elts)
        elif isinstance(node, ast.Dict):
            items = list(node.keys)
        else:
            continue
        hits = [i.value for i in items if isinstance(i, ast.Constant) and i.value in names]
        if len(hits) >= 2:
            found.append((node.lineno, hits))
    return found


def _files() -> list[Path]:
    return sorted(p for src in SOURCES for p in src.rglob("*.py")
                  if "build" not in p.parts and "install" not in p.parts)


def test_the_scan_finds_a_list_of_names() -> None:
    names = {"lqr", "pid", "mine"}
    code = 'A = ["lqr", "pid"]\nB = {"mine": 1, "lqr": 2}\nC = ("lqr",)\nD = ["lqr", "x"]\n'
    assert name_lists(ast.parse(code), names) == [(1, ["lqr", "pid"]), (2, ["mine", "lqr"])]


def test_no_list_of_controller_names_outside_the_registry() -> None:
    names = _names()
    assert {"lqr", "pid", "pi", "anfis"} <= names
    offenders = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        if rel in ALLOWED:
            continue
        for line, hits in name_lists(ast.parse(path.read_text(), rel), names):
            offenders.append(f"{rel}:{line}: {hits}")
    if offenders:
        pytest.fail("controller names listed outside the registry (read them from "
                    "tsla_controllers.registry instead):\n" + "\n".join(offenders))
