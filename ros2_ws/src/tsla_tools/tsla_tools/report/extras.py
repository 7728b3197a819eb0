"""Records of the report's sections beyond the paper: the sweep, the animations and
sections added by other studies (:class:`ExtraSection`, e.g. the MPC teacher).

:class:`SweepRecord` holds the sweep's summary (``tsla_tools.sweep``'s ``summary.json``),
its figures and, per controller, on how many cases its verdict equals TS-LA's; the
comparison of the stable regions (:meth:`SweepRecord.versus`) is derived from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields, jsonable
from tsla_tools.errors import RecordError
from tsla_tools.sweep.results import SweepSummary

TSLA = "anfis"
RELATIONS = ("larger", "equal", "smaller")


@dataclass(frozen=True)
class RegionVersus:
    """TS-LA's stable region against another controller's, on the same grid.

    ``difference_points`` = TS-LA's stable share minus the other's [percentage points];
    ``relation``: ``larger``/``equal``/``smaller`` by the counts of stable cases;
    ``same_verdict``: cases on which the two verdicts are the same.
    """

    controller: str
    tsla_stable: int
    other_stable: int
    cases: int
    tsla_percent: float
    other_percent: float
    difference_points: float
    relation: str
    same_verdict: int

    def to_dict(self) -> JsonObject:
        return {"controller": self.controller, "tsla_stable": self.tsla_stable,
                "other_stable": self.other_stable, "cases": self.cases,
                "tsla_percent": self.tsla_percent, "other_percent": self.other_percent,
                "difference_points": self.difference_points, "relation": self.relation,
                "same_verdict": self.same_verdict}


@dataclass(frozen=True)
class SweepRecord:
    """The sweep the experiment ran.

    Attributes
    ----------
    summary : SweepSummary
        The sweep's ``summary.json`` (normalised through strict JSON).
    directory : str
        The sweep's folder, relative to the results directory.
    figures : tuple of str
        Its PNGs, relative to the results directory.
    same_verdict : dict
        Controller -> cases on which its verdict equals TS-LA's.
    """

    summary: SweepSummary
    directory: str
    figures: tuple[str, ...]
    same_verdict: dict[str, int] = field(default_factory=dict)

    @classmethod
    def create(cls, summary: SweepSummary, directory: str, figures: tuple[str, ...],
               same_verdict: dict[str, int]) -> SweepRecord:
        """A record whose summary is already in its strict-JSON form (inf as ``"inf"``),
        so that it round-trips through ``metrics.json`` unchanged."""
        data = cast(JsonObject, jsonable(summary.to_dict()))
        return cls(SweepSummary.from_dict(data), directory, figures, dict(same_verdict))

    def percent(self, controller: str) -> float:
        """Stable share of ``controller`` [%]."""
        return self.shares()[controller]["stable"]

    def shares(self) -> dict[str, dict[str, float]]:
        """Controller -> ``stable``/``tripped``/``diverged``/``pole_up`` shares [%]."""
        out = {}
        for c in self.summary.controllers:
            n = max(c.runs, 1)
            out[c.name] = {"stable": 100.0 * c.stable / n, "tripped": 100.0 * c.tripped / n,
                           "diverged": 100.0 * c.diverged / n,
                           "pole_up": 100.0 * c.pole_stable / n}
        return out

    def versus(self) -> tuple[RegionVersus, ...]:
        """TS-LA against every other controller of the sweep (none without TS-LA)."""
        names = [c.name for c in self.summary.controllers]
        if TSLA not in names:
            return ()
        t = self.summary.controller(TSLA)
        out = []
        for c in self.summary.controllers:
            if c.name == TSLA:
                continue
            rel = ("larger" if t.stable > c.stable else
                   "equal" if t.stable == c.stable else "smaller")
            out.append(RegionVersus(c.name, t.stable, c.stable, t.runs, self.percent(TSLA),
                                    self.percent(c.name),
                                    self.percent(TSLA) - self.percent(c.name), rel,
                                    int(self.same_verdict.get(c.name, -1))))
        return tuple(out)

    def to_dict(self) -> JsonObject:
        return {"summary": cast(JsonObject, jsonable(self.summary.to_dict())),
                "directory": self.directory, "figures": list(self.figures),
                "same_verdict": dict(self.same_verdict),
                "shares_percent": cast(JsonObject, jsonable(self.shares())),
                "versus": [v.to_dict() for v in self.versus()]}

    @classmethod
    def from_dict(cls, data: object, source: str = "<sweep>") -> SweepRecord:
        f = Fields(data, "sweep", source)
        raw = f.raw("summary")
        if not isinstance(raw, dict):
            raise f.error("summary", "expected the sweep's summary object")
        try:
            summary = SweepSummary.from_dict(raw)
        except (KeyError, TypeError, ValueError) as exc:
            raise f.error("summary", f"not a sweep summary: {exc}") from None
        same = f.obj("same_verdict")
        out = cls(summary, f.str_("directory"), f.strs("figures"),
                  {k: same.int_(k) for k in list(same.data)})
        same.done()
        derived = out.to_dict()
        for key in ("versus", "shares_percent"):
            if jsonable(f.raw(key)) != jsonable(derived[key]):
                raise RecordError(f"{source}: sweep.{key}: does not match the sweep's summary")
        f.done()
        return out


@dataclass(frozen=True)
class AnimationEntry:
    """One GIF of the report (``tsla_tools.view.animate.animate_bag``)."""

    test: str
    controller: str
    label: str
    path: str
    bag: str
    frames: int
    fps: float
    start_s: float
    seconds: float
    width: int
    height: int
    bytes: int
    with_truth: bool

    def to_dict(self) -> JsonObject:
        return {"test": self.test, "controller": self.controller, "label": self.label,
                "path": self.path, "bag": self.bag, "frames": self.frames, "fps": self.fps,
                "start_s": self.start_s, "seconds": self.seconds, "width": self.width,
                "height": self.height, "bytes": self.bytes, "with_truth": self.with_truth}

    @classmethod
    def read(cls, f: Fields) -> AnimationEntry:
        out = cls(test=f.str_("test"), controller=f.str_("controller"), label=f.str_("label"),
                  path=f.str_("path"), bag=f.str_("bag"), frames=f.int_("frames"),
                  fps=f.float_("fps"), start_s=f.float_("start_s"),
                  seconds=f.float_("seconds"), width=f.int_("width"),
                  height=f.int_("height"), bytes=f.int_("bytes"),
                  with_truth=f.bool_("with_truth"))
        f.done()
        return out


@dataclass(frozen=True)
class ExtraSection:
    """A report section produced by another study (the slot the MPC teacher uses).

    ``markdown`` is inserted before the conclusion as given (a ``##`` section, figure
    links relative to the results directory); ``record`` is that study's own record
    (strict JSON), kept in ``metrics.json`` so that the section's numbers are there too.
    """

    name: str
    markdown: str
    record: JsonObject = field(default_factory=dict)

    def to_dict(self) -> JsonObject:
        return {"name": self.name, "markdown": self.markdown,
                "record": cast(JsonObject, jsonable(self.record))}

    @classmethod
    def read(cls, f: Fields) -> ExtraSection:
        rec = f.raw("record")
        if not isinstance(rec, dict):
            raise f.error("record", "expected an object")
        out = cls(f.str_("name"), f.str_("markdown"), rec)
        f.done()
        return out
