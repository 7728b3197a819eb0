"""The teacher scenario (``scenarios/mpc_teacher.yaml``), read into typed records.

Sections: ``plant`` (flat plant parameters; the teacher's node gets those of them it
declares, e.g. the MPC's ``model.*``, ``actuator.*``, ``rate_hz`` and ``track_limit``),
``mpc`` (the MPC's own parameters, wherever it runs), ``teachers`` (one per amplifier
limit: ``v_max``, the registered ``controller`` that teaches (default
:data:`DEFAULT_TEACHER`) and its ``params``, its stage-1 ``episodes``, some of them
``heldout``), ``training`` and ``comparison`` (``controllers``: those compared with each
teacher and its student, a list of names or a mapping name -> parameters; default
:data:`DEFAULT_COMPARED`), and the optional stages after it (:mod:`.stages`: ``students``,
``regions``, ``timing``, ``realtime``, ``swingup``). Every controller is a registry record,
designed on the plant (its ``model.*``). Every problem of a file is reported at once, with
its key path (the validation kit, :mod:`tsla_msgs_py.validation`: one
:class:`~tsla_tools.errors.TeacherSchemaError`, a :class:`ScenarioError`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from tsla_controllers import registry
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.validation import Problems, brief, join, string
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_tools.errors import ScenarioError
from tsla_tools.teacher.checks import (
    STUDENT,
    Doc,
    Options,
    Vec4,
    check_params,
    compared,
    count,
    num,
    plant_values,
    problems,
    real,
    registered,
    section,
    stage_problem,
    vec4,
)
from tsla_tools.teacher.stages import SECTIONS, Stages, parse_stages
from tsla_tools.types import PlantValue
from tsla_tools.yamlio import load

DEFAULT_TEACHER = "mpc"
"""The teacher of a ``teachers`` entry without ``controller`` (the top-level ``mpc``
section holds its parameters)."""
DEFAULT_COMPARED = ("lqr",)
"""The controllers compared with each teacher and its student when ``comparison`` names
none."""
SHARED = ("model.", "actuator.", "rate_hz", "track_limit")
"""Plant parameters a controller shares with the plant when it declares them."""


def _scalar(v: PlantValue) -> float:
    """A plant value that is one number (the plant refuses any other where it is used)."""
    if isinstance(v, list):
        raise ScenarioError(f"plant: {brief(v)} is a list where a number is expected")
    return float(v)


@dataclass(frozen=True)
class Episode:
    """One stage-1 run: an initial deviation from upright, knocks, optional noise.

    ``initial`` is the deviation ``[x, xdot, phi, phidot]``; the plant starts at
    ``[x, xdot, pi + phi, phidot]``. ``impulse`` and ``noise`` are the disturbance node's
    parameters (``impulse.*``, ``noise.*``).
    """

    name: str
    duration: float
    initial: Vec4
    impulse: Options = field(default_factory=dict)
    noise: Options = field(default_factory=dict)

    @property
    def initial_state(self) -> tuple[float, float, float, float]:
        x, xd, phi, phid = self.initial
        return (x, xd, math.pi + phi, phid)

    def node_params(self) -> ParamValues:
        """The disturbance node's parameters (``impulse.*``, ``noise.*``)."""
        out: ParamValues = {"impulse.times": []}
        out.update({f"impulse.{k}": v for k, v in self.impulse.items()})
        out.update({f"noise.{k}": v for k, v in self.noise.items()})
        return out

    def schedule(self) -> DisturbanceSchedule:
        """The same disturbances for the offline loop (ValueError for a value it refuses)."""
        imp = self.impulse
        times = imp.get("times", [])
        if not isinstance(times, list):
            raise ValueError(f"impulse.times={brief(times)}: expected a list of times [s]")
        impulses = [Impulse(num(imp.get("magnitude"), 10.0), num(imp.get("width"), 0.1),
                            str(imp.get("target", "cart")), num(t, 0.0)) for t in times]
        noise = None
        n = self.noise
        if n.get("enabled", False):
            stop = n.get("stop")
            seed = n.get("seed", 23341)
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise ValueError(f"noise.seed={brief(seed)}: expected an integer")
            noise = BandLimitedWhiteNoise(num(n.get("power"), 0.1), num(n.get("ts"), 0.1),
                                          seed, str(n.get("target", "cart")),
                                          num(n.get("start"), 0.0),
                                          None if stop is None else num(stop, 0.0))
        return DisturbanceSchedule(impulses, noise)


