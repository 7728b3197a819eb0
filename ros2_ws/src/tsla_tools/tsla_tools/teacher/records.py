"""Typed records of the teacher study (frozen dataclasses with ``to_dict``/``from_dict``).

``to_dict`` returns plain Python values (floats may be ``inf``; write them with
:func:`tsla_tools.analysis.strict_json.jsonable`, which encodes them as ``"inf"``);
``from_dict`` reads that encoding back through :class:`~tsla_tools.analysis.strict_json.
Fields` (``"inf"``, null for NaN), refusing a missing, unknown or mistyped key with a
:class:`~tsla_tools.errors.RecordError` that names its path.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from tsla_controllers.mpc import SolveTiming
from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.teacher.scenario import DEFAULT_TEACHER
from tsla_tools.teacher.stage_run import StagesRecord

SCHEMA = "tsla-teacher-study/1"


@dataclass(frozen=True)
class InputRange:
    """Coverage of one input over the training data: extremes and the 5-95 % band."""

    name: str
    min: float
    p05: float
    p95: float
    max: float

    @classmethod
    def from_dict(cls, data: object, where: str = "input") -> InputRange:
        f = Fields(data, where)
        r = cls(f.str_("name"), f.float_("min"), f.float_("p05"), f.float_("p95"),
                f.float_("max"))
        f.done()
        return r


@dataclass(frozen=True)
class Coverage:
    """What the stage-1 bags cover.

    Attributes
    ----------
    samples : int
        Command/state pairs.
    inputs : tuple of InputRange
        Per input of the deviation state.
    saturated_fraction : float
        Share of the pairs whose command is on the amplifier's limit (within 1 %).
    outside_lqr_fraction : float
        Share of the pairs where the teacher's command differs from the saturated discrete
        LQR's by more than 0.1 N (the region where the teacher is not a linear law).
    """

    samples: int
    inputs: tuple[InputRange, ...]
    saturated_fraction: float
    outside_lqr_fraction: float

    def to_dict(self) -> JsonObject:
        return {"samples": self.samples, "inputs": [asdict(r) for r in self.inputs],
                "saturated_fraction": self.saturated_fraction,
                "outside_lqr_fraction": self.outside_lqr_fraction}

    @classmethod
    def from_dict(cls, data: object, where: str = "coverage") -> Coverage:
        f = Fields(data, where)
        c = cls(f.int_("samples"),
                tuple(InputRange.from_dict(r.data, r.where) for r in f.objs("inputs")),
                f.float_("saturated_fraction"), f.float_("outside_lqr_fraction"))
        f.done()
        return c


@dataclass(frozen=True)
class StudentRecord:
    """The ANFIS trained on one teacher's bags.

    ``heldout_rmse`` [N] is measured on the pairs of the held-out episodes (never drawn for
    training or checking); ``heldout_max`` is the largest absolute error there.
    """

    model: str
    rules: int
    n_mfs: int
    n_train: int
    n_check: int
    train_rmse: float
    check_rmse: float
    error_percent: float
    heldout_episodes: tuple[str, ...]
    heldout_samples: int
    heldout_rmse: float
    heldout_max: float
    force_range: tuple[float, float]
    training_seconds: float

    def to_dict(self) -> JsonObject:
        d = asdict(self)
        d["heldout_episodes"] = list(self.heldout_episodes)
        d["force_range"] = list(self.force_range)
        return d

    @classmethod
    def from_dict(cls, data: object, where: str = "student") -> StudentRecord:
        f = Fields(data, where)
        force = f.floats("force_range")
        if len(force) != 2:
            raise f.error("force_range", f"expected [low, high], got {list(force)}")
        r = cls(f.str_("model"), f.int_("rules"), f.int_("n_mfs"), f.int_("n_train"),
                f.int_("n_check"), f.float_("train_rmse"), f.float_("check_rmse"),
                f.float_("error_percent"), f.strs("heldout_episodes"),
                f.int_("heldout_samples"), f.float_("heldout_rmse"), f.float_("heldout_max"),
                (force[0], force[1]), f.float_("training_seconds"))
        f.done()
        return r


@dataclass(frozen=True)
class ControllerResult:
    """One controller under one actuator limit.

    Attributes
    ----------
    controller : str
        A registered controller's name: a compared one, the teacher's, or ``anfis`` (the
        student: the ANFIS trained on this teacher).
    roa_phi, roa_x : float
        Largest initial deviation from rest recovered, along phi [rad] and along x [m]
        (bisection; the true boundary lies within ``resolution`` above it).
    max_knock : float
        Largest hinge-torque knock survived [N m] (pulse of the scenario's width).
    cost_initial, cost_knock : float
        ``J = sum_k (x_kᵀ Q x_k + R F_k²) T`` of the common cost cases (``inf``: not
        recovered), with the applied force F.
    compute : SolveTiming
        Time per control call [s] over the comparison runs (OSQP solves only, for MPC).
    fallbacks : int
        MPC only: ticks that fell back to the saturated LQR.
    """

    controller: str
    roa_phi: float
    roa_x: float
    max_knock: float
    cost_initial: float
    cost_knock: float
    compute: SolveTiming
    fallbacks: int = 0

    def realtime_at(self, rate_hz: float) -> bool:
        """True if the 99th percentile of the compute time fits in the tick ``1/rate_hz``."""
        return self.compute.p99_s <= 1.0 / rate_hz

    def to_dict(self) -> JsonObject:
        d = asdict(self)
        d["compute"] = self.compute.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: object, where: str = "controller") -> ControllerResult:
        f = Fields(data, where)
        r = cls(f.str_("controller"), f.float_("roa_phi"), f.float_("roa_x"),
                f.float_("max_knock"), f.float_("cost_initial"), f.float_("cost_knock"),
                SolveTiming.from_dict(f.obj("compute").data), f.int_("fallbacks", 0))
        f.done()
        return r


@dataclass(frozen=True)
class TeacherResult:
    """One actuator limit: its stage-1 data, student and comparison.

    ``graph_check``: largest |graph - offline loop| difference of the (state, command)
    pairs of the first graph-recorded episode (None: not recorded on a graph);
    ``fallen``: stage-1 episodes whose pendulum fell or whose cart left the track (their
    pairs teach the swing);
    ``khz``: :func:`tsla_controllers.mpc.benchmark` of the same MPC discretised at 1 kHz
    with the same preview (5 x the horizon at 200 Hz; None: the teacher is not an MPC);
    ``teacher``: the registered controller that taught.
    """

    name: str
    v_max: float
    bags: tuple[str, ...]
    coverage: Coverage
    student: StudentRecord
    controllers: tuple[ControllerResult, ...]
    graph_check: float | None = None
    fallen: tuple[str, ...] = ()
    khz: SolveTiming | None = None
    teacher: str = DEFAULT_TEACHER

    def result(self, controller: str) -> ControllerResult:
        for r in self.controllers:
            if r.controller == controller:
                return r
        raise KeyError(controller)

    def to_dict(self) -> JsonObject:
        return {"name": self.name, "v_max": self.v_max, "bags": list(self.bags),
                "coverage": self.coverage.to_dict(), "student": self.student.to_dict(),
                "controllers": [c.to_dict() for c in self.controllers],
                "graph_check": self.graph_check, "fallen": list(self.fallen),
                "khz": None if self.khz is None else self.khz.to_dict(),
                "teacher": self.teacher}

    @classmethod
    def from_dict(cls, data: object, where: str = "teacher") -> TeacherResult:
        f = Fields(data, where)
        khz = f.opt_obj("khz")
        cov, student = f.obj("coverage"), f.obj("student")
        r = cls(f.str_("name"), f.float_("v_max"), f.strs("bags"),
                Coverage.from_dict(cov.data, cov.where),
                StudentRecord.from_dict(student.data, student.where),
                tuple(ControllerResult.from_dict(c.data, c.where)
                      for c in f.objs("controllers")),
                f.opt_float("graph_check"), f.strs("fallen", []),
                None if khz is None else SolveTiming.from_dict(khz.data),
                f.str_("teacher", DEFAULT_TEACHER))
        f.done()
        return r


@dataclass(frozen=True)
class StudyRecord:
    """The whole study (``study.json``).

    ``definitions`` holds the text of every metric definition; ``phases`` the wall time
    of each phase [s]; ``load`` the 1-minute load average at the start and end (timings
    on a shared machine are only as good as its load); ``stages`` what the stages after
    the comparison measured (None: the scenario enables none).
    """

    scenario: str
    rate_hz: float
    horizon: int
    track_limit: float
    teachers: tuple[TeacherResult, ...]
    definitions: Mapping[str, str]
    phases: Mapping[str, float]
    load: tuple[float, float]
    stage1_source: str
    track_margin: float = 0.0
    stages: StagesRecord | None = None

    def to_dict(self) -> JsonObject:
        return {"schema": SCHEMA, "scenario": self.scenario, "rate_hz": self.rate_hz,
                "horizon": self.horizon, "track_limit": self.track_limit,
                "teachers": [t.to_dict() for t in self.teachers],
                "definitions": dict(self.definitions), "phases": dict(self.phases),
                "load": list(self.load), "stage1_source": self.stage1_source,
                "track_margin": self.track_margin,
                "stages": None if self.stages is None else self.stages.to_dict()}

    @classmethod
    def from_dict(cls, data: object, source: str = "<record>") -> StudyRecord:
        """The record of ``to_dict`` (module docstring; another schema is refused too)."""
        f = Fields(data, source=source)
        if f.raw("schema", None) != SCHEMA:
            raise f.error("schema", f"{f.data.get('schema')!r}: not a {SCHEMA} record")
        load = f.floats("load")
        if len(load) != 2:
            raise f.error("load", f"expected [start, end], got {list(load)}")
        defs, phases = f.obj("definitions"), f.obj("phases")
        stages = f.opt_obj("stages")
        rec = cls(f.str_("scenario"), f.float_("rate_hz"), f.int_("horizon"),
                  f.float_("track_limit"),
                  tuple(TeacherResult.from_dict(t.data, t.where) for t in f.objs("teachers")),
                  {k: defs.str_(k) for k in list(defs.data)},
                  {k: phases.float_(k) for k in list(phases.data)}, (load[0], load[1]),
                  f.str_("stage1_source"), f.float_("track_margin", 0.0),
                  None if stages is None else StagesRecord.from_dict(stages.data, stages.where))
        f.done()
        return rec
