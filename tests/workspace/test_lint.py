"""Style rule 7: ruff and the type checker run as part of the suite."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from type_counts import Counts, count_source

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