@dataclass(frozen=True)
class Teacher:
    """One amplifier limit: its stage-1 episodes, which of them are held out, and the
    registered controller that teaches (with its own parameters)."""

    name: str
    v_max: float
    episodes: tuple[Episode, ...]
    heldout: tuple[str, ...]
    controller: str = DEFAULT_TEACHER
    params: Options = field(default_factory=dict)

    def training_episodes(self) -> tuple[Episode, ...]:
        return tuple(e for e in self.episodes if e.name not in self.heldout)


@dataclass(frozen=True)
class Training:
    epochs: int = 40
    mfs: int = 3
    mf: str = "gbellmf"
    train: int = 3000
    check: int = 600
    seed: int = 0


@dataclass(frozen=True)
class Comparison:
    """How the controllers are compared (definitions in :mod:`tsla_tools.teacher.compare`)."""

    duration: float = 5.0
    settle_window: float = 0.5
    settle_phi: float = 0.02
    settle_x: float = 0.05
    bisection_steps: int = 8
    phi_max: float = 1.0
    knock_target: str = "pole"
    knock_width: float = 0.1
    knock_time: float = 0.5
    knock_max: float = 3.0
    cost_initial: tuple[float, float, float, float] = (0.0, 0.0, 0.15, 0.0)
    cost_knock: float = 0.3
    controllers: tuple[str, ...] = DEFAULT_COMPARED
    options: Mapping[str, Options] = field(default_factory=dict)


@dataclass(frozen=True)
class TeacherScenario:
    name: str
    description: str
    plant: Mapping[str, PlantValue]
    mpc: Options
    teachers: tuple[Teacher, ...]
    training: Training
    comparison: Comparison
    source: str = ""
    stages: Stages = field(default_factory=Stages)

    @property
    def rate_hz(self) -> float:
        return _scalar(self.plant.get("rate_hz", 200.0))

    @property
    def substeps(self) -> int:
        return int(_scalar(self.plant.get("substeps", 5)))

    @property
    def track_limit(self) -> float:
        return _scalar(self.plant.get("track_limit", math.inf))

    def plant_params(self, teacher: Teacher) -> dict[str, PlantValue]:
        """The plant's flat parameters for one teacher (its ``actuator.v_max``)."""
        return {**self.plant, "actuator.v_max": teacher.v_max}

    def mpc_params(self, teacher: Teacher) -> ParamValues:
        """The MPC node's parameters: the plant-side names it shares, plus its own."""
        shared = {k: v for k, v in self.plant_params(teacher).items()
                  if k.startswith(("model.", "actuator.")) or k in ("rate_hz", "track_limit")}
        return {**shared, **self.mpc}

    def controller_params(self, name: str, teacher: Teacher,
                          own: Options | None = None) -> ParamValues:
        """Controller ``name``'s parameters under ``teacher``'s limit: the plant's shared
        ones (:data:`SHARED`) that its record declares, the ``mpc`` section for the MPC, then
        ``own``. (For the MPC this is :meth:`mpc_params`.)"""
        declared = {p.name for p in registry.get(name).params}
        shared = {k: v for k, v in self.plant_params(teacher).items()
                  if k in declared and (k.startswith(SHARED) or k in SHARED)}
        section = self.mpc if name == DEFAULT_TEACHER else {}
        return {**shared, **section, **(own or {})}

    def teacher_params(self, teacher: Teacher) -> ParamValues:
        """The teaching controller's parameters (its node gets them on the graph)."""
        return self.controller_params(teacher.controller, teacher, teacher.params)

    def compared(self, teacher: Teacher) -> tuple[str, ...]:
        """The controllers of ``teacher``'s comparison, in the report's order: the compared
        ones, the teacher, the student (each once)."""
        names = [n for n in self.comparison.controllers if n != teacher.controller]
        return (*names, teacher.controller, STUDENT)


