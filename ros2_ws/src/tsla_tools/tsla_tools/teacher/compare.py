"""The compared controllers, the teacher and the ANFIS trained on it under the IP02 actuator:
regions, knocks, cost, speed.

Every controller is a registry record (:mod:`tsla_controllers.registry`) designed on the
scenario's plant (:func:`tsla_tools.analysis.robustness.controllers.design_factory`: its
``model.*`` are the plant's, the plant parameters it declares are the plant's under the
teacher's ``v_max``, the rest its scenario parameters or defaults); the student is the
ANFIS on the model trained on the teacher. Every trial runs the offline loop
:func:`tsla_plant.integrate.integrate` (the code path of the graph in lockstep) with the
scenario's plant, the ``dc_motor`` actuator at the teacher's ``v_max`` and the track limit
(a trip ends the trial).

Definitions (also written into the report, :data:`DEFINITIONS`):

* **recovered**: no track trip, ``|phi| < pi/2`` throughout, and over the last
  ``settle_window`` seconds ``|phi| <= settle_phi`` and ``|x| <= settle_x``;
* **region of attraction along phi (x)**: the largest ``phi_0`` (``x_0``) from rest,
  other states 0, that is recovered, by bisection (``bisection_steps`` halvings of
  ``[0, phi_max]``, of ``[0, track_limit)``); the true boundary is within one resolution
  above the value, if success is monotone along the ray (checked only at the bisection
  points);
* **largest knock**: the largest hinge-torque pulse amplitude [N m] (``knock_width``
  long, at ``knock_time``, from rest upright) that is recovered, by bisection of
  ``[0, knock_max]``;
* **cost**: ``J = sum_k (x_kᵀ Q x_k + R F_k²) T`` over the trial (Q, R the LQR's, F the
  force the actuator applied, T the tick); ``inf`` if not recovered;
* **compute time**: wall time of each control call (MPC: each OSQP solve; ticks whose
  unconstrained optimum is feasible need none) over the comparison trials that recovered;
  realtime at 1 kHz means the 99th percentile fits in 1 ms.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tsla_controllers.base import Controller
from tsla_controllers.lqr import PAPER_Q, PAPER_R
from tsla_controllers.mpc import MoveSource, MpcConfig, MpcController, SolveTiming
from tsla_controllers.mpc_spec import MPC_SPEC, mpc_config
from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import ActuatorParams
from tsla_plant.config import PlantConfig
from tsla_plant.disturbance import DisturbanceSchedule, Impulse
from tsla_plant.integrate import Trajectory, integrate
from tsla_tools.errors import ScenarioError
from tsla_tools.teacher.checks import MODEL_PREFIX, STUDENT
from tsla_tools.teacher.records import ControllerResult
from tsla_tools.teacher.scenario import Comparison, Teacher, TeacherScenario
from tsla_tools.types import Progress

LawFactory = Callable[[], Controller]
"""A no-argument callable that returns a fresh control law."""

DEFINITIONS = {
    "recovered": "no track trip, |phi| < 90 deg throughout, and over the last "
                 "{settle_window:g} s |phi| <= {settle_phi:g} rad and |x| <= {settle_x:g} m",
    "region": "largest phi_0 (x_0) from rest recovered; bisection with {bisection_steps} "
              "halvings of [0, {phi_max:g}] rad (of [0, track limit)); the boundary lies "
              "within one resolution above",
    "knock": "largest hinge-torque pulse [N m] of {knock_width:g} s at t = {knock_time:g} s "
             "from rest recovered; bisection of [0, {knock_max:g}] N m",
    "cost": "J = sum_k (x_k' Q x_k + R F_k^2) T, Q = diag(1200, 0, 100, 0), R = 1, F the "
            "applied force; cases: phi_0 = {cost_phi:g} rad from rest, and a {cost_knock:g} "
            "N m knock; inf if not recovered",
    "compute": "wall time per control call (MPC: per OSQP solve; the ticks whose "
               "unconstrained optimum is feasible need none) over the comparison trials that "
               "recovered; realtime at 1 kHz = p99 <= 1 ms",
}


def definitions(c: Comparison) -> dict[str, str]:
    """:data:`DEFINITIONS` with the scenario's numbers filled in."""
    values = {**c.__dict__, "cost_phi": c.cost_initial[2]}
    return {k: v.format(**values) for k, v in DEFINITIONS.items()}


