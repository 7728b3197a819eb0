"""Where a student falls short of its teacher, and why: the facts the report's paragraph is
generated from.

Per student of the lineup: its structure (:class:`StudentShape`, read from its model file:
rules, inputs, MFs per input; and for a ``tsla dagger`` student what its ``dagger.json``
says was tried), and the ``tsla roa certify`` results named for it in the scenario
(:class:`CertificateNote`). :func:`paragraphs` turns them, with the regions and timing
stages' results, into the report's text: every number in it is computed here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tsla_tools.analysis.strict_json import Fields, JsonObject
from tsla_tools.teacher.lineup import Member
from tsla_tools.teacher.regions import RegionEntry, RegionsRecord
from tsla_tools.teacher.stages import ExtraStudent
from tsla_tools.teacher.timing import DecisionTime


@dataclass(frozen=True)
class StudentShape:
    """A student's structure and what was tried (``tried``: empty if unknown)."""

    key: str
    rules: int
    inputs: tuple[str, ...]
    mfs: int
    tried: str = ""

    def to_dict(self) -> JsonObject:
        return {"key": self.key, "rules": self.rules, "inputs": list(self.inputs),
                "mfs": self.mfs, "tried": self.tried}

    @classmethod
    def from_dict(cls, data: object, where: str = "student") -> StudentShape:
        f = Fields(data, where)
        s = cls(f.str_("key"), f.int_("rules"), f.strs("inputs"), f.int_("mfs"),
                f.str_("tried"))
        f.done()
        return s


@dataclass(frozen=True)
class CertificateNote:
    """One ``tsla roa certify`` result of a student: its region [rad, rad/s], draws,
    successes, the Hoeffding lower bound at confidence ``1 - delta``, and the plant of its
    trials (rate and sensing, as prose; '' in a record of before it was kept)."""

    key: str
    path: str
    phi_max: float
    phidot_max: float
    n: int
    successes: int
    delta: float
    lower_bound: float
    plant: str = ""

    def to_dict(self) -> JsonObject:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, data: object, where: str = "certificate") -> CertificateNote:
        f = Fields(data, where)
        c = cls(f.str_("key"), f.str_("path"), f.float_("phi_max"), f.float_("phidot_max"),
                f.int_("n"), f.int_("successes"), f.float_("delta"), f.float_("lower_bound"),
                f.str_("plant", ""))
        f.done()
        return c


def _tried(model: Path) -> str:
    """What a ``tsla dagger`` result beside ``model`` says it did ('' if none)."""
    p = model.parent / "dagger.json"
    try:
        d = json.loads(p.read_text())
        its, cfg = d["iterations"], d["config"]
        last = its[-1]
        text = (f"DAgger ({len(its)} iteration(s) in {p.parent}, teacher {cfg['teacher']}, "
                f"{len(cfg['starts'])} starts, mix {cfg['mix']:g}, {cfg['epochs']} epochs each; "
                f"{last['total_samples']} labelled states aggregated")
        opts = cfg.get("teacher_options") or {}
        if opts:
            text += " (" + ", ".join(f"{k} {v}" for k, v in sorted(opts.items())) + ")"
        plant = cfg.get("plant") or {}
        if plant.get("hardware", "ideal") != "ideal" or plant.get("rate_hz", 200.0) != 200.0:
            text += (f"; runs at {plant.get('rate_hz', 200.0):g} Hz on the "
                     f"{plant.get('hardware', 'ideal')} profile, labelled every "
                     f"{cfg.get('label_every', 1)} tick(s) on the measured state")
        if d.get("previous"):
            text += f"; continuing {d['previous']}"
        chosen = [it for it in its if it.get("index") == d.get("chosen")]
        if chosen and cfg.get("screen_deg"):
            lost = chosen[0].get("screen_lost_deg") or []
            text += (f"; the student is iteration {chosen[0]['index']}'s, the fewest losses "
                     f"({len(lost)} of {2 * len(cfg['screen_deg'])}) on a screen from rest "
                     f"up to {max(cfg['screen_deg']):g} deg")
        return text + ")"
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return ""


def student_shape(member: Member) -> StudentShape | None:
    """The structure of a student member's model file (None: not a student, or unreadable)."""
    from tsla_controllers.anfis import AnfisError, read_model

    model = member.options.get("model")
    if member.role != "student" or model is None:
        return None
    try:
        mf = read_model(Path(str(model)))
    except (AnfisError, OSError, ValueError):
        return None
    m = mf.model
    mfs = m.n_mfs if isinstance(m.n_mfs, int) else max(m.n_mfs)
    return StudentShape(member.key, int(m.n_rules), tuple(m.input_names), int(mfs),
                        _tried(Path(str(model))))


def certificates(students: Sequence[ExtraStudent], key_of: dict[str, str]
                 ) -> tuple[tuple[CertificateNote, ...], tuple[str, ...]]:
    """The certificates the scenario names per student (``key_of``: student name -> its
    member key), and one line per one that cannot be read."""
    from tsla_tools.analysis.roa.certify_report import read

    notes, lines = [], []
    for s in students:
        for path in s.certificates:
            try:
                c = read(Path(path))
            except (OSError, ValueError) as exc:
                lines.append(f"certificate {path} of {s.name}: not read ({exc})")
                continue
            notes.append(CertificateNote(key_of[s.name], path, c.region.phi_max,
                                         c.region.phidot_max, c.n, c.successes, c.delta,
                                         c.lower_bound,
                                         f"{c.plant.rate_hz:g} Hz, {c.plant.sensing()}"))
    return tuple(notes), tuple(lines)


