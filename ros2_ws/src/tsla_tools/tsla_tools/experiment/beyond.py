"""The scenario's sections beyond the paper: their records and their schema.

``hardware_tests:``
    The paper's tests, every controller (with ``runner: offline`` all but the scenario's
    ``external`` ones, whose law is outside the project), again on other hardware profiles
    (:mod:`tsla_plant.hardware`): ``profiles`` (e.g. ``[ip02]``), ``runner`` (``offline``:
    the offline core, which equals the lockstep graph sample for sample; ``graph``: every
    run on the ROS graph) and ``graph_check`` (``test/controller`` runs of the offline
    runner re-run on the graph and compared). A profile's settings replace the main
    plant's for the keys it sets (``actuator.kind`` ...): :func:`profile_plant`.
``sweep:``
    A sweep file (``spec``, relative to the scenario file) run after training with the
    trained ANFIS; ``controllers`` default to the file's plus ``anfis``.
``animations:``
    One GIF per test, of the run of ``controller``: ``seconds`` of plant time from
    ``before`` seconds before the disturbance onset, at ``fps``, ``width`` x ``height`` px.

A scenario without a section does not run it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonObject
from tsla_plant import hardware
from tsla_plant.config import PlantConfig
from tsla_tools.experiment import schema as s
from tsla_tools.types import PlantValue

RUNNERS = ("offline", "graph")
PROFILE_NAMES = tuple(p.value for p in hardware.HardwareProfile)


@dataclass(frozen=True)
class HardwareTests:
    """``hardware_tests:`` (module docstring)."""

    profiles: tuple[str, ...] = ("ip02",)
    runner: str = "offline"
    graph_check: tuple[str, ...] = ()

    def to_dict(self) -> JsonObject:
        return {"profiles": list(self.profiles), "runner": self.runner,
                "graph_check": list(self.graph_check)}


@dataclass(frozen=True)
class SweepOptions:
    """``sweep:`` (module docstring)."""

    spec: str
    controllers: tuple[str, ...] | None = None

    def path(self, scenario_path: Path | None) -> Path:
        """The sweep file: ``spec`` relative to the scenario file's folder."""
        p = Path(self.spec)
        if p.is_absolute() or scenario_path is None:
            return p
        return scenario_path.parent / p

    def to_dict(self) -> JsonObject:
        return {"spec": self.spec, "controllers": (None if self.controllers is None
                                                   else list(self.controllers))}


@dataclass(frozen=True)
class AnimationOptions:
    """``animations:`` (module docstring)."""

    controller: str = "anfis"
    before: float = 0.5
    seconds: float = 4.0
    fps: float = 15.0
    width: int = 480
    height: int = 300

    def to_dict(self) -> JsonObject:
        return {"controller": self.controller, "before": self.before, "seconds": self.seconds,
                "fps": self.fps, "width": self.width, "height": self.height}


def profile_plant(plant: Mapping[str, PlantValue], profile: str) -> dict[str, PlantValue]:
    """The main plant's flat parameters on ``profile``: the profile's own settings win
    over the main plant's (``actuator.kind: ideal`` gives way to ip02's DC motor)."""
    prof = hardware.HardwareProfile.parse(profile)
    own = hardware.PROFILES[prof]
    out = {k: v for k, v in plant.items() if k not in own and k != hardware.PROFILE}
    out[hardware.PROFILE] = prof.value
    return out