def _episode(d: object, path: str, p: Problems) -> Episode | None:
    e = section(d, path, p, {"name", "duration", "initial"}, {"impulse", "noise"})
    if e is None:
        return None
    name = e.get("name")
    if "name" in e and (not isinstance(name, str) or not name or "/" in name
                        or name.startswith(".")):
        p.add(join(path, "name"), f"{brief(name)}: expected a plain name")
    imp = section(e.get("impulse", {}), join(path, "impulse"), p, (),
                  {"target", "magnitude", "width", "times"})
    noise = section(e.get("noise", {}), join(path, "noise"), p, (),
                    {"enabled", "target", "power", "ts", "seed", "start", "stop"})
    duration = real(e["duration"], join(path, "duration"), p, positive=True) \
        if "duration" in e else None
    initial = vec4(e["initial"], join(path, "initial"), p) if "initial" in e else None
    if not isinstance(name, str) or duration is None or initial is None or imp is None \
            or noise is None:
        return None
    ep = Episode(name, duration, initial, dict(imp), dict(noise))
    try:
        ep.schedule()
    except ValueError as exc:
        p.add(path, str(exc))
        return None
    return ep


def _teacher(t: object, path: str, p: Problems, mpc: Doc) -> Teacher | None:
    td = section(t, path, p, {"name", "v_max", "episodes"}, {"heldout", "controller", "params"})
    if td is None:
        return None
    name = registered(td.get("controller", DEFAULT_TEACHER), join(path, "controller"), p)
    if name == STUDENT:
        p.add(join(path, "controller"), f"{name!r} is the student; name another registered "
              "controller as the teacher")
        name = None
    own = section(td.get("params") or {}, join(path, "params"), p) or {}
    if name is not None:
        check_params(name, {**(mpc if name == DEFAULT_TEACHER else {}), **own},
                     join(path, "params"), p)
    v_max = real(td["v_max"], join(path, "v_max"), p, positive=True) if "v_max" in td else None
    raw_eps = td.get("episodes")
    if "episodes" in td and not isinstance(raw_eps, list):
        p.add(join(path, "episodes"), f"expected a list of episodes, got {brief(raw_eps)}")
    eps = [_episode(e, join(join(path, "episodes"), j), p)
           for j, e in enumerate(raw_eps if isinstance(raw_eps, list) else [])]
    episodes = tuple(e for e in eps if e is not None)
    names = [e.name for e in episodes]
    if len(set(names)) != len(names):
        p.add(join(path, "episodes"), f"duplicate names {names}")
    raw_held = td.get("heldout", [])
    held = tuple(str(h) for h in raw_held) if isinstance(raw_held, list) else ()
    if not isinstance(raw_held, list) or (len(episodes) == len(eps) and (
            [h for h in held if h not in names] or len(held) >= len(eps))):
        p.add(join(path, "heldout"), f"{brief(raw_held)}: name episodes of this teacher, "
              "and leave at least one for training")
    title = td.get("name")
    if "name" in td and not isinstance(title, str):
        string(title, join(path, "name"), p)
    if name is None or v_max is None or len(episodes) != len(eps) or not isinstance(title, str):
        return None
    return Teacher(title, v_max, episodes, held, name, dict(own))


def _training(v: object, p: Problems) -> Training:
    tr = section(v, "training", p, (), set(Training.__dataclass_fields__))
    d = Training()
    if tr is None:
        return d
    mf = string(tr.get("mf", d.mf), "training.mf", p)
    ints = {k: count(tr.get(k, getattr(d, k)), join("training", k), p)
            for k in Training.__dataclass_fields__ if k != "mf"}
    if mf is None or None in ints.values():
        return d
    return Training(mf=mf, **{k: int(x or 0) for k, x in ints.items()})