class Timed:
    """Wraps a control law and times every ``compute`` call (wall clock)."""

    def __init__(self, law: Controller) -> None:
        self.law = law
        self.times: list[float] = []

    def compute(self, t: float, state: FloatArray) -> float:
        start = time.perf_counter()
        u = self.law.compute(t, state)
        self.times.append(time.perf_counter() - start)
        return float(u)


@dataclass
class Setup:
    """Plant, actuator and controller factories of one teacher (voltage limit); ``mpc`` is
    the scenario's MPC on this plant, the reference of the data's coverage."""

    scenario: TeacherScenario
    teacher: Teacher
    plant: PlantConfig
    mpc: MpcConfig
    factories: dict[str, LawFactory]

    @property
    def actuator(self) -> ActuatorParams:
        return self.plant.actuator


def plant_of(scenario: TeacherScenario, teacher: Teacher) -> PlantConfig:
    """The plant under ``teacher``'s amplifier limit."""
    return PlantConfig.from_flat(dict(scenario.plant_params(teacher)))


def law_factory(scenario: TeacherScenario, teacher: Teacher, name: str,
                own: dict[str, object] | None = None, where: str = "") -> LawFactory:
    """Registered controller ``name`` designed on ``teacher``'s plant, with the scenario's
    parameters of it (:meth:`~.scenario.TeacherScenario.controller_params`) and ``own``.

    Raises
    ------
    ScenarioError
        Naming ``where`` for a parameter or a law the controller refuses.
    """
    from tsla_tools.analysis.robustness.controllers import design_factory
    from tsla_tools.errors import StudyError

    plant = plant_of(scenario, teacher)
    params = scenario.controller_params(name, teacher, own)
    opts = {k: v for k, v in params.items() if not k.startswith(MODEL_PREFIX)}
    try:
        return design_factory(name, plant.model, rate_hz=plant.rate_hz, options=opts,
                              where=where or f"{scenario.source}: {teacher.name}: {name}")
    except StudyError as exc:
        raise ScenarioError(str(exc)) from None


def teacher_factory(scenario: TeacherScenario, teacher: Teacher) -> LawFactory:
    """The teaching controller of ``teacher`` (its ``controller`` and ``params``)."""
    return law_factory(scenario, teacher, teacher.controller, dict(teacher.params),
                       f"{scenario.source}: teachers {teacher.name}: {teacher.controller}")


def reference_mpc(scenario: TeacherScenario, teacher: Teacher) -> MpcConfig:
    """The scenario's MPC under ``teacher``'s limit (its band is the amplifier's force
    limit, its discrete LQR the reference of the coverage)."""
    return mpc_config(MPC_SPEC.validate(scenario.mpc_params(teacher)))


def setup(scenario: TeacherScenario, teacher: Teacher, model: Path | None) -> Setup:
    """Factories of the compared controllers (``comparison.controllers``), the teacher and,
    with ``model``, the student, in :meth:`~.scenario.TeacherScenario.compared` order."""
    factories: dict[str, LawFactory] = {}
    for name in scenario.compared(teacher):
        if name == teacher.controller:
            factories[name] = teacher_factory(scenario, teacher)
        elif name == STUDENT:
            if model is not None:
                from tsla_tools.teacher.student import load_student

                student = load_student(model, teacher)
                factories[name] = _same(student)
        else:
            factories[name] = law_factory(scenario, teacher, name,
                                          dict(scenario.comparison.options.get(name, {})))
    return Setup(scenario, teacher, plant_of(scenario, teacher),
                 reference_mpc(scenario, teacher), factories)


def _same(law: Controller) -> LawFactory:
    """A factory that gives ``law`` itself every time (the student: one loaded model)."""
    return lambda: law


