"""The teacher scenario's sections for the stages after the comparison, read into typed records.

Each section is optional; a section that is present runs its stage unless it says
``enabled: false``:

- ``students``: students trained elsewhere (e.g. ``tsla dagger``'s), each a model file, the
  controller that taught it, its ``v_max`` and optionally the ``phi_0`` claimed for it;
- ``regions``: the regions of attraction of every controller of the study, measured as
  ``tsla roa`` measures them (:mod:`tsla_tools.analysis.roa`): the bisection from rest and,
  with ``map``, the 2-D map over ``(phi_0, phidot_0)``; ``controllers`` adds controllers
  measured only here (e.g. the NMPC), at the ``v_max`` they name (default every teacher's);
- ``timing``: time per decision of every controller over its own run from ``phi0_deg``;
- ``realtime``: a student in the realtime graph (needs ROS);
- ``swingup``: a controller (default the NMPC) from hanging, against the bound's figures.

Angles are given in degrees (``*_deg``) and held in radians.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from tsla_tools.analysis.roa.core import Criterion
from tsla_tools.analysis.roa.study import Grid

SECTIONS = ("students", "regions", "timing", "realtime", "swingup")
"""The top-level keys of the scenario read here."""


@dataclass(frozen=True)
class ExtraStudent:
    """A student trained elsewhere: ``model`` (a path, relative to the working directory),
    the controller that ``teacher``-ed it, its amplifier limit [V], the ``phi_0`` [rad]
    claimed for it (None: its region from rest as measured) and the ``tsla roa certify``
    results of it (``certificate.json`` paths, or their folders) the report quotes."""

    name: str
    model: str
    teacher: str
    v_max: float
    claimed_phi: float | None = None
    certificates: tuple[str, ...] = ()


@dataclass(frozen=True)
class ExtraController:
    """A controller measured in the regions and timing stages only, at ``v_max`` [V]
    (empty: every teacher's), with ``params``."""

    name: str
    v_max: tuple[float, ...] = ()
    params: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class RegionsConfig:
    enabled: bool = False
    phi_max: float = math.radians(90.0)
    steps: int = 8
    grid: Grid | None = None
    criterion: Criterion = field(default_factory=Criterion)
    track_end: float = math.nan
    controllers: tuple[ExtraController, ...] = ()


@dataclass(frozen=True)
class TimingConfig:
    enabled: bool = False
    phi0: float = math.radians(10.0)
    duration: float = 2.0


@dataclass(frozen=True)
class RealtimeConfig:
    """``students``: ``teachers[i].name`` (the ANFIS trained on it) or ``students[i].name``
    entries, the first whose model file exists runs; ``phi0`` [rad] None: its claimed
    ``phi_0``."""

    enabled: bool = False
    students: tuple[str, ...] = ()
    rate_hz: float = 1000.0
    profile: str = "ip02"
    seconds: float = 10.0
    phi0: float | None = None


@dataclass(frozen=True)
class SwingupConfig:
    """From hanging at rest; upright once ``|phi|`` stays within ``band`` [rad] of the
    nearest upright to the end; the bound's figures ``bound_time`` [s], ``bound_peak_x``
    [m]."""

    enabled: bool = False
    controller: str = "nmpc"
    params: Mapping[str, object] = field(default_factory=dict)
    v_max: float = 5.0
    duration: float = 8.0
    band: float = math.radians(15.0)
    bound_time: float = 5.0
    bound_peak_x: float = 0.3


@dataclass(frozen=True)
class Stages:
    students: tuple[ExtraStudent, ...] = ()
    regions: RegionsConfig = field(default_factory=RegionsConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)
    swingup: SwingupConfig = field(default_factory=SwingupConfig)


def _rad(d: Mapping[str, object], key: str, where: str, default: float) -> float:
    from tsla_tools.teacher.checks import number

    return math.radians(number(d[key], f"{where}.{key}", positive=True)) if key in d else default


def _enabled(d: Mapping[str, object], where: str) -> bool:
    from tsla_tools.errors import ScenarioError

    v = d.get("enabled", True)
    if not isinstance(v, bool):
        raise ScenarioError(f"{where}.enabled={v!r}: expected true or false")
    return v


def _students(v: object, where: str) -> tuple[ExtraStudent, ...]:
    from tsla_tools.errors import ScenarioError
    from tsla_tools.teacher.checks import controller, keys, number

    if not isinstance(v, list):
        raise ScenarioError(f"{where}={v!r}: expected a list of students")
    out = []
    for i, s in enumerate(v):
        w = f"{where}[{i}]"
        d = keys(s, w, {"name", "model", "teacher", "v_max"},
                  {"claimed_phi_deg", "certificates"})
        claimed = _rad(d, "claimed_phi_deg", w, math.nan)
        certs = d.get("certificates") or []
        if not isinstance(certs, list) or not all(isinstance(c, str) for c in certs):
            raise ScenarioError(f"{w}.certificates={certs!r}: expected a list of paths")
        out.append(ExtraStudent(str(d["name"]), str(d["model"]),
                                controller(d["teacher"], f"{w}.teacher"),
                                number(d["v_max"], f"{w}.v_max", positive=True),
                                None if math.isnan(claimed) else claimed, tuple(certs)))
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: duplicate names {names}")
    return tuple(out)


def _extra(v: object, where: str) -> tuple[ExtraController, ...]:
    from tsla_tools.errors import ScenarioError
    from tsla_tools.teacher.checks import STUDENT, controller, keys, number, own_params

    if not isinstance(v, Mapping):
        raise ScenarioError(f"{where}={v!r}: expected a mapping name -> {{v_max, params}}")
    out = []
    for n, opts in v.items():
        w = f"{where}.{n}"
        name = controller(n, w)
        if name == STUDENT:
            raise ScenarioError(f"{w}: name students under students, not here")
        d = keys(opts or {}, w, set(), {"v_max", "params"})
        volts = d.get("v_max", [])
        if not isinstance(volts, list):
            raise ScenarioError(f"{w}.v_max={volts!r}: expected a list of volts")
        params = keys(d.get("params") or {}, f"{w}.params", set(), set(d.get("params") or {}))
        own_params(name, params, f"{w}.params")
        out.append(ExtraController(name, tuple(number(x, f"{w}.v_max", positive=True)
                                               for x in volts), dict(params)))
    return tuple(out)


def _regions(v: object, where: str) -> RegionsConfig:
    from tsla_tools.errors import ScenarioError
    from tsla_tools.teacher.checks import integer, keys, number

    d = keys(v or {}, where, set(), {"enabled", "phi_max_deg", "steps", "map", "duration",
                                      "settle_window", "settle_phi_deg", "settle_x",
                                      "track_end", "controllers"})
    grid = None
    if d.get("map") is not None:
        m = keys(d["map"], f"{where}.map", set(), {"phi_max_deg", "n_phi", "phidot_max",
                                                    "n_phidot"})
        g = Grid()
        try:
            grid = Grid(_rad(m, "phi_max_deg", f"{where}.map", g.phi_max),
                        integer(m.get("n_phi", g.n_phi), f"{where}.map.n_phi", 2),
                        number(m.get("phidot_max", g.phidot_max), f"{where}.map.phidot_max", 0.0),
                        integer(m.get("n_phidot", g.n_phidot), f"{where}.map.n_phidot", 1))
        except ValueError as exc:
            raise ScenarioError(f"{where}.map: {exc}") from None
    c = Criterion()
    try:
        crit = Criterion(number(d.get("duration", c.duration), f"{where}.duration", positive=True),
                         number(d.get("settle_window", c.settle_window), f"{where}.settle_window",
                              positive=True),
                         _rad(d, "settle_phi_deg", where, c.settle_phi),
                         number(d.get("settle_x", c.settle_x), f"{where}.settle_x", positive=True))
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return RegionsConfig(_enabled(d, where), _rad(d, "phi_max_deg", where, math.radians(90.0)),
                         integer(d.get("steps", 8), f"{where}.steps", 0), grid, crit,
                         number(d["track_end"], f"{where}.track_end", positive=True)
                         if "track_end" in d else math.nan,
                         _extra(d.get("controllers") or {}, f"{where}.controllers"))


def _timing(v: object, where: str) -> TimingConfig:
    from tsla_tools.teacher.checks import keys, number

    d = keys(v or {}, where, set(), {"enabled", "phi0_deg", "duration"})
    return TimingConfig(_enabled(d, where), _rad(d, "phi0_deg", where, math.radians(10.0)),
                        number(d.get("duration", 2.0), f"{where}.duration", positive=True))


def _realtime(v: object, where: str, known: set[str]) -> RealtimeConfig:
    from tsla_tools.errors import ScenarioError
    from tsla_tools.teacher.checks import keys, number

    d = keys(v or {}, where, {"student"}, {"enabled", "rate_hz", "profile", "seconds",
                                            "phi0_deg"})
    names = d["student"] if isinstance(d["student"], list) else [d["student"]]
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise ScenarioError(f"{where}.student={d['student']!r}: name a teachers[i].name (its "
                            f"ANFIS) or a students[i].name, or a list of them (the first "
                            f"whose model exists runs); known: {sorted(known)}")
    if d.get("profile", "ip02") not in ("ideal", "ip02"):
        raise ScenarioError(f"{where}.profile={d['profile']!r}: use ideal or ip02")
    phi0 = _rad(d, "phi0_deg", where, math.nan)
    rate = number(d.get("rate_hz", 1000.0), f"{where}.rate_hz", positive=True)
    if rate > 10_000:
        raise ScenarioError(f"{where}.rate_hz={rate!r}: give at most 10000 Hz")
    return RealtimeConfig(_enabled(d, where), tuple(str(n) for n in names), rate,
                          str(d.get("profile", "ip02")),
                          number(d.get("seconds", 10.0), f"{where}.seconds", positive=True),
                          None if math.isnan(phi0) else phi0)


def _swingup(v: object, where: str) -> SwingupConfig:
    from tsla_tools.teacher.checks import controller, keys, number, own_params

    d = keys(v or {}, where, set(), {"enabled", "controller", "params", "v_max", "duration",
                                      "upright_band_deg", "bound_time", "bound_peak_x"})
    s = SwingupConfig()
    name = controller(d.get("controller", s.controller), f"{where}.controller")
    params = keys(d.get("params") or {}, f"{where}.params", set(), set(d.get("params") or {}))
    own_params(name, params, f"{where}.params")
    return SwingupConfig(_enabled(d, where), name, dict(params),
                         number(d.get("v_max", s.v_max), f"{where}.v_max", positive=True),
                         number(d.get("duration", s.duration), f"{where}.duration", positive=True),
                         _rad(d, "upright_band_deg", where, s.band),
                         number(d.get("bound_time", s.bound_time), f"{where}.bound_time",
                              positive=True),
                         number(d.get("bound_peak_x", s.bound_peak_x), f"{where}.bound_peak_x",
                              positive=True))


def parse_stages(top: Mapping[str, object], source: str, teachers: set[str]) -> Stages:
    """The :class:`Stages` of a scenario document ``top`` (``teachers``: the names of its
    teachers, which ``realtime.student`` may name)."""
    students = _students(top.get("students") or [], f"{source}: students")
    known = teachers | {s.name for s in students}
    return Stages(
        students,
        _regions(top["regions"], f"{source}: regions") if "regions" in top else RegionsConfig(),
        _timing(top["timing"], f"{source}: timing") if "timing" in top else TimingConfig(),
        _realtime(top["realtime"], f"{source}: realtime", known) if "realtime" in top
        else RealtimeConfig(),
        _swingup(top["swingup"], f"{source}: swingup") if "swingup" in top
        else SwingupConfig())
