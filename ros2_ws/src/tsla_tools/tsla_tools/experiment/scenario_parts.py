"""The parts of a scenario below :class:`.scenario.Scenario`: the stage-1 runs, the training
options, the tests, the robustness options, and the parameters of a node (a plant
parameter's value is :data:`tsla_tools.types.PlantValue`). Plain records;
:mod:`.scenario_schema` reads each from its section and :mod:`.scenario` assembles them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tsla_tools.analysis.robustness.cases import ImpulseSpec
from tsla_tools.analysis.strict_json import JsonObject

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


def run_name(family: str, magnitude: float) -> str:
    """``impulse_10`` for magnitude 10 (``{:g}``)."""
    return f"{family}_{magnitude:g}"
