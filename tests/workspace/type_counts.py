"""How much of the packages the type checker cannot see into: ``Any`` and ``type: ignore``.

``Any`` is counted where the code names it (``Any`` or ``typing.Any`` in an annotation, an
alias, a cast; not the import, a comment or a docstring); ``type: ignore`` where a comment
carries one. ``make lint`` prints both, per package and in total, beside the targets.

Run ``python tests/workspace/type_counts.py``.
"""

from __future__ import annotations

import ast
import io
import re
import sys
import tokenize
from dataclasses import dataclass

from package_sources import PACKAGES, ROOT, SRC

ANY_TARGET = 50
"""At most this many ``Any`` in the four packages."""
IGNORE_TARGET = 5
"""At most this many ``type: ignore`` in the four packages."""

_IGNORE = re.compile(r"#\s*type:\s*ignore\b")


@dataclass(frozen=True)
class Counts:
    """``Any`` named and ``type: ignore`` comments in some source."""

    any_names: int
    ignores: int

    def __add__(self, other: Counts) -> Counts:
        return Counts(self.any_names + other.any_names, self.ignores + other.ignores)


def count_source(text: str, filename: str = "<source>") -> Counts:
    """The counts of one module's source text."""
    names = sum(1 for node in ast.walk(ast.parse(text, filename))
                if (isinstance(node, ast.Name) and node.id == "Any")
                or (isinstance(node, ast.Attribute) and node.attr == "Any"
                    and isinstance(node.value, ast.Name) and node.value.id == "typing"))
    ignores = sum(1 for tok in tokenize.generate_tokens(io.StringIO(text).readline)
                  if tok.type == tokenize.COMMENT and _IGNORE.search(tok.string))
    return Counts(names, ignores)


def count_package(package: str) -> Counts:
    """The counts over every module of ``package`` (under ``ros2_ws/src``)."""
    total = Counts(0, 0)
    for path in sorted((SRC / package / package).rglob("*.py")):
        total += count_source(path.read_text(), str(path))
    return total


def report() -> str:
    """One line per package and the total against the targets."""
    per = {pkg: count_package(pkg) for pkg in PACKAGES}
    total = sum(per.values(), Counts(0, 0))
    lines = [f"  {pkg:<17} Any {c.any_names:>4}   type: ignore {c.ignores:>3}"
             for pkg, c in per.items()]
    lines.append(f"  {'packages':<17} Any {total.any_names:>4}   type: ignore {total.ignores:>3}"
                 f"   (targets: Any <= {ANY_TARGET}, type: ignore <= {IGNORE_TARGET})")
    return "typing holes (" + str(SRC.relative_to(ROOT)) + "):\n" + "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(report() + "\n")
