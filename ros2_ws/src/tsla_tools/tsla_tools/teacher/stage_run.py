"""The stages after the comparison (:mod:`.stages`), run in order into one
:class:`StagesRecord`: regions, timing, realtime, swing-up. A stage the scenario does not
enable is left out (None or empty); the realtime stage may also be skipped by the caller
(``tsla teacher --no-realtime``), with one line."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from tsla_plant.integrate import Trajectory
from tsla_tools.analysis.strict_json import Fields, JsonObject
from tsla_tools.teacher.lineup import Member, lineup, student_of
from tsla_tools.teacher.realtime import RealtimeResult, run_realtime
from tsla_tools.teacher.regions import RegionsRecord, missing_model, run_regions
from tsla_tools.teacher.scenario import TeacherScenario
from tsla_tools.teacher.shortfall import (
    CertificateNote,
    StudentShape,
    certificates,
    student_shape,
)
from tsla_tools.teacher.swingup import SwingupResult, run_swingup
from tsla_tools.teacher.timing import DecisionTime, run_timing
from tsla_tools.types import Progress


@dataclass(frozen=True)
class StagesRecord:
    """What the stages measured (``study.json``'s ``stages``)."""

    regions: RegionsRecord | None = None
    timing: tuple[DecisionTime, ...] = ()
    realtime: RealtimeResult | None = None
    swingup: SwingupResult | None = None
    students: tuple[StudentShape, ...] = ()
    certificates: tuple[CertificateNote, ...] = ()
    notes: tuple[str, ...] = ()

    def to_dict(self) -> JsonObject:
        return {"regions": None if self.regions is None else self.regions.to_dict(),
                "timing": [d.to_dict() for d in self.timing],
                "realtime": None if self.realtime is None else self.realtime.to_dict(),
                "swingup": None if self.swingup is None else self.swingup.to_dict(),
                "students": [s.to_dict() for s in self.students],
                "certificates": [c.to_dict() for c in self.certificates],
                "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, data: object, where: str = "stages") -> StagesRecord:
        f = Fields(data, where)
        reg, rt, sw = f.opt_obj("regions"), f.opt_obj("realtime"), f.opt_obj("swingup")
        rec = cls(None if reg is None else RegionsRecord.from_dict(reg.data, reg.where),
                  tuple(DecisionTime.from_dict(d.data, d.where) for d in f.objs("timing")),
                  None if rt is None else RealtimeResult.from_dict(rt.data, rt.where),
                  None if sw is None else SwingupResult.from_dict(sw.data, sw.where),
                  tuple(StudentShape.from_dict(s.data, s.where) for s in f.objs("students")),
                  tuple(CertificateNote.from_dict(c.data, c.where)
                        for c in f.objs("certificates")), f.strs("notes"))
        f.done()
        return rec


def claimed_phi(member: Member, regions: RegionsRecord | None) -> float | None:
    """A student's claimed ``phi_0`` [rad]: the one its scenario entry gives, else its
    largest ``phi_0`` from rest in the regions stage (None: neither)."""
    if member.claimed_phi is not None:
        return member.claimed_phi
    entry = None if regions is None else regions.entry(member.key)
    return None if entry is None else entry.from_rest


def _realtime(scenario: TeacherScenario, out: Path, regions: RegionsRecord | None,
              progress: Progress) -> RealtimeResult:
    cfg = scenario.stages.realtime
    candidates = [student_of(scenario, out, n) for n in cfg.students]
    member = next((m for m in candidates if missing_model(m) is None), candidates[0])
    for m in candidates:
        if m is member:
            break
        progress(f"  realtime: {m.label}: its model {m.options.get('model')} does not exist; "
                 "the next student named runs")
    phi0 = cfg.phi0 if cfg.phi0 is not None else claimed_phi(member, regions)
    crit = scenario.stages.regions.criterion
    if phi0 is None:
        return RealtimeResult(member.label, str(member.options.get("model", "")),
                              member.v_max, cfg.profile, cfg.rate_hz, math.nan, cfg.seconds,
                              skipped="no claimed phi0: give realtime.phi0_deg, "
                                      "students[i].claimed_phi_deg or a regions section")
    return run_realtime(scenario, cfg, member, phi0, crit, out, progress)


def run_stages(scenario: TeacherScenario, out: Path, progress: Progress,
               realtime: bool = True) -> tuple[StagesRecord, Trajectory | None]:
    """Every enabled stage (module docstring); also the swing-up's trajectory (None: not
    run)."""
    st = scenario.stages
    members = lineup(scenario, out)
    track_end = st.regions.track_end
    regions = None
    if st.regions.enabled:
        progress(f"stage: regions of attraction of {len(members)} controllers (tsla roa's "
                 "core)")
        regions = run_regions(scenario, st.regions, members, progress)
    timing: tuple[DecisionTime, ...] = ()
    if st.timing.enabled:
        progress(f"stage: time per decision, from phi0 = {math.degrees(st.timing.phi0):g} deg")
        timing = run_timing(scenario, st.timing, members, progress, track_end, missing_model)
    rt = None
    if st.realtime.enabled and not realtime:
        progress("stage: realtime graph skipped (--no-realtime)")
    elif st.realtime.enabled:
        progress("stage: the student in the realtime graph")
        rt = _realtime(scenario, out, regions, progress)
        if rt.skipped:
            progress(f"  realtime: skipped: {rt.skipped}")
        else:
            progress(f"  realtime: {rt.achieved_hz:.1f} Hz, {100 * rt.miss_fraction:.3f} % "
                     f"deadline misses, max |phi| {rt.max_phi_deg:.2f} deg, "
                     f"{'recovered' if rt.recovered else 'NOT recovered'}")
    sw, tr = None, None
    if st.swingup.enabled:
        progress(f"stage: swing-up from hanging by {st.swingup.controller}, ±"
                 f"{st.swingup.v_max:g} V, {st.swingup.duration:g} s")
        sw, tr = run_swingup(scenario, st.swingup, track_end)
        progress(f"  swing-up: upright at {sw.time_to_upright:.2f} s, peak |x| "
                 f"{sw.peak_x:.3f} m ({sw.ended}; {sw.wall_s:.0f} s)")
    shapes = tuple(s for s in (student_shape(m) for m in members) if s is not None)
    keys = {s.name: student_of(scenario, out, s.name).key for s in st.students}
    certs, notes = certificates(st.students, keys)
    for line in notes:
        progress(f"  {line}")
    return StagesRecord(regions, timing, rt, sw, shapes, certs, notes), tr

