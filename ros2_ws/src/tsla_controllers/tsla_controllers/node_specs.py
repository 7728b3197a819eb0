"""Parameters of the controller nodes and the mux, declared once, the control law each
built-in controller builds from them, and the built-ins' registry records (no ROS import).

One spec per built-in controller (``lqr``, ``pi``, ``pid``, ``anfis``, ``mpc``, ``nmpc``)
plus the mux. :data:`LAWS` maps a built-in's name to the function that builds its control law from
validated parameter values; the node calls it at start-up and for every live change, so an
invalid combination (a Q that is not positive semidefinite, a model file that does not
load) is refused before it reaches the running node. :data:`BUILTINS` are their
:class:`~tsla_controllers.registry.ControllerRecord` s, which this package's ``setup.py``
registers in the entry-point group ``tsla.controllers`` like any plugin's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from tsla_controllers import registry
from tsla_controllers.base import Controller
from tsla_controllers.lqr import PAPER_Q, PAPER_R, LqrController
from tsla_controllers.mpc_spec import MPC_SPEC, build_mpc
from tsla_controllers.nmpc_spec import NMPC_SPEC, build_nmpc
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range
from tsla_plant.node_spec import MODEL_PARAMS
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:
    from tsla_controllers.batch import BatchAnfis, BatchLqr, BatchPid

DOUBLE, DOUBLES, STRING = ParamType.DOUBLE, ParamType.DOUBLE_ARRAY, ParamType.STRING
POSITIVE = Range(0.0, None, low_open=True)
DEVIATION_UNITS = "m, m/s, rad, rad/s"


def _limit(name: str) -> Param:
    return Param(name, DOUBLE, float("inf"), "output clip: |u| <= this (.inf: none)", "N",
                 range=POSITIVE, allow_inf=True)


DESCRIPTIONS = {
    "pi": "PI on the pole angle (paper Table 3 gains)",
    "pid": "PID on the pole angle (paper Table 4 gains)",
    "lqr": "LQR on the linearised model (CARE; equal to python-control lqr)",
    "anfis": "the trained ANFIS (stage 2 of TS-LA)",
    "mpc": "constrained linear MPC (OSQP): voltage and track limits; the ANFIS's teacher",
    "nmpc": NMPC_SPEC.summary,
}
"""One line per built-in controller (its record's description and its spec's summary)."""


def _spec(name: str, params: tuple[Param, ...]) -> ParamSpec:
    return ParamSpec(name, params, package=registry.PACKAGE, executable=name,
                     summary=DESCRIPTIONS[name])


LQR_SPEC = _spec("lqr", (
    *(dataclasses.replace(p, description="design model: " + p.description)
      for p in MODEL_PARAMS),
    Param("Q", DOUBLES, PAPER_Q, "state weight: 4 diagonal or 16 row-major entries "
          "(symmetric positive semidefinite)", lengths=(4, 16)),
    Param("R", DOUBLE, PAPER_R, "input weight", range=POSITIVE),
    Param("x_ref", DOUBLES, (0.0, 0.0, 0.0, 0.0),
          "reference deviation state [x, xdot, phi, phidot]", DEVIATION_UNITS, lengths=(4,)),
    _limit("force_limit"),
))


def _pid_params(gains: dict[str, float]) -> tuple[Param, ...]:
    return (
        Param("kp", DOUBLE, gains["kp"], "proportional gain", "N/rad"),
        Param("ki", DOUBLE, gains["ki"], "integral gain", "N/(rad s)"),
        Param("kd", DOUBLE, gains["kd"], "derivative gain", "N s/rad"),
        Param("n", DOUBLE, gains["n"], "derivative filter coefficient", "1/s", range=POSITIVE),
        Param("setpoint", DOUBLE, 0.0, "phi reference (0 = upright)", "rad"),
        _limit("output_limit"),
        Param("sample_time", DOUBLE, 0.005, "Ts of the very first sample (then the stamp "
              "difference)", "s", range=POSITIVE),
    )


PI_SPEC = _spec("pi", _pid_params(PAPER_PI))
PID_SPEC = _spec("pid", _pid_params(PAPER_PID))

ANFIS_SPEC = _spec("anfis", (
    Param("model", STRING, "", "path of the trained model (tsla JSON, or MATLAB .fis); "
          "loaded when set, so a file that does not load is refused", required=True,
          hint="give the trained model's path, e.g. --ros-args -p model:=results/anfis.json"),
    _limit("force_limit"),
))

CONTROLLER_SPECS: dict[str, ParamSpec] = {
    s.node: s for s in (PI_SPEC, PID_SPEC, LQR_SPEC, ANFIS_SPEC, MPC_SPEC, NMPC_SPEC)}
"""The built-in controllers' specs, in the report's order."""

MUX_SPEC = ParamSpec("mux", (
    Param("controllers", ParamType.STRING_ARRAY, tuple(CONTROLLER_SPECS),
          "controllers to listen to (controllers/<name>/cmd_force), distinct names",
          startup_only=True),
    Param("active", STRING, "lqr", f"the controller that drives the plant: one of "
          f"controllers, or {registry.MUX_NONE}; takes effect with the next sample"),
    Param("fallback", STRING, "lqr", "one of controllers: drives the plant while the active "
          "controller's commands are stale"),
    Param("command_timeout", DOUBLE, 0.05, "the active controller is stale when another one "
          "has answered a newer sample and it has not, for this long (wall time)", "s",
          range=Range(0.0, 10.0, low_open=True, high_open=True)),
    Param("blend_time", DOUBLE, 0.0, "ramp linearly from the outgoing to the incoming "
          "controller over this plant time (0: instant switch)", "s",
          range=Range(0.0, 60.0, high_open=True)),
    Param("external", ParamType.STRING_ARRAY, (), "controllers of controllers that run outside "
          "the launcher (docs/external.md); in lockstep the mux ends the run, naming it, when "
          "one is not running or never answers for external_timeout", startup_only=True),
    Param("external_timeout", DOUBLE, 5.0, "lockstep: wall time an external controller gets "
          "to publish its topic (from the mux's start) and to answer a sample (from the "
          "first)", "s", range=Range(0.0, 600.0, low_open=True)),
    Param("command_limit", DOUBLE, LIMITS.force, "commands beyond +-this are rejected as "
          "implausible (counted per controller, never forwarded)", "N",
          range=Range(0.0, 1e9, low_open=True)),
), package=registry.PACKAGE, executable="mux",
    summary="selects the controller that drives the plant; live, bumpless switching")

SPECS: tuple[ParamSpec, ...] = (*CONTROLLER_SPECS.values(), MUX_SPEC)
"""Every node spec of this package (the README generator reads it)."""


# ---------------------------------------------------------------------------- control laws
def _model(values: ParamValues) -> PendulumParams:
    return PendulumParams.from_mapping({k[len("model."):]: v for k, v in values.items()
                                        if k.startswith("model.")})


def _lqr(values: ParamValues) -> Controller:
    return LqrController(_model(values), Q=list(values["Q"]), R=values["R"],
                         x_ref=list(values["x_ref"]), force_limit=values["force_limit"])


def _pid(name: str) -> Callable[[ParamValues], Controller]:
    def build(values: ParamValues) -> Controller:
        return PidController(kp=values["kp"], ki=values["ki"], kd=values["kd"], n=values["n"],
                             setpoint=values["setpoint"], output_limit=values["output_limit"],
                             sample_time=values["sample_time"], name=name)
    return build


def _anfis(values: ParamValues) -> Controller:
    from tsla_controllers.anfis_controller import AnfisController

    return AnfisController.from_file(values["model"], values["force_limit"])


LAWS: dict[str, Callable[[ParamValues], Controller]] = {
    "lqr": _lqr, "pi": _pid("pi"), "pid": _pid("pid"), "anfis": _anfis, "mpc": build_mpc,
    "nmpc": build_nmpc}
"""Built-in name -> builds its law from validated values (raises ``ValueError``/``OSError``)."""


# ---------------------------------------------------------------------------- records
def _batched(controllers: Sequence[Controller], n: int) -> BatchLqr | BatchPid | BatchAnfis:
    from tsla_controllers.batch import batch_law

    return batch_law(list(controllers), n)


def _record(name: str, display: str, color: str | None, order: int, *,
            needs_model: bool = False, batched: bool = True,
            node: str | None = None) -> registry.ControllerRecord:
    return registry.ControllerRecord(
        name=name, display=display, description=DESCRIPTIONS[name],
        params=CONTROLLER_SPECS[name].params, factory=LAWS[name], needs_model=needs_model,
        batched=_batched if batched else None, color=color, order=order, node=node)


PI = _record("pi", "PI", "C3", 0)
PID = _record("pid", "PID", "C1", 1)
LQR = _record("lqr", "LQR", "C0", 2)
ANFIS = _record("anfis", "TS-LA", "C2", 3, needs_model=True)
MPC = _record("mpc", "MPC", "C4", 4, batched=False,
              node="tsla_controllers.nodes.mpc_node:MpcNode")
NMPC = _record("nmpc", "NMPC", "teal", 5, batched=False,
               node="tsla_controllers.nodes.nmpc_node:NmpcNode")
BUILTINS: tuple[registry.ControllerRecord, ...] = (PI, PID, LQR, ANFIS, MPC, NMPC)
"""The built-in controllers' records, in the report's order (the paper's tables: PI, PID,
then LQR and TS-LA; then MPC and NMPC). ``setup.py`` registers each as an entry point."""
DEFAULT_GRAPH: tuple[str, ...] = (LQR.name, PI.name, PID.name)
"""The controllers ``tsla up`` starts when none are named (the paper's designs that need no
model file)."""
PAPER_STUDY: tuple[str, ...] = (LQR.name, PID.name, PI.name, ANFIS.name)
"""The paper's controllers in the order of its robustness tables (the study's default set
and the rows of ``metrics.json``'s robustness record)."""
LINEAR_LOOPS: dict[str, str] = {
    LQR.name: "u = −K x on the linearised plant: L(s) = K (sI − A)⁻¹ B",
    PI.name: "u = −(Kp + Ki/s) φ: L(s) = C(s) Φ(s)/U(s)",
    PID.name: "u = −(Kp + Ki/s + Kd N s/(s + N)) φ: L(s) = C(s) Φ(s)/U(s)",
}
"""The built-ins whose law is a linear loop, and that loop broken at the plant input (the
report's stability-margins table)."""
STUDENT_PAIRS: tuple[tuple[str, str], ...] = ((ANFIS.name, LQR.name),)
"""(student, teacher) pairs of the paper: the report draws their difference where they
nearly coincide."""
DEFAULT_ACTIVE = LQR.name
"""The controller that drives a graph when none is named, and the mux's fallback when it is
in the graph."""
