"""Every controller of the teacher study, as the regions, timing and realtime stages see it.

Per teacher (amplifier limit): the compared controllers, the teacher and its student (the
ANFIS on ``model/<teacher>.json``); then the regions' own controllers
(``regions.controllers``, e.g. the NMPC) at the limits they name, and the students trained
elsewhere (``students``). Each is a :class:`Member`: a label for the tables, its registered
name, its limit and the options that build it with
:func:`tsla_tools.analysis.roa.core.law_factory` on :func:`roa_plant` (the scenario's plant,
as ``tsla roa`` runs it: the IP02 actuator at ``v_max``, the track limit, its end stops).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from tsla_controllers import registry
from tsla_plant.config import PlantConfig
from tsla_tools.analysis.roa.core import ENV_NAMES, RoaPlant
from tsla_tools.analysis.strict_json import Fields, JsonObject, jsonable
from tsla_tools.teacher.checks import MODEL_PREFIX, STUDENT
from tsla_tools.teacher.scenario import TeacherScenario

ROLES = ("compared", "teacher", "student", "extra")


@dataclass(frozen=True)
class Member:
    """One controller at one amplifier limit.

    Attributes
    ----------
    label : str
        Its name in the tables (students: which teacher, e.g. ``ANFIS (MPC-trained)``).
    name : str
        Its registered controller.
    v_max : float
        Amplifier limit [V].
    role : str
        One of :data:`ROLES`.
    options : dict
        Its parameters beyond the plant's (a student: ``model``, its file).
    taught_by : str
        A student's teacher (registered name); empty otherwise.
    claimed_phi : float or None
        A student's claimed ``phi_0`` [rad] (None: its region from rest as measured).
    """

    label: str
    name: str
    v_max: float
    role: str
    options: Mapping[str, object] = field(default_factory=dict)
    taught_by: str = ""
    claimed_phi: float | None = None

    @property
    def key(self) -> str:
        """Unique within a lineup: the label and the limit."""
        return f"{self.label} @ ±{self.v_max:g} V"

    def to_dict(self) -> JsonObject:
        return {"label": self.label, "name": self.name, "v_max": self.v_max,
                "role": self.role, "options": jsonable(dict(self.options)),
                "taught_by": self.taught_by, "claimed_phi": self.claimed_phi}

    @classmethod
    def from_dict(cls, data: object, where: str = "member") -> Member:
        f = Fields(data, where)
        m = cls(f.str_("label"), f.str_("name"), f.float_("v_max"), f.str_("role"),
                dict(f.obj("options").data), f.str_("taught_by"), f.opt_float("claimed_phi"))
        f.done()
        return m


def roa_plant(scenario: TeacherScenario, v_max: float, track_end: float = math.nan
              ) -> RoaPlant:
    """The scenario's plant (model, rate, RK4 steps, track limit) at ``v_max`` [V]."""
    cfg = PlantConfig.from_flat({k: v for k, v in scenario.plant.items()
                                 if k.startswith(MODEL_PREFIX) or k in ("rate_hz", "substeps")})
    return RoaPlant(v_max=v_max, track_limit=scenario.track_limit, track_end=track_end,
                    rate_hz=scenario.rate_hz, substeps=scenario.substeps, model=cfg.model)


def _own(values: Mapping[str, object]) -> dict[str, object]:
    """The parameters :func:`~tsla_tools.analysis.roa.core.law_factory` does not set."""
    return {k: v for k, v in values.items()
            if not k.startswith(MODEL_PREFIX) and k not in ENV_NAMES}


def student_label(teacher: str, name: str = "") -> str:
    shown = registry.display(teacher)
    return f"ANFIS {name} ({shown}-trained)" if name else f"ANFIS ({shown}-trained)"


def lineup(scenario: TeacherScenario, out: Path) -> tuple[Member, ...]:
    """Every controller of the study (module docstring), in the report's order."""
    members: list[Member] = []
    for t in scenario.teachers:
        for name in scenario.compared(t):
            if name == STUDENT:
                model = out / "model" / f"{t.name}.json"
                members.append(Member(student_label(t.controller), STUDENT, t.v_max, "student",
                                      {"model": str(model)}, t.controller))
            elif name == t.controller:
                members.append(Member(registry.display(name), name, t.v_max, "teacher",
                                      _own(scenario.teacher_params(t))))
            else:
                own = dict(scenario.comparison.options.get(name, {}))
                members.append(Member(registry.display(name), name, t.v_max, "compared",
                                      _own(scenario.controller_params(name, t, own))))
    volts = sorted({t.v_max for t in scenario.teachers})
    for x in scenario.stages.regions.controllers:
        for v in x.v_max or volts:
            members.append(Member(registry.display(x.name), x.name, v, "extra",
                                  _own(x.params)))
    for s in scenario.stages.students:
        members.append(Member(student_label(s.teacher, s.name), STUDENT, s.v_max, "student",
                              {"model": s.model}, s.teacher, s.claimed_phi))
    seen: dict[str, Member] = {}
    for m in members:
        seen.setdefault(m.key, m)  # a teacher also compared, or an extra one twice: once
    return tuple(seen.values())


def student_of(scenario: TeacherScenario, out: Path, name: str) -> Member:
    """The student the realtime stage names: a ``teachers[i].name`` (its ANFIS) or a
    ``students[i].name``.

    Raises
    ------
    KeyError
        ``name`` is neither.
    """
    for t in scenario.teachers:
        if t.name == name:
            return Member(student_label(t.controller), STUDENT, t.v_max, "student",
                          {"model": str(out / "model" / f"{t.name}.json")}, t.controller)
    for s in scenario.stages.students:
        if s.name == name:
            return Member(student_label(s.teacher, s.name), STUDENT, s.v_max, "student",
                          {"model": s.model}, s.teacher, s.claimed_phi)
    raise KeyError(name)

