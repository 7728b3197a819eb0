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
designed on the plant (its ``model.*``). Unknown keys and controllers are refused with the
key path.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tsla_controllers import registry
from tsla_msgs_py.formats import ParamValues, YamlMapping
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_tools.errors import ScenarioError
from tsla_tools.teacher.checks import (
    STUDENT,
    controller,
    integer,
    keys,
    number,
    own_params,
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


def _vec4(v: Any, where: str) -> tuple[float, float, float, float]:
    if not isinstance(v, list) or len(v) != 4:
        raise ScenarioError(f"{where}={v!r}: expected [x, xdot, phi, phidot] (4 numbers)")
    a, b, c, d = (number(x, f"{where}[{i}]") for i, x in enumerate(v))
    return (a, b, c, d)


@dataclass(frozen=True)
class Episode:
    """One stage-1 run: an initial deviation from upright, knocks, optional noise.

    ``initial`` is the deviation ``[x, xdot, phi, phidot]``; the plant starts at
    ``[x, xdot, pi + phi, phidot]``. ``impulse`` and ``noise`` are the disturbance node's
    parameters (``impulse.*``, ``noise.*``).
    """

    name: str
    duration: float
    initial: tuple[float, float, float, float]
    impulse: Mapping[str, Any] = field(default_factory=dict)
    noise: Mapping[str, Any] = field(default_factory=dict)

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
        """The same disturbances for the offline loop."""
        imp = self.impulse
        impulses = [Impulse(float(imp.get("magnitude", 10.0)), float(imp.get("width", 0.1)),
                            str(imp.get("target", "cart")), float(t))
                    for t in imp.get("times", [])]
        noise = None
        n = self.noise
        if n.get("enabled", False):
            noise = BandLimitedWhiteNoise(float(n.get("power", 0.1)), float(n.get("ts", 0.1)),
                                          int(n.get("seed", 23341)), str(n.get("target", "cart")),
                                          float(n.get("start", 0.0)), n.get("stop"))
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
    params: Mapping[str, Any] = field(default_factory=dict)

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
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class TeacherScenario:
    name: str
    description: str
    plant: Mapping[str, PlantValue]
    mpc: Mapping[str, Any]
    teachers: tuple[Teacher, ...]
    training: Training
    comparison: Comparison
    source: str = ""
    stages: Stages = field(default_factory=Stages)

    @property
    def rate_hz(self) -> float:
        return float(self.plant.get("rate_hz", 200.0))  # type: ignore[arg-type]

    @property
    def substeps(self) -> int:
        return int(self.plant.get("substeps", 5))  # type: ignore[arg-type]

    @property
    def track_limit(self) -> float:
        return float(self.plant.get("track_limit", math.inf))  # type: ignore[arg-type]

    def plant_params(self, teacher: Teacher) -> dict[str, PlantValue]:
        """The plant's flat parameters for one teacher (its ``actuator.v_max``)."""
        return {**self.plant, "actuator.v_max": teacher.v_max}

    def mpc_params(self, teacher: Teacher) -> ParamValues:
        """The MPC node's parameters: the plant-side names it shares, plus its own."""
        shared = {k: v for k, v in self.plant_params(teacher).items()
                  if k.startswith(("model.", "actuator.")) or k in ("rate_hz", "track_limit")}
        return {**shared, **self.mpc}

    def controller_params(self, name: str, teacher: Teacher,
                          own: Mapping[str, Any] | None = None) -> ParamValues:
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


def _episode(d: Any, where: str) -> Episode:
    e = keys(d, where, {"name", "duration", "initial"}, {"impulse", "noise"})
    name = e["name"]
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ScenarioError(f"{where}.name={name!r}: expected a plain name")
    imp = keys(e.get("impulse", {}), f"{where}.impulse", set(),
                {"target", "magnitude", "width", "times"})
    noise = keys(e.get("noise", {}), f"{where}.noise", set(),
                  {"enabled", "target", "power", "ts", "seed", "start", "stop"})
    ep = Episode(name, number(e["duration"], f"{where}.duration", positive=True),
                 _vec4(e["initial"], f"{where}.initial"), dict(imp), dict(noise))
    try:
        ep.schedule()
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return ep


def _compared(v: Any, where: str) -> tuple[tuple[str, ...], dict[str, dict[str, Any]]]:
    """``comparison.controllers``: a list of names or a mapping name -> parameters."""
    items = list(v.items()) if isinstance(v, Mapping) else (
        [(n, {}) for n in v] if isinstance(v, list) else None)
    if items is None:
        raise ScenarioError(f"{where}={v!r}: expected a list of controller names or a "
                            "mapping name -> parameters")
    names, options = [], {}
    for i, (n, opts) in enumerate(items):
        name = controller(n, f"{where}[{i}]")
        if name == STUDENT or registry.get(name).needs_model:
            raise ScenarioError(f"{where}[{i}]={name!r}: a controller that needs a trained "
                                f"model cannot be compared here (the student is the {STUDENT})")
        if name in names:
            raise ScenarioError(f"{where}: {name!r} is named twice")
        own = keys(opts or {}, f"{where}.{name}", set(), set(opts or {}))
        own_params(name, own, f"{where}.{name}")
        names.append(name)
        options[name] = dict(own)
    return tuple(names), options


def parse(doc: Any, source: str = "<scenario>") -> TeacherScenario:
    """A :class:`TeacherScenario` from a decoded YAML document.

    Raises
    ------
    ScenarioError
        Naming the key path of the first invalid entry.
    """
    top = keys(doc, source, {"name", "plant", "teachers"},
                {"description", "mpc", "training", "comparison", *SECTIONS})
    plant = keys(top["plant"], f"{source}: plant", set(), set(top["plant"] or {}))
    if "actuator.v_max" in plant:
        raise ScenarioError(f"{source}: plant.actuator.v_max: set v_max per teacher instead")
    mpc = keys(top.get("mpc") or {}, f"{source}: mpc", set(), set(top.get("mpc") or {}))
    own_params(DEFAULT_TEACHER, mpc, f"{source}: mpc")
    teachers = []
    if not isinstance(top["teachers"], list) or not top["teachers"]:
        raise ScenarioError(f"{source}: teachers: expected a non-empty list")
    for i, t in enumerate(top["teachers"]):
        where = f"{source}: teachers[{i}]"
        td = keys(t, where, {"name", "v_max", "episodes"}, {"heldout", "controller", "params"})
        name = controller(td.get("controller", DEFAULT_TEACHER), f"{where}.controller")
        if name == STUDENT:
            raise ScenarioError(f"{where}.controller={name!r}: that is the student; name "
                                "another registered controller as the teacher")
        own = keys(td.get("params") or {}, f"{where}.params", set(),
                    set(td.get("params") or {}))
        own_params(name, {**(mpc if name == DEFAULT_TEACHER else {}), **own}, f"{where}.params")
        eps = tuple(_episode(e, f"{where}.episodes[{j}]") for j, e in enumerate(td["episodes"]))
        names = [e.name for e in eps]
        if len(set(names)) != len(names):
            raise ScenarioError(f"{where}.episodes: duplicate names {names}")
        held = tuple(td.get("heldout", []))
        bad = [h for h in held if h not in names]
        if bad or len(held) >= len(eps):
            raise ScenarioError(f"{where}.heldout={list(held)}: name episodes of this teacher, "
                                "and leave at least one for training")
        teachers.append(Teacher(str(td["name"]), number(td["v_max"], f"{where}.v_max",
                                                      positive=True), eps, held, name,
                                dict(own)))
    tr = keys(top.get("training", {}), f"{source}: training", set(),
               {"epochs", "mfs", "mf", "train", "check", "seed"})
    tvals: YamlMapping = {k: (str(v) if k == "mf" else integer(v, f"{source}: training.{k}"))
                             for k, v in tr.items()}
    training = Training(**tvals)
    co = keys(top.get("comparison", {}), f"{source}: comparison", set(),
               set(Comparison.__dataclass_fields__))
    comp: YamlMapping = {}
    for k, v in co.items():
        where = f"{source}: comparison.{k}"
        if k == "cost_initial":
            comp[k] = _vec4(v, where)
        elif k == "knock_target":
            comp[k] = str(v)
        elif k == "controllers":
            comp[k], comp["options"] = _compared(v, where)
        elif k == "options":
            raise ScenarioError(f"{where}: give options as comparison.controllers: "
                                "{name: {parameter: value}}")
        elif k == "bisection_steps":
            comp[k] = integer(v, where, 1)
        else:
            comp[k] = number(v, where, positive=True)
    stages = parse_stages(top, source, {t.name for t in teachers})
    return TeacherScenario(str(top["name"]), str(top.get("description", "")), dict(plant),
                           dict(mpc), tuple(teachers), training, Comparison(**comp), source,
                           stages)


def load_scenario(path: str | os.PathLike[str]) -> TeacherScenario:
    """Read and check ``path`` (see :func:`parse`)."""
    return parse(load(path, "teacher scenario"), str(Path(path)))