def trial(s: Setup, law: Controller | Timed, initial: Sequence[float], knock: float = 0.0
          ) -> Trajectory:
    """One offline trial from the deviation ``initial`` with an optional hinge knock [N m]."""
    c = s.scenario.comparison
    x, xd, phi, phid = initial
    dist = None
    if knock:
        dist = DisturbanceSchedule([Impulse(knock, c.knock_width, c.knock_target,
                                            c.knock_time)]).value
    return integrate(c.duration, s.plant.model, (x, xd, math.pi + phi, phid), law, dist,
                     s.actuator, rate_hz=s.plant.rate_hz, substeps=s.plant.substeps,
                     track_limit=s.plant.track_limit, stop_on_trip=True)


def recovered(tr: Trajectory, c: Comparison) -> bool:
    """The definition in the module docstring."""
    if tr.tripped_at is not None:
        return False
    dev = tr.deviation
    if not np.all(np.isfinite(dev)) or np.max(np.abs(dev[:, 2])) >= math.pi / 2:
        return False
    tail = dev[tr.t >= tr.t[-1] - c.settle_window]
    return bool(np.max(np.abs(tail[:, 2])) <= c.settle_phi
                and np.max(np.abs(tail[:, 0])) <= c.settle_x)


def cost(tr: Trajectory, rate_hz: float) -> float:
    """``J = sum_k (x_kᵀ Q x_k + R F_k²) T`` with the paper's Q, R and the applied force."""
    dev = tr.deviation[:-1]
    q = np.asarray(PAPER_Q)
    return float(np.sum(dev**2 @ q + PAPER_R * tr.applied**2) / rate_hz)


def bisect(ok: Callable[[float], bool], hi: float, steps: int) -> float:
    """Largest value in ``[0, hi]`` with ``ok`` true, by ``steps`` halvings (0 if none)."""
    lo = 0.0
    if ok(hi):
        return hi
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def evaluate(s: Setup, name: str, progress: Progress | None = None
             ) -> ControllerResult:
    """Region along phi and x, largest knock, costs and compute time of one controller."""
    c = s.scenario.comparison
    law = s.factories[name]()
    times: list[float] = []
    fallbacks = 0

    def attempt(initial: Sequence[float], knock: float = 0.0) -> tuple[bool, Trajectory]:
        """One trial; its control-call times count only if it recovered (a lost state's
        solves, up to the iteration limit, say nothing about the loop that works)."""
        nonlocal fallbacks
        if isinstance(law, MpcController):
            law.reset()
            before = law.counts[MoveSource.FALLBACK]
            tr = trial(s, law, initial, knock)
            spent = law.drain_solve_times()
            fallbacks += law.counts[MoveSource.FALLBACK] - before
        else:
            timed = Timed(law)
            tr = trial(s, timed, initial, knock)
            spent = timed.times
        ok = recovered(tr, c)
        if ok:
            times.extend(spent)
        return ok, tr

    x_hi = s.plant.track_limit if math.isfinite(s.plant.track_limit) else 3.0
    x_hi *= 1.0 - 1e-6
    roa_phi = bisect(lambda p: attempt((0.0, 0.0, p, 0.0))[0], c.phi_max, c.bisection_steps)
    if progress:
        progress(f"      {name}: region along phi {roa_phi:.4f} rad")
    roa_x = bisect(lambda x: attempt((x, 0.0, 0.0, 0.0))[0], x_hi, c.bisection_steps)
    if progress:
        progress(f"      {name}: region along x {roa_x:.4f} m")
    knock = bisect(lambda k: attempt((0.0, 0.0, 0.0, 0.0), k)[0], c.knock_max,
                   c.bisection_steps)
    if progress:
        progress(f"      {name}: largest knock {knock:.4f} N m")
    ok_i, tr_i = attempt(c.cost_initial)
    ok_k, tr_k = attempt((0.0, 0.0, 0.0, 0.0), c.cost_knock)
    rate = s.plant.rate_hz
    return ControllerResult(
        name, roa_phi, roa_x, knock,
        cost(tr_i, rate) if ok_i else math.inf,
        cost(tr_k, rate) if ok_k else math.inf,
        SolveTiming.of(times), fallbacks)
