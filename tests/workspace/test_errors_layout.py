"""Each package's exceptions live in its ``errors.py`` files, under the package's root class.

The modules are read with :mod:`ast`, not imported: a class is an exception when one of its
bases is a builtin exception or, through the packages' own classes, derives from one.
"""

from __future__ import annotations

import ast
import builtins
from dataclasses import dataclass
from pathlib import Path

import pytest
from package_sources import ROOT, absolute, modules, tree

ROOTS = {"tsla_msgs_py": "MsgsError", "tsla_plant": "PlantError",
         "tsla_controllers": "ControllerError", "tsla_tools": "ToolError"}
MODULES = modules()


@dataclass(frozen=True)
class ClassDef:
    """One class of the packages: where it is defined and its bases, as dotted names."""

    qualname: str
    module: str
    path: Path
    line: int
    bases: tuple[str, ...]


def _aliases(module: str, parsed: ast.Module) -> dict[str, str]:
    """Local name -> dotted name of what every import of the module binds."""
    names: dict[str, str] = {}
    for node in ast.walk(parsed):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname:
                    names[alias.asname] = alias.name
                else:
                    head = alias.name.split(".")[0]
                    names[head] = head
        elif isinstance(node, ast.ImportFrom):
            source = absolute(module, node)
            for alias in node.names:
                names[alias.asname or alias.name] = f"{source}.{alias.name}"
    return names


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    if isinstance(node, ast.Subscript):  # Generic[T] and the like
        return _dotted(node.value)
    return None


def _classes() -> dict[str, ClassDef]:
    classes: dict[str, ClassDef] = {}
    for module, path in MODULES.items():
        aliases = _aliases(module, tree(module))
        local = {n.name for n in tree(module).body if isinstance(n, ast.ClassDef)}
        for node in ast.walk(tree(module)):
            if not isinstance(node, ast.ClassDef):
                continue
            bases = []
            for base in node.bases:
                name = _dotted(base)
                if name is None:
                    continue
                head, _, rest = name.partition(".")
                if head in local:
                    head = f"{module}.{head}"
                elif head in aliases:
                    head = aliases[head]
                else:
                    head = f"builtins.{head}"
                bases.append(f"{head}.{rest}" if rest else head)
            qualname = f"{module}.{node.name}"
            classes.setdefault(qualname, ClassDef(qualname, module, path, node.lineno,
                                                  tuple(bases)))
    return classes


CLASSES = _classes()


def _canonical(name: str) -> str:
    """A class re-exported through a package's ``__init__`` resolves to where it is defined."""
    if name in CLASSES:
        return name
    module, _, attr = name.rpartition(".")
    if module in MODULES:
        target = _aliases(module, tree(module)).get(attr)
        if target and target != name:
            return _canonical(target)
    return name


def _ancestors(name: str, seen: frozenset[str] = frozenset()) -> set[str]:
    """Every class ``name`` derives from, the builtins as ``builtins.X``."""
    name = _canonical(name)
    if name in seen or name not in CLASSES:
        return set()
    found: set[str] = set()
    for base in CLASSES[name].bases:
        base = _canonical(base)
        found.add(base)
        found |= _ancestors(base, seen | {name})
    return found


def _is_exception(name: str) -> bool:
    for ancestor in _ancestors(name):
        if ancestor.startswith("builtins."):
            value = getattr(builtins, ancestor.removeprefix("builtins."), None)
            if isinstance(value, type) and issubclass(value, BaseException):
                return True
    return False


def _root(pkg: str) -> str:
    return f"{pkg}.errors.{ROOTS[pkg]}"


def test_the_scan_finds_the_packages_classes() -> None:
    """The reader sees each root and knows a hand-picked error derives from it."""
    for pkg in ROOTS:
        assert _root(pkg) in CLASSES, f"{_root(pkg)} is not defined"
        assert _is_exception(_root(pkg))
    assert _is_exception("tsla_tools.errors.UsageError")
    assert _root("tsla_tools") in _ancestors("tsla_tools.errors.UsageError")
    assert not _is_exception("tsla_plant.params.PendulumParams")


def test_every_exception_is_defined_in_an_errors_module() -> None:
    outside = [f"{c.path.relative_to(ROOT)}:{c.line}: {c.qualname}" for c in CLASSES.values()
               if c.path.name != "errors.py" and _is_exception(c.qualname)]
    assert not outside, ("exception classes outside an errors.py (move each to its package's "
                         "errors.py, under the package's root class):\n" + "\n".join(outside))


@pytest.mark.parametrize("pkg", sorted(ROOTS))
def test_every_error_derives_from_its_package_root(pkg: str) -> None:
    stray = [f"{c.path.relative_to(ROOT)}:{c.line}: {c.qualname}"
             for c in CLASSES.values()
             if c.module.split(".")[0] == pkg and c.path.name == "errors.py"
             and c.qualname != _root(pkg) and _root(pkg) not in _ancestors(c.qualname)]
    assert not stray, f"errors not under {ROOTS[pkg]} (add it as a base):\n" + "\n".join(stray)


def test_errors_modules_import_only_errors_modules_of_the_packages() -> None:
    """errors.py files stay leaves: importing an error never pulls in the code raising it."""
    bad = []
    for module, path in MODULES.items():
        if path.name != "errors.py":
            continue
        for node in ast.walk(tree(module)):
            sources: list[str] = []
            if isinstance(node, ast.Import):
                sources = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                sources = [absolute(module, node)]
            for source in sources:
                if source.split(".")[0] in ROOTS and source.split(".")[-1] != "errors":
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: imports {source}")
    assert not bad, "errors modules importing package code:\n" + "\n".join(bad)
