"""The benchmark results as typed, versioned records (``benchmarks/results.json``).

Every speed figure of the graph stands beside the limit of the stack measured in the
same run (:class:`RawBaseline`: raw rclpy programs with the same messages and QoS), and
is given as a ratio to it. ``results.md`` is rendered from these records; ``from_dict``
reads a ``results.json`` back (a round trip the tests check).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

SCHEMA = "tsla-bench/1"


def _num(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


@dataclass(frozen=True)
class Figure:
    """One measured figure, with its unit, the limit it is compared to and the target.

    ``ratio`` = ``value / baseline`` (for rates: >= the target is good; for latencies the
    target is a maximum ratio, see ``lower_is_better``).
    """

    name: str
    value: float | None
    unit: str
    baseline: float | None = None
    baseline_name: str = ""
    target: float | None = None
    target_text: str = ""
    lower_is_better: bool = False
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.value is None or not self.baseline:
            return None
        return self.value / self.baseline

    @property
    def met(self) -> bool | None:
        """Whether the target is met (None when there is no target or no value)."""
        if self.target is None or self.value is None:
            return None
        measure = self.ratio if self.baseline else self.value
        if measure is None:
            return None
        return measure <= self.target if self.lower_is_better else measure >= self.target

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["ratio"] = self.ratio
        d["met"] = self.met
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Figure:
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        for k in ("value", "baseline", "target"):
            kw[k] = _num(kw.get(k))
        return cls(**kw)


@dataclass(frozen=True)
class Section:
    """A group of figures (one table in results.md), with free text notes."""

    title: str
    figures: tuple[Figure, ...] = ()
    notes: tuple[str, ...] = ()
    command: str = ""
    text: str = ""
    """Markdown of its own (tables a bench formats itself), printed after the figures."""

    def to_dict(self) -> dict[str, Any]:
        return {"title": self.title, "figures": [f.to_dict() for f in self.figures],
                "notes": list(self.notes), "command": self.command, "text": self.text}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Section:
        return cls(title=str(d["title"]),
                   figures=tuple(Figure.from_dict(f) for f in d.get("figures", [])),
                   notes=tuple(str(n) for n in d.get("notes", [])),
                   command=str(d.get("command", "")), text=str(d.get("text", "")))


@dataclass(frozen=True)
class BenchReport:
    """Everything ``make bench`` measured in one run."""

    machine: str
    date: str
    sections: tuple[Section, ...] = field(default_factory=tuple)
    schema: str = SCHEMA

    def to_dict(self) -> dict[str, Any]:
        return {"schema": self.schema, "machine": self.machine, "date": self.date,
                "sections": [s.to_dict() for s in self.sections]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BenchReport:
        if d.get("schema") != SCHEMA:
            raise ValueError(f"results schema {d.get('schema')!r} is not {SCHEMA!r}")
        return cls(machine=str(d["machine"]), date=str(d["date"]),
                   sections=tuple(Section.from_dict(s) for s in d.get("sections", [])))

    def markdown(self) -> str:
        lines = ["# TS-LA benchmark results", "",
                 f"{self.machine}; {self.date}. Produced by `make bench` (benchmarks/run.py); "
                 "every graph figure stands beside the raw rclpy limit measured in the same run.",
                 ""]
        for s in self.sections:
            lines += [f"## {s.title}", ""]
            if s.command:
                lines += [f"Command: `{s.command}`", ""]
            if s.figures:
                lines += ["| figure | value | limit of the stack (same run) | ratio | target "
                          "| met |", "|---|---|---|---|---|---|"]
                for f in s.figures:
                    lines.append("| " + " | ".join([
                        f.name + (f" ({f.note})" if f.note else ""), _fmt(f.value, f.unit),
                        (f"{f.baseline_name}: {_fmt(f.baseline, f.unit)}" if f.baseline else "—"),
                        "—" if f.ratio is None else f"{f.ratio:.2f}×",
                        f.target_text or "—",
                        {True: "yes", False: "**no**", None: "—"}[f.met]]) + " |")
                lines.append("")
            lines += [f"- {n}" for n in s.notes]
            if s.notes:
                lines.append("")
            if s.text:
                lines += [s.text.rstrip(), ""]
        return "\n".join(lines)


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "—"
    a = abs(v)
    text = (f"{v:,.0f}" if a >= 1000 else f"{v:.1f}" if a >= 100 else f"{v:.2f}" if a >= 1
            else f"{v:.3g}")
    return f"{text} {unit}".strip()
