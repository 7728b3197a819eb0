"""The scenario as typed records (:class:`Scenario`, its parts in :mod:`.scenario_parts`),
read from YAML with :func:`parse_scenario` (see ``scenarios/paper.yaml`` for every field).

A scenario is validated completely before any node starts: every problem is reported at
once with its key path. ``Scenario.to_dict()`` (defaults filled in) is the ``scenario``
entry of ``metrics.json``; :func:`Scenario.from_dict` reads it back through the same
checks. Names that become paths (stage names, test names) are safe folder names.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

from tsla_msgs_py.formats import JsonObject, JsonValue
from tsla_tools.analysis.records import MetricOptions
from tsla_tools.experiment import beyond as b
from tsla_tools.experiment import scenario_schema as sch
from tsla_tools.experiment import schema as s
from tsla_tools.experiment.beyond import AnimationOptions, HardwareTests, SweepOptions
from tsla_tools.experiment.scenario_controllers import parse_controllers, parse_external
from tsla_tools.experiment.scenario_parts import (
    RESPONSE,
    STUDENT,
    ImpulseTest,
    NodeParams,
    NoiseTest,
    ResponseTest,
    RobustnessOptions,
    RunPlan,
    Stage1Run,
    TrainingOptions,
    run_name,
)
from tsla_tools.experiment.scenario_plant import parse_plant
from tsla_tools.types import PlantValue

SCHEMA = "tsla-scenario/1"
"""Version of :meth:`Scenario.to_dict`."""
TOP_KEYS = ("name", "description", "plant", "controllers", "stage1", "training", "tests",
            "metrics", "robustness", "hardware_tests", "sweep", "animations", "external")
"""The keys of a scenario document."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see ``scenarios/paper.yaml`` for every field)."""

    name: str
    controllers: tuple[str, ...]
    stage1: tuple[Stage1Run, ...]
    tests_impulse: ImpulseTest | None
    tests_noise: NoiseTest | None
    plant: dict[str, PlantValue] = field(default_factory=dict)
    training: TrainingOptions = field(default_factory=TrainingOptions)
    metrics: MetricOptions = field(default_factory=MetricOptions)
    robustness: RobustnessOptions = field(default_factory=RobustnessOptions)
    description: str = ""
    path: Path | None = field(default=None, compare=False)
    hardware_tests: HardwareTests | None = None
    sweep: SweepOptions | None = None
    animations: AnimationOptions | None = None
    tests_response: ResponseTest | None = None
    external: tuple[str, ...] = ()
    """Controllers run by a node of the user's own (``external:``, docs/external.md): the
    graph runs do not start them, and the stages that need the law itself skip them."""

    @property
    def trains(self) -> bool:
        """Whether the experiment trains the ANFIS (stage 1 and training run)."""
        return STUDENT in self.controllers

    def with_law(self) -> tuple[str, ...]:
        """The controllers whose law is in the project (not :attr:`external`), for the
        stages that compute it offline."""
        return tuple(c for c in self.controllers if c not in self.external)

    def upright_bands(self) -> dict[str, float]:
        """Test name -> the band of ``time_to_upright_s`` [deg] (the response test's)."""
        r = self.tests_response
        return {} if r is None else {RESPONSE: r.upright_band_deg}

    def test_runs(self) -> tuple[RunPlan, ...]:
        """Every test run: ``impulse_<magnitude>`` per magnitude, then ``noise``, then
        ``response``."""
        out: list[RunPlan] = []
        imp = self.tests_impulse
        if imp is not None:
            for mag in imp.magnitudes:
                params: NodeParams = {"impulse.target": imp.target,
                                      "impulse.magnitude": float(mag) * float(imp.unit),
                                      "impulse.width": imp.width,
                                      "impulse.times": [imp.time], "noise.enabled": False}
                out.append(RunPlan(run_name("impulse", mag), params, imp.duration))
        noise = self.tests_noise
        if noise is not None:
            params = {"noise.enabled": True, "noise.target": noise.target,
                      "noise.power": noise.power, "noise.ts": noise.ts,
                      "noise.seed": noise.seed, "noise.start": 0.0, "impulse.times": [-1.0]}
            out.append(RunPlan("noise", params, noise.duration))
        resp = self.tests_response
        if resp is not None:
            quiet: NodeParams = {"noise.enabled": False, "impulse.times": [-1.0]}
            out.append(RunPlan(RESPONSE, quiet, resp.duration))
        return tuple(out)

    def to_dict(self) -> JsonObject:
        plant: dict[str, JsonValue] = {k: (list(v) if isinstance(v, list) else v)
                                       for k, v in self.plant.items()}
        tests: JsonObject = {"impulse": (None if self.tests_impulse is None
                                         else self.tests_impulse.to_dict()),
                             "noise": (None if self.tests_noise is None
                                       else self.tests_noise.to_dict())}
        if self.tests_response is not None:  # the keys of a scenario without one unchanged
            tests["response"] = self.tests_response.to_dict()
        out: JsonObject = {"schema": SCHEMA, "name": self.name, "description": self.description,
                "plant": plant, "controllers": list(self.controllers),
                "stage1": [r.to_dict() for r in self.stage1],
                "training": self.training.to_dict(), "tests": tests,
                "metrics": self.metrics.to_dict(), "robustness": self.robustness.to_dict(),
                "hardware_tests": (None if self.hardware_tests is None
                                   else self.hardware_tests.to_dict()),
                "sweep": None if self.sweep is None else self.sweep.to_dict(),
                "animations": None if self.animations is None else self.animations.to_dict()}
        if self.external:  # the keys of a scenario without one unchanged
            out["external"] = list(self.external)
        return out

    @classmethod
    def from_dict(cls, data: object, source: str = "<scenario>") -> Scenario:
        """Read :meth:`to_dict` back (the same checks as a YAML file)."""
        return parse_scenario(data, source, schema=SCHEMA)