def _comparison(v: object, p: Problems) -> Comparison:
    co = section(v, "comparison", p, (), set(Comparison.__dataclass_fields__))
    d = Comparison()
    if co is None:
        return d
    if "options" in co:
        p.add("comparison.options", "give options as comparison.controllers: "
              "{name: {parameter: value}}")
    floats = {k: real(x, join("comparison", k), p, positive=True) for k, x in co.items()
              if k not in ("cost_initial", "knock_target", "controllers", "bisection_steps",
                           "options")}
    cost = vec4(co["cost_initial"], "comparison.cost_initial", p) \
        if "cost_initial" in co else d.cost_initial
    target = string(co.get("knock_target", d.knock_target), "comparison.knock_target", p)
    steps = count(co.get("bisection_steps", d.bisection_steps), "comparison.bisection_steps",
                  p, 1)
    names, options = (compared(co["controllers"], "comparison.controllers", p)
                      if "controllers" in co else (d.controllers, {}))
    if cost is None or target is None or steps is None or None in floats.values():
        return d
    return dataclasses.replace(d, **{k: float(x or 0.0) for k, x in floats.items()},
                               cost_initial=cost, knock_target=target, bisection_steps=steps,
                               controllers=names, options=options)


def _stages(top: Doc, source: str, teachers: set[str], p: Problems) -> Stages:
    """The optional stages; each section is read on its own, so that each reports its
    problem (the stage readers stop at a section's first)."""
    before = len(p)

    def attempt(doc: Doc) -> bool:
        try:
            parse_stages(doc, source, teachers)
        except ScenarioError as exc:
            stage_problem(p, exc, source)
            return False
        return True

    students = "students" not in top or attempt({"students": top["students"]})
    for key in SECTIONS:
        if key == "students" or key not in top:
            continue
        if key == "realtime" and "students" in top and not students:
            continue  # it may name a student: checked once the students are valid
        attempt({key: top[key], **({"students": top["students"]} if key == "realtime"
                                   and "students" in top else {})})
    if len(p) > before:
        return Stages()
    return parse_stages(top, source, teachers)


def parse(doc: object, source: str = "<scenario>") -> TeacherScenario:
    """A :class:`TeacherScenario` from a decoded YAML document.

    Raises
    ------
    TeacherSchemaError
        A :class:`ScenarioError` naming ``source`` and every problem with its key path.
    """
    p = problems()
    top = section(doc, "", p, {"name", "plant", "teachers"},
                  {"description", "mpc", "training", "comparison", *SECTIONS})
    if top is None:
        p.raise_if_any(source)
        raise AssertionError("unreachable")
    plant = section(top.get("plant") or {}, "plant", p) or {}
    if "actuator.v_max" in plant:
        p.add("plant.actuator.v_max", "set v_max per teacher instead")
    mpc = section(top.get("mpc") or {}, "mpc", p) or {}
    check_params(DEFAULT_TEACHER, mpc, "mpc", p)
    raw = top.get("teachers")
    teachers: list[Teacher] = []
    if "teachers" in top and (not isinstance(raw, list) or not raw):
        p.add("teachers", f"expected a non-empty list, got {brief(raw)}")
    for i, t in enumerate(raw if isinstance(raw, list) else []):
        got = _teacher(t, join("teachers", i), p, mpc)
        if got is not None:
            teachers.append(got)
    training = _training(top.get("training", {}), p)
    comparison = _comparison(top.get("comparison", {}), p)
    name = top.get("name")
    if "name" in top and not isinstance(name, (str, int, float)):
        string(name, "name", p)
    flat = plant_values(plant, p)
    named = {str(t["name"]) for t in (raw if isinstance(raw, list) else [])
             if isinstance(t, Mapping) and "name" in t}  # the stages may name any of them
    stages = _stages(top, source, named, p)
    p.raise_if_any(source)
    return TeacherScenario(str(name), str(top.get("description", "")), flat, dict(mpc),
                           tuple(teachers), training, comparison, source, stages)


def load_scenario(path: str | os.PathLike[str]) -> TeacherScenario:
    """Read and check ``path`` (see :func:`parse`)."""
    return parse(load(path, "teacher scenario"), str(Path(path)))
