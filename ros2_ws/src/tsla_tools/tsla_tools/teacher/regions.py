"""The regions stage: every controller of the study (:func:`~.lineup.lineup`) measured as
``tsla roa`` measures it (:func:`tsla_tools.analysis.roa.study.measure` on the offline core:
the largest ``phi_0`` from rest by bisection, and with a grid the 2-D map over
``(phi_0, phidot_0)``), on the scenario's plant at the member's amplifier limit, with the
track limit and its end stops. A student trained elsewhere whose model file is missing is
skipped with one line."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from tsla_tools.analysis.roa.core import Criterion
from tsla_tools.analysis.roa.study import RoaResult, measure
from tsla_tools.analysis.strict_json import Fields, JsonObject, jsonable
from tsla_tools.teacher.lineup import Member, roa_plant
from tsla_tools.teacher.scenario import TeacherScenario
from tsla_tools.teacher.stages import RegionsConfig
from tsla_tools.types import Progress


@dataclass(frozen=True)
class RegionEntry:
    """One member's regions (its :class:`~tsla_tools.analysis.roa.study.RoaResult`)."""

    member: Member
    result: RoaResult

    @property
    def from_rest(self) -> float | None:
        """Largest ``phi_0`` from rest recovered [rad] (None: not even 0)."""
        return self.result.from_rest.value

    def to_dict(self) -> JsonObject:
        return {"member": self.member.to_dict(), "result": self.result.to_dict()}

    @classmethod
    def from_dict(cls, data: object, where: str = "entry") -> RegionEntry:
        f = Fields(data, where)
        e = cls(Member.from_dict(f.raw("member"), f.path("member")),
                RoaResult.from_dict(f.obj("result").data))
        f.done()
        return e


@dataclass(frozen=True)
class RegionsRecord:
    """The stage's results: the criterion, the bisection's halvings, the entries, and one
    line per member not measured."""

    criterion: Criterion
    steps: int
    entries: tuple[RegionEntry, ...]
    skipped: tuple[str, ...] = ()

    def entry(self, key: str) -> RegionEntry | None:
        return next((e for e in self.entries if e.member.key == key), None)

    def to_dict(self) -> JsonObject:
        return {"criterion": jsonable(self.criterion.to_dict()),
                "criterion_text": self.criterion.describe(), "steps": self.steps,
                "entries": [e.to_dict() for e in self.entries], "skipped": list(self.skipped)}

    @classmethod
    def from_dict(cls, data: object, where: str = "regions") -> RegionsRecord:
        f = Fields(data, where)
        crit = Criterion.from_dict(f.obj("criterion").data)
        f.raw("criterion_text")
        rec = cls(crit, f.int_("steps"),
                  tuple(RegionEntry.from_dict(e.data, e.where) for e in f.objs("entries")),
                  f.strs("skipped"))
        f.done()
        return rec


def missing_model(member: Member) -> str | None:
    """The line that skips a student whose model file is missing (None: it is there)."""
    model = member.options.get("model")
    if member.role != "student" or model is None or Path(str(model)).is_file():
        return None
    return (f"{member.key}: skipped, its model {model} does not exist (train it first, e.g. "
            "tsla dagger --out DIR, and name DIR/student.json)")


def measure_member(scenario: TeacherScenario, cfg: RegionsConfig, member: Member,
                   progress: Progress | None = None) -> RoaResult:
    """One member's regions on the scenario's plant at its limit."""
    plant = roa_plant(scenario, member.v_max, cfg.track_end)

    def log(line: str) -> None:
        if progress is not None and "largest" not in line:  # the caller says that
            progress(f"      {line.split(': ', 1)[-1]}")
    rec = measure([member.name], [member.v_max], criterion=cfg.criterion, plant=plant,
                  phi_max=cfg.phi_max, steps=cfg.steps, grid=cfg.grid,
                  options={member.name: dict(member.options)}, progress=log)
    return rec.results[0]


def run_regions(scenario: TeacherScenario, cfg: RegionsConfig, members: tuple[Member, ...],
                progress: Progress) -> RegionsRecord:
    """Every member measured (module docstring)."""
    entries, skipped = [], []
    for m in members:
        line = missing_model(m)
        if line is not None:
            progress(f"  regions: {line}")
            skipped.append(line)
            continue
        progress(f"  regions: {m.key}")
        r = measure_member(scenario, cfg, m, progress)
        value = r.from_rest.value
        progress(f"    {m.label}: largest phi0 from rest "
                 f"{'none' if value is None else f'{math.degrees(value):.2f} deg'} "
                 f"({r.wall_s:.0f} s)")
        entries.append(RegionEntry(m, r))
    return RegionsRecord(cfg.criterion, cfg.steps, tuple(entries), tuple(skipped))