def parse_scenario(data: object, source: str, schema: str | None = None) -> Scenario:
    """Check a decoded scenario document; every problem at once (module docstring).

    ``schema`` (for ``metrics.json``'s copy) requires and skips a ``schema`` key.

    Raises
    ------
    SchemaError
        Listing every problem as ``key.path: message``.
    """
    p = s.Problems()
    keys = TOP_KEYS + (("schema",) if schema else ())
    top = s.mapping(data, "", p, keys, ("controllers", "tests"))
    if top is None:
        p.raise_if_any(source)
        raise AssertionError("unreachable")
    if schema is not None and top.get("schema") != schema:
        p.add("schema", f"{top.get('schema')!r} is not supported; this program reads {schema!r}")
    name = s.string(top.get("name", "scenario"), "name", p)
    description = s.string(top.get("description", ""), "description", p)
    plant = parse_plant(top.get("plant"), p)
    raw_ctrls = top.get("controllers")
    external = parse_external(top.get("external"), raw_ctrls, p)
    controllers = parse_controllers(raw_ctrls, p, external) if "controllers" in top else ()
    valid = isinstance(raw_ctrls, list) and len(controllers) == len(raw_ctrls) > 0
    stage1 = sch.parse_stage1(top.get("stage1"), p, STUDENT in controllers if valid else None)
    training = sch.parse_training(top.get("training"), p)
    imp = noise = None
    response: ResponseTest | None = None
    if "tests" in top:
        tests = s.mapping(top["tests"], "tests", p, ("impulse", "noise", RESPONSE))
        if tests is not None:
            imp = (sch.parse_impulse_test(tests["impulse"], p)
                   if tests.get("impulse") is not None else None)
            noise = (sch.parse_noise_test(tests["noise"], p)
                     if tests.get("noise") is not None else None)
            response = (sch.parse_response_test(tests[RESPONSE], p)
                        if tests.get(RESPONSE) is not None else None)
            if all(tests.get(k) is None for k in ("impulse", "noise", RESPONSE)):
                p.add("tests", f"needs an impulse, a noise or a {RESPONSE} test")
    metrics = sch.parse_metrics(top.get("metrics"), p)
    robustness = sch.parse_robustness(top.get("robustness"), p, imp)
    tests_names = [run_name("impulse", x) for x in (imp.magnitudes if imp else ())]
    tests_names += ["noise"] if noise is not None else []
    tests_names += [RESPONSE] if response is not None else []
    hw = b.parse_hardware_tests(top.get("hardware_tests"), p, plant, tests_names, controllers,
                                external)
    sweep = b.parse_sweep(top.get("sweep"), p)
    if sweep is not None and sweep.controllers and STUDENT in sweep.controllers \
            and STUDENT not in controllers:
        p.add("sweep.controllers", f"{STUDENT!r} is trained only when it is among the "
              f"scenario's controllers: add it there, or remove it here")
    anim = b.parse_animations(top.get("animations"), p, controllers)
    p.raise_if_any(source)
    assert name is not None and description is not None
    return Scenario(name=name, controllers=controllers, stage1=tuple(stage1),
                    tests_impulse=imp, tests_noise=noise, plant=plant, training=training,
                    metrics=metrics, robustness=robustness, description=description,
                    hardware_tests=hw, sweep=sweep, animations=anim,
                    tests_response=response, external=external)


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate a scenario YAML file (bounded reader, every problem at once).

    ``path`` may also name a file of the repository's ``scenarios/`` folder without its
    suffix (``paper``).

    Raises
    ------
    ScenarioError
        Naming the file and every problem with its key path (a :class:`SchemaError`), or
        a file that cannot be read (missing, too big, not YAML).
    """
    from tsla_tools.errors import ScenarioError, YamlError
    from tsla_tools.yamlio import load

    p = Path(path)
    if not p.is_file():
        alt = Path(__file__).resolve().parents[5] / "scenarios" / f"{path}.yaml"
        if alt.is_file():
            p = alt
        else:
            raise ScenarioError(f"scenario {path} not found (give a YAML file, e.g. "
                                "scenarios/paper.yaml)")
    try:
        data = load(p, "scenario")
    except YamlError as exc:
        raise ScenarioError(str(exc)) from None
    scenario = dataclasses.replace(parse_scenario(data, f"scenario {p}"), path=p)
    if scenario.sweep is not None:  # the sweep file, relative to this one, is valid too
        problems = s.Problems()
        b.check_sweep_file(scenario.sweep, p, problems)
        problems.raise_if_any(f"scenario {p}")
    return scenario
