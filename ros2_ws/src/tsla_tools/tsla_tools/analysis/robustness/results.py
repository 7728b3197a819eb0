"""The study's records: one :class:`RunResult` per (case, controller), the
:class:`StudyResult`, and the experiment's :class:`RobustnessRecord` (the study plus its
graph re-runs, :class:`GraphCheck`). Frozen; ``to_dict``/``from_dict`` round-trip through
strict JSON (:data:`SCHEMA`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.records import ResponseMetrics, Verdict
from tsla_tools.analysis.robustness.cases import Case, ImpulseSpec
from tsla_tools.analysis.strict_json import Fields

SCHEMA = "tsla-robustness/1"
"""Version of :meth:`StudyResult.to_dict` (and of the experiment's robustness record)."""
ERROR = "error"
"""The verdict of a run that raised."""
VERDICTS = (*(v.value for v in Verdict), ERROR)


@dataclass(frozen=True)
class RunResult:
    """One (case, controller) run.

    Attributes
    ----------
    case, controller : str
    verdict : str
        Hardware-like verdict (track limit): ``stable`` / ``tripped`` / ``diverged``, or
        ``error`` if the run raised (``error`` holds the message).
    failure_time_s : float or None
        Time of the trip, or of the first ``|phi| > 90 deg``, whichever decided the verdict.
    tripped_at : float or None
        First sample time with ``|x| > track_limit`` (None: never, on the unlimited run).
    pole_verdict : str
        Verdict of the same run on an unlimited track.
    metrics : ResponseMetrics or None
        The samples up to the trip (all of them if no trip); None if the run raised.
    pole_metrics : ResponseMetrics or None
        The full, unlimited run; None if the run raised.
    elapsed_s : float
        Wall time of the run [s].
    error : str or None
        The exception message if the run raised, or a note (a non-finite command
        replaced by 0 N).
    """

    case: str
    controller: str
    verdict: str
    failure_time_s: float | None
    tripped_at: float | None
    pole_verdict: str
    metrics: ResponseMetrics | None
    pole_metrics: ResponseMetrics | None
    elapsed_s: float
    error: str | None = None

    def __post_init__(self) -> None:
        for name in ("verdict", "pole_verdict"):
            if getattr(self, name) not in VERDICTS:
                raise ValueError(f"{name}={getattr(self, name)!r} is not one of {VERDICTS}")
        if (self.metrics is None) != (self.verdict == ERROR):
            raise ValueError("a run has metrics unless its verdict is 'error'")

    def to_dict(self) -> JsonObject:
        return {"case": self.case, "controller": self.controller, "verdict": self.verdict,
                "failure_time_s": self.failure_time_s, "tripped_at": self.tripped_at,
                "pole_verdict": self.pole_verdict,
                "metrics": None if self.metrics is None else self.metrics.to_dict(),
                "pole_metrics": (None if self.pole_metrics is None
                                 else self.pole_metrics.to_dict()),
                "elapsed_s": self.elapsed_s, "error": self.error}

    @classmethod
    def read(cls, f: Fields) -> RunResult:
        def metrics(key: str) -> ResponseMetrics | None:
            sub = f.opt_obj(key)
            if sub is None:
                return None
            m = ResponseMetrics.read(sub)
            sub.done()
            return m

        try:
            out = cls(case=f.str_("case"), controller=f.str_("controller"),
                      verdict=f.str_("verdict"), failure_time_s=f.opt_float("failure_time_s"),
                      tripped_at=f.opt_float("tripped_at"),
                      pole_verdict=f.str_("pole_verdict"), metrics=metrics("metrics"),
                      pole_metrics=metrics("pole_metrics"), elapsed_s=f.float_("elapsed_s"),
                      error=f.opt_str("error"))
        except ValueError as exc:
            if f.source in str(exc):
                raise
            raise f.error("", str(exc)) from None
        f.done()
        return out


@dataclass(frozen=True)
class StudyResult:
    """The whole study: its definition and one :class:`RunResult` per (case, controller)."""

    cases: tuple[Case, ...]
    controllers: tuple[str, ...]
    runs: tuple[RunResult, ...]
    impulse: ImpulseSpec
    duration: float
    rate_hz: float
    substeps: int
    track_limit: float
    elapsed_s: float = 0.0

    @property
    def t0(self) -> float:
        """Metrics window start [s]: the knock's onset."""
        return float(self.impulse.time)

    def run(self, case: str, controller: str) -> RunResult:
        """The run of ``controller`` on ``case`` (KeyError if absent)."""
        for r in self.runs:
            if r.case == case and r.controller == controller:
                return r
        raise KeyError(f"no run for case={case!r}, controller={controller!r}")

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise KeyError(f"no case {name!r}")

    def to_dict(self) -> JsonObject:
        """JSON form (``track_limit_m`` is null for no limit)."""
        return {
            "schema": SCHEMA, "impulse": self.impulse.to_dict(), "duration_s": self.duration,
            "rate_hz": self.rate_hz, "substeps": self.substeps,
            "track_limit_m": self.track_limit if math.isfinite(self.track_limit) else None,
            "elapsed_s": self.elapsed_s, "controllers": list(self.controllers),
            "cases": [c.to_dict() for c in self.cases],
            "runs": [r.to_dict() for r in self.runs],
        }

    @classmethod
    def read(cls, f: Fields) -> StudyResult:
        f.schema(SCHEMA)
        tl = f.opt_float("track_limit_m")
        return cls(cases=tuple(Case.read(c) for c in f.objs("cases")),
                   controllers=f.strs("controllers"),
                   runs=tuple(RunResult.read(r) for r in f.objs("runs")),
                   impulse=ImpulseSpec.read(f.obj("impulse")), duration=f.float_("duration_s"),
                   rate_hz=f.float_("rate_hz"), substeps=f.int_("substeps"),
                   track_limit=math.inf if tl is None else tl, elapsed_s=f.float_("elapsed_s"))

    @classmethod
    def from_dict(cls, data: object, source: str = "<robustness>") -> StudyResult:
        f = Fields(data, "robustness", source)
        out = cls.read(f)
        f.done()
        return out


@dataclass(frozen=True)
class GraphCheck:
    """One study case re-run on the ROS graph (lockstep) and compared with the offline run.

    ``max_abs_state_difference`` is ``max |x_graph - x_offline|`` over the first
    ``samples`` samples and the four states (m, m/s, rad, rad/s).
    """

    case: str
    controller: str
    samples: int
    max_abs_state_difference: float
    wall_s: float

    def to_dict(self) -> JsonObject:
        return {"case": self.case, "controller": self.controller, "samples": self.samples,
                "max_abs_state_difference": self.max_abs_state_difference,
                "wall_s": self.wall_s}

    @classmethod
    def read(cls, f: Fields) -> GraphCheck:
        out = cls(case=f.str_("case"), controller=f.str_("controller"),
                  samples=f.int_("samples"),
                  max_abs_state_difference=f.float_("max_abs_state_difference"),
                  wall_s=f.float_("wall_s"))
        f.done()
        return out


@dataclass(frozen=True)
class RobustnessRecord:
    """The experiment's robustness stage: the offline study and its graph re-runs."""

    study: StudyResult
    graph_checks: tuple[GraphCheck, ...] = ()
    offline_seconds: float = 0.0

    def to_dict(self) -> JsonObject:
        out = self.study.to_dict()
        out["graph_checks"] = [c.to_dict() for c in self.graph_checks]
        out["offline_seconds"] = self.offline_seconds
        return out

    @classmethod
    def from_dict(cls, data: object, source: str = "<robustness>",
                  where: str = "robustness") -> RobustnessRecord:
        f = Fields(data, where, source)
        out = cls(study=StudyResult.read(f),
                  graph_checks=tuple(GraphCheck.read(c) for c in f.objs("graph_checks")),
                  offline_seconds=f.float_("offline_seconds"))
        f.done()
        return out
