"""Style rule 7: ruff and the type checker run as part of the suite."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

from package_sources import PACKAGES
from type_counts import ANY_TARGET, IGNORE_TARGET, Counts, count_package, count_source

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def test_ruff_is_clean() -> None:
    proc = subprocess.run([str(BIN / "ruff"), "check", "ros2_ws/src", "tests", "benchmarks"],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy_is_clean() -> None:
    proc = subprocess.run([str(BIN / "mypy")], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_type_counts_take_named_any_and_ignore_comments_only() -> None:
    source = '''"""Any in a docstring is not counted; # type: ignore in a string neither."""
from typing import Any
import typing

x: dict[str, Any] = {}  # a comment naming Any is not counted
y: typing.Any = 1  # type: ignore[assignment]


def f(a: Any, b: list[Any]) -> "int":
    return a  # type:ignore
'''
    assert count_source(source) == Counts(any_names=4, ignores=2)


STRICT_FLAGS = {"disallow_any_generics", "disallow_subclassing_any", "disallow_untyped_calls",
                "disallow_untyped_defs", "disallow_incomplete_defs",
                "disallow_untyped_decorators", "warn_unused_ignores", "warn_return_any",
                "strict_equality", "extra_checks"}
"""mypy's --strict flag set, as a per-module override can hold it (``strict`` is global)."""


def test_the_strict_flag_set_covers_all_four_packages_and_the_holes_stay_under_target(
        ) -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]
    strict = [o for o in config["overrides"] if all(o.get(f) is True for f in STRICT_FLAGS)]
    covered = {m for o in strict for m in o["module"]}
    assert {f"{pkg}.*" for pkg in PACKAGES} <= covered, covered
    assert all(o.get("implicit_reexport") is False for o in strict)
    total = sum((count_package(pkg) for pkg in PACKAGES), Counts(0, 0))
    assert total.any_names <= ANY_TARGET and total.ignores <= IGNORE_TARGET, total
