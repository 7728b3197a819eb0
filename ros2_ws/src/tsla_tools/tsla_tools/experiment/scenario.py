"""The scenario as typed records (:class:`Scenario`), read from YAML with
:func:`.scenario_schema.parse_scenario` (see ``scenarios/paper.yaml`` for every field).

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
from typing import TYPE_CHECKING

from tsla_tools.analysis.records import MetricOptions
from tsla_tools.analysis.robustness.cases import ImpulseSpec
from tsla_tools.analysis.strict_json import JsonObject, JsonValue

if TYPE_CHECKING:
    from tsla_tools.experiment.beyond import AnimationOptions, HardwareTests, SweepOptions

SCHEMA = "tsla-scenario/1"
"""Version of :meth:`Scenario.to_dict`."""

PlantValue = float | int | bool | str | list[float]
"""A plant-node parameter value (flat ROS names, :meth:`PlantConfig.from_flat`)."""
NodeParams = dict[str, float | int | bool | str | list[float]]
"""Parameters of a node (flat ROS names)."""


@dataclass(frozen=True)
class StageImpulse:
    """Knocks of a stage-1 run: the disturbance node's ``impulse.*`` parameters."""

    target: str
    magnitude: float
    width: float
    times: tuple[float, ...]

    def node_params(self) -> NodeParams:
        return {"impulse.target": self.target, "impulse.magnitude": self.magnitude,
                "impulse.width": self.width, "impulse.times": list(self.times)}

    def to_dict(self) -> JsonObject:
        return {"target": self.target, "magnitude": self.magnitude, "width": self.width,
                "times": list(self.times)}


@dataclass(frozen=True)
class StageNoise:
    """Band-limited white noise of a stage-1 run: the node's ``noise.*`` parameters."""

    target: str
    power: float
    ts: float
    seed: int
    enabled: bool = True
    start: float = 0.0
    stop: float | None = None

    def node_params(self) -> NodeParams:
        out: NodeParams = {"noise.enabled": self.enabled, "noise.target": self.target,
                           "noise.power": self.power, "noise.ts": self.ts,
                           "noise.seed": self.seed, "noise.start": self.start}
        if self.stop is not None:
            out["noise.stop"] = self.stop
        return out

    def to_dict(self) -> JsonObject:
        return {"target": self.target, "power": self.power, "ts": self.ts, "seed": self.seed,
                "enabled": self.enabled, "start": self.start, "stop": self.stop}


@dataclass(frozen=True)
class Stage1Run:
    """One recorded LQR run of stage 1 (``stage1/<name>/``)."""

    name: str
    duration: float
    impulse: StageImpulse | None = None
    noise: StageNoise | None = None

    def disturbance_params(self) -> NodeParams:
        out: NodeParams = {}
        if self.impulse is not None:
            out.update(self.impulse.node_params())
        if self.noise is not None:
            out.update(self.noise.node_params())
        return out

    def to_dict(self) -> JsonObject:
        return {"name": self.name, "duration": self.duration,
                "impulse": None if self.impulse is None else self.impulse.to_dict(),
                "noise": None if self.noise is None else self.noise.to_dict()}


@dataclass(frozen=True)
class TrainingOptions:
    """Stage 2 (``training:``): the ANFIS structure, the draw and MATLAB's options."""

    epochs: int = 50
    mfs: int = 2
    mf: str = "gbellmf"
    method: str = "hybrid"
    train: int = 500
    check: int = 91
    seed: int = 0
    error_tolerance_percent: float = 0.0

    def to_dict(self) -> JsonObject:
        return {"epochs": self.epochs, "mfs": self.mfs, "mf": self.mf, "method": self.method,
                "train": self.train, "check": self.check, "seed": self.seed,
                "error_tolerance_percent": self.error_tolerance_percent}


@dataclass(frozen=True)
class ImpulseTest:
    """The impulse test (``tests.impulse``): one run per magnitude constant."""

    target: str
    time: float
    width: float
    magnitudes: tuple[float, ...]
    unit: float
    duration: float

    def to_dict(self) -> JsonObject:
        return {"target": self.target, "time": self.time, "width": self.width,
                "magnitudes": list(self.magnitudes), "unit": self.unit,
                "duration": self.duration}


@dataclass(frozen=True)
class NoiseTest:
    """The white-noise test (``tests.noise``), noise from t = 0."""

    target: str
    power: float
    ts: float
    seed: int
    duration: float

    def to_dict(self) -> JsonObject:
        return {"target": self.target, "power": self.power, "ts": self.ts, "seed": self.seed,
                "duration": self.duration}


@dataclass(frozen=True)
class ResponseTest:
    """The undisturbed response (``tests.response``): the loop from the plant's
    ``initial_state`` with no disturbance, e.g. a swing-up from hanging.

    ``upright_band_deg`` [deg] is the band of ``time_to_upright_s`` (the first time after
    which |phi| stays below it to the end of the run).
    """

    duration: float
    upright_band_deg: float = 15.0

    def to_dict(self) -> JsonObject:
        return {"duration": self.duration, "upright_band_deg": self.upright_band_deg}


RESPONSE = "response"
"""The run name (a folder) of the undisturbed response test."""
STUDENT = "anfis"
"""The controller the experiment trains (stage 1 and training run only when it is listed)."""


@dataclass(frozen=True)
class RunPlan:
    """One test run of every controller: its name (a folder), node parameters, duration."""

    name: str
    disturbance: NodeParams
    duration: float


@dataclass(frozen=True)
class RobustnessOptions:
    """The robustness study (``robustness:``): its knock, run length and graph re-runs."""

    enabled: bool = True
    duration: float = 10.0
    impulse: ImpulseSpec = field(default_factory=ImpulseSpec)
    graph_check: int = 3

    def to_dict(self) -> JsonObject:
        return {"enabled": self.enabled, "duration": self.duration,
                "impulse": self.impulse.to_dict(), "graph_check": self.graph_check}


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
        from tsla_tools.experiment.scenario_schema import parse_scenario

        return parse_scenario(data, source, schema=SCHEMA)


def run_name(family: str, magnitude: float) -> str:
    """``impulse_10`` for magnitude 10 (``{:g}``)."""
    return f"{family}_{magnitude:g}"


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
    from tsla_tools.experiment.scenario_schema import parse_scenario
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
        from tsla_tools.experiment.beyond import check_sweep_file
        from tsla_tools.experiment.schema import Problems

        problems = Problems()
        check_sweep_file(scenario.sweep, p, problems)
        problems.raise_if_any(f"scenario {p}")
    return scenario
