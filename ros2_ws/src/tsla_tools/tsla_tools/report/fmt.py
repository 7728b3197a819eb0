"""How numbers are printed: the one formatting module of the report side.

The report (Markdown), the robustness table and the ``tsla metrics`` table all format
through these functions, so a value reads the same everywhere. Every number the report
prints is one of metrics.json's numbers rounded by :func:`fmt` (the report test traces
each printed number back to the file).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence

import numpy as np

Printable = object
"""Anything :func:`fmt` accepts: numbers, bools, None, strings."""


def fmt(v: Printable, decimals: int | None = None) -> str:
    """A value as printed in the report: inf -> ∞, None/NaN -> —, bools yes/no.

    Floats get ``decimals`` places if given, else a magnitude-dependent precision:
    >= 100: 1 decimal, >= 1: 3, >= 1e-3: 4, smaller: 3 significant digits (``1.23e-05``).
    """
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "—"
        if math.isinf(f):
            return "∞" if f > 0 else "−∞"
        if decimals is not None:
            return f"{f:.{decimals}f}"
        a = abs(f)
        if f == 0:
            return "0"
        if a >= 100:
            return f"{f:.1f}"
        if a >= 1:
            return f"{f:.3f}"
        if a >= 1e-3:
            return f"{f:.4f}"
        return f"{f:.2e}"
    return str(v)


def paper(v: Printable) -> str:
    """A value printed in the paper, as the paper gives it (shortest form, inf -> ∞)."""
    if isinstance(v, float) and math.isfinite(v):
        return f"{v:g}"
    return fmt(v)


def pct(v: Printable) -> str:
    """A percentage with 2 decimals and a ``%`` sign (undefined values as :func:`fmt`)."""
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return fmt(float(v), 2) + " %"
    return fmt(v)


def exact(v: Printable) -> str:
    """A setting as given (floats with ``repr`` precision, lists in brackets)."""
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(exact(x) for x in v) + "]"
    if isinstance(v, float) and math.isfinite(v):
        return repr(v)
    return fmt(v)


def seconds(v: float | None) -> str:
    """A time as ``1.23 s`` (None -> –, inf -> ∞)."""
    if v is None:
        return "–"
    return "∞" if math.isinf(v) else f"{v:.2f} s"


def degrees(v: float) -> str:
    """An angle as ``1.23°``."""
    return f"{v:.2f}°"


def plain(v: Printable, spec: str = "") -> str:
    """A terminal table cell (ASCII): floats by format ``spec``, inf/nan as words."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return format(v, spec or "g")
    return "-" if v is None else str(v)


def _cell(text: str) -> str:
    """A Markdown table cell: pipes escaped (``|phi|`` would split the cell), no newlines."""
    return re.sub(r"(?<!\\)\|", r"\\|", str(text)).replace("\n", " ")


def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """A Markdown table (header, rule, rows) as lines."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |",
             "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return lines