def _deg(v: float | None) -> str:
    return "none" if v is None else f"{math.degrees(v):.1f}°"


def teacher_entry(regions: RegionsRecord, student: RegionEntry) -> RegionEntry | None:
    """The regions entry of the student's teacher at the student's limit."""
    m = student.member
    return next((e for e in regions.entries if e.member.name == m.taught_by
                 and e.member.v_max == m.v_max and e.member.role != "student"), None)


def lost_band(entry: RegionEntry) -> tuple[float, float] | None:
    """From the bisection's points: the smallest lost and the largest recovered ``phi_0``
    above it [rad], when recovery is not an interval along the ray (None: it is)."""
    pts = entry.result.from_rest.points
    lost = [p for p, ok in pts if not ok]
    if not lost:
        return None
    first = min(lost)
    above = [p for p, ok in pts if ok and p > first]
    return (first, max(above)) if above else None


def falls_short(student: RegionEntry, teacher: RegionEntry) -> bool:
    """The student recovers less than its teacher: a smaller ``phi_0`` from rest, a lost
    start below a recovered one, or fewer map cells."""
    a, b = student.from_rest, teacher.from_rest
    if a is None or (b is not None and a < b) or lost_band(student) is not None:
        return True
    return bool(student.result.map and teacher.result.map
                and map_counts(student)[0] < map_counts(teacher)[0])


def map_counts(entry: RegionEntry) -> tuple[int, int]:
    cells = [c for row in entry.result.map for c in row]
    return int(sum(cells)), len(cells)


def _one(s: RegionEntry, t: RegionEntry | None, shape: StudentShape | None,
         certs: Sequence[CertificateNote], times: dict[str, DecisionTime]) -> str:
    m = s.member
    head = f"**{m.label} at ±{m.v_max:g} V.**"
    short = t is None or falls_short(s, t) or any(c.successes < c.n for c in certs)
    if t is None:
        text = f"{head} Its teacher was not measured here; from rest it recovers up to " \
               f"{_deg(s.from_rest)} (bisection)."
    else:
        T = t.member.label
        text = (f"{head} From rest it recovers up to {_deg(s.from_rest)} by bisection, its "
                f"teacher the {T} up to {_deg(t.from_rest)}.")
        band = lost_band(s)
        if band is not None:
            text += (f" That figure is not its region: the bisection lost {_deg(band[0])} and "
                     f"recovered {_deg(band[1])} above it, so recovery is not an interval "
                     "along the ray.")
        if s.result.map and t.result.map:
            (a, n), (b, _) = map_counts(s), map_counts(t)
            text += f" On the (φ₀, φ̇₀) map it recovers {a} of {n} starts, the {T} {b}."
    if shape is not None:
        per_phi = shape.rules // shape.mfs * (shape.mfs + 1)
        swings = (t is not None and t.from_rest is not None
                  and t.from_rest >= t.result.from_rest.phi_max)
        where = ("Where the teacher's law jumps between two strategies (catching the "
                 "pendulum with the cart far out, or swinging it through the bottom to the "
                 "next upright) the blend averages them and loses the start" if swings else
                 "Where the teacher's constraints become active its law has kinks, which the "
                 "blend rounds off, and near the boundary that force error decides between "
                 "recovery and a fall")
        text += (f" It is {shape.rules} first-order rules over ({', '.join(shape.inputs)}), "
                 f"{shape.mfs} MFs per input on a grid: a smooth blend of {shape.rules} linear "
                 "laws.")
        text += (f" {where}; following the teacher there needs rules whose boundaries lie on "
                 f"its switches: one more MF on one input alone gives {per_phi} rules, one "
                 f"more on every input {(shape.mfs + 1) ** len(shape.inputs)}, each with its "
                 "decision time." if short else " On these measures (this grid and this "
                 "bisection) it does not fall short of its teacher.")
        if shape.tried:
            text += f" Tried: {shape.tried}."
    for c in certs:
        text += (f" `tsla roa certify` over |φ₀| ≤ {_deg(c.phi_max)}"
                 + (f", |φ̇₀| ≤ {c.phidot_max:g} rad/s" if c.phidot_max else "")
                 + (f" on the plant at {c.plant}" if c.plant else "")
                 + f": {c.successes} of {c.n} recovered, Hoeffding lower bound "
                 f"{c.lower_bound:.3f} at {100 * (1 - c.delta):g} %.")
    ts = times.get(m.key)
    tt = times.get(t.member.key) if t is not None else None
    if ts is not None and tt is not None and ts.timing.p50 > 0:
        ratio = tt.timing.p50 / ts.timing.p50
        text += f" It decides in {1e6 * ts.timing.p50:.1f} µs (median), " + (
            f"{ratio:.0f}× faster than the {tt.member.label}." if ratio >= 2 else
            f"the {tt.member.label} in {1e6 * tt.timing.p50:.1f} µs.")
    return text


def paragraphs(regions: RegionsRecord | None, timing: Sequence[DecisionTime],
               shapes: Sequence[StudentShape], certs: Sequence[CertificateNote]) -> list[str]:
    """One paragraph per student measured in the regions stage (module docstring)."""
    if regions is None:
        return []
    times = {d.member.key: d for d in timing}
    by_key = {s.key: s for s in shapes}
    out = []
    for e in regions.entries:
        if e.member.role != "student":
            continue
        out.append(_one(e, teacher_entry(regions, e), by_key.get(e.member.key),
                        [c for c in certs if c.key == e.member.key], times))
    return out