def parse_hardware_tests(v: object, p: s.Problems, plant: Mapping[str, PlantValue],
                         tests: Sequence[str], controllers: Sequence[str],
                         external: Sequence[str] = ()) -> HardwareTests | None:
    """Check ``hardware_tests:`` (``tests``: the run names, ``controllers``: the scenario's,
    ``external``: those of them run by a node of the user's own, which have no offline
    law to check against)."""
    path = "hardware_tests"
    if v is None:
        return None
    m = s.mapping(v, path, p, ("profiles", "runner", "graph_check"), ("profiles",))
    if m is None:
        return None
    profiles: list[str] = []
    main = str(plant.get(hardware.PROFILE, hardware.HardwareProfile.IDEAL.value))
    raw = m.get("profiles")
    n_given = len(raw) if isinstance(raw, list) else 0
    if not isinstance(raw, list) or not raw:
        p.add(s.join(path, "profiles"), f"expected a non-empty list of profiles "
              f"({', '.join(PROFILE_NAMES)}), got {s.tname(raw)}")
    else:
        for i, item in enumerate(raw):
            ip = s.join(s.join(path, "profiles"), i)
            name = s.string(item, ip, p, PROFILE_NAMES)
            if name is None:
                continue
            if name in profiles or name == main:
                p.add(ip, f"{name!r} is listed twice" if name in profiles else
                      f"{name!r} is the main runs' profile (plant.hardware) already")
                continue
            try:
                PlantConfig.from_flat(profile_plant(plant, name))
            except ValueError as exc:
                p.add(ip, f"the plant on this profile is invalid: {exc}")
                continue
            profiles.append(name)
    runner = s.string(m.get("runner", "offline"), s.join(path, "runner"), p, RUNNERS)
    checks: list[str] = []
    raw_checks = m.get("graph_check", [])
    cp = s.join(path, "graph_check")
    if not isinstance(raw_checks, list):
        p.add(cp, f"expected a list of test/controller names, got {s.tname(raw_checks)}")
    elif raw_checks and runner == "graph":
        p.add(cp, "needs runner: offline (with runner: graph every run is on the graph)")
    else:
        for i, item in enumerate(raw_checks):
            text = s.string(item, s.join(cp, i), p)
            if text is None:
                continue
            test, _, ctrl = text.partition("/")
            if test not in tests or ctrl not in controllers:
                p.add(s.join(cp, i), f"{text!r} is not test/controller of this scenario "
                      f"(tests: {', '.join(tests)}; controllers: {', '.join(controllers)})")
            elif text in checks:
                p.add(s.join(cp, i), f"{text!r} is listed twice")
            elif ctrl in external:
                p.add(s.join(cp, i), f"{text!r}: {ctrl} is external (its law is outside the "
                      "project), so it has no offline run to check; remove it here, or use "
                      "runner: graph")
            else:
                checks.append(text)
    if runner is None or not profiles or len(profiles) != n_given:
        return None
    return HardwareTests(tuple(profiles), runner, tuple(checks))


def parse_sweep(v: object, p: s.Problems) -> SweepOptions | None:
    """Check ``sweep:`` (the file itself is read by :func:`check_sweep_file`)."""
    if v is None:
        return None
    m = s.mapping(v, "sweep", p, ("spec", "controllers"), ("spec",))
    if m is None:
        return None
    spec = s.string(m.get("spec"), "sweep.spec", p)
    ctrls: list[str] | None = None
    raw = m.get("controllers")
    if raw is not None:
        if not isinstance(raw, list) or not raw:
            p.add("sweep.controllers", f"expected a non-empty list of controller names, got "
                  f"{s.tname(raw)}")
        else:
            ctrls = []
            for i, c in enumerate(raw):
                name = s.string(c, s.join("sweep.controllers", i), p, registry.NAMES)
                if name is not None and name not in ctrls:
                    ctrls.append(name)
    if spec is None:
        return None
    return SweepOptions(spec, None if ctrls is None else tuple(ctrls))


def check_sweep_file(options: SweepOptions, scenario_path: Path | None, p: s.Problems) -> None:
    """The sweep file exists and is a valid sweep (its problems under ``sweep.spec``)."""
    from tsla_tools.errors import ScenarioError
    from tsla_tools.sweep import load_spec

    path = options.path(scenario_path)
    if not path.is_file():
        p.add("sweep.spec", f"{options.spec!r}: no such file ({path}); give a sweep file "
              "relative to the scenario, e.g. sweep_mass_length.yaml")
        return
    try:
        load_spec(path)
    except ScenarioError as exc:
        p.add("sweep.spec", f"{path} is not a valid sweep file: {exc}")


def parse_animations(v: object, p: s.Problems, controllers: Sequence[str]
                     ) -> AnimationOptions | None:
    """Check ``animations:``."""
    if v is None:
        return None
    d = AnimationOptions()
    keys = ("controller", "before", "seconds", "fps", "width", "height")
    m = s.mapping(v, "animations", p, keys)
    if m is None:
        return None
    ctrl = s.string(m.get("controller", d.controller), "animations.controller", p,
                    list(controllers))
    before = s.number(m.get("before", d.before), "animations.before", p, 0, 60, unit="s")
    seconds = s.number(m.get("seconds", d.seconds), "animations.seconds", p, 0, 60,
                       lo_open=True, unit="s")
    fps = s.number(m.get("fps", d.fps), "animations.fps", p, 0, 50, lo_open=True)
    width = s.integer(m.get("width", d.width), "animations.width", p, 64, 1920)
    height = s.integer(m.get("height", d.height), "animations.height", p, 64, 1080)
    if None in (ctrl, before, seconds, fps, width, height):
        return None
    assert ctrl is not None and before is not None and seconds is not None
    assert fps is not None and width is not None and height is not None
    return AnimationOptions(ctrl, before, seconds, fps, width, height)
