"""The packages' modules import each other without circles.

The graph is read from the sources with :mod:`ast`: every import, at module level, inside a
function or under ``TYPE_CHECKING`` (each is a dependency of the module's design), relative
imports resolved, ``from pkg import name`` read as an import of ``pkg.name`` when that is a
module. A circle is a strongly connected component of more than one module.
"""

from __future__ import annotations

import ast

from package_sources import PACKAGES, absolute, modules, tree, where

KNOWN_CIRCLES: set[frozenset[str]] = set()
"""Circles that exist and are to be broken; a new one fails, and so does one listed here
that is gone (delete its entry)."""


def _target(name: str) -> str | None:
    """The module of the packages that importing ``name`` runs (the longest known prefix)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules():
            return candidate
        parts.pop()
    return None


def imports(module: str) -> dict[str, ast.stmt]:
    """The modules of the packages that ``module`` imports -> a statement doing so."""
    found: dict[str, ast.stmt] = {}
    for node in ast.walk(tree(module)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            source = absolute(module, node)
            names = [f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules()
                     else source for alias in node.names]
        for name in names:
            target = _target(name)
            if target is not None and target != module:
                found.setdefault(target, node)
    return found


def graph() -> dict[str, dict[str, ast.stmt]]:
    return {module: imports(module) for module in modules()}


def strongly_connected(edges: dict[str, dict[str, ast.stmt]]) -> list[list[str]]:
    """Tarjan's components of more than one module, each sorted, iteratively (no recursion
    limit on long chains)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, {})))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def _describe(component: list[str], edges: dict[str, dict[str, ast.stmt]]) -> str:
    members = set(component)
    lines = [" <-> ".join(component)]
    for module in component:
        for target, node in sorted(edges[module].items()):
            if target in members:
                lines.append(f"    {where(module, node)}: {module} imports {target}")
    return "\n".join(lines)


def test_the_graph_sees_module_function_and_relative_imports() -> None:
    """Hand-picked edges: a module-level import, a handler's lazy import, a package's own."""
    edges = graph()
    assert "tsla_tools.errors" in edges["tsla_tools.cli.main"]
    assert "tsla_tools.analysis.roa.study" in edges["tsla_tools.cli.roa"]  # inside run()
    assert "tsla_plant.params" in edges["tsla_plant.config"]
    assert {m.split(".")[0] for m in edges} == set(PACKAGES)


def test_the_component_finder_names_a_circle_and_nothing_else() -> None:
    stmt = ast.parse("import x").body[0]
    edges = {"a": {"b": stmt}, "b": {"c": stmt}, "c": {"a": stmt, "d": stmt},
             "d": {"e": stmt}, "e": {"d": stmt}, "f": {"a": stmt}}
    assert sorted(strongly_connected(edges)) == [["a", "b", "c"], ["d", "e"]]
    assert strongly_connected({"a": {"b": stmt}, "b": {}}) == []


def test_no_import_circles() -> None:
    edges = graph()
    circles = [c for c in strongly_connected(edges) if frozenset(c) not in KNOWN_CIRCLES]
    assert not circles, ("modules importing each other (move what both need to a module "
                         "below them):\n" + "\n".join(_describe(c, edges) for c in circles))


def test_every_known_circle_still_exists() -> None:
    found = {frozenset(c) for c in strongly_connected(graph())}
    gone = [sorted(c) for c in KNOWN_CIRCLES if c not in found]
    assert not gone, f"no longer circles: delete them from KNOWN_CIRCLES: {gone}"
