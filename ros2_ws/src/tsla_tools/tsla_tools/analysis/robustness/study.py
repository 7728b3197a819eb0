r"""Running the study: every controller on every case through one knock, on the offline core.

Each (case, controller) pair runs on :func:`tsla_plant.integrate.integrate` (the same code
path as the ROS graph in lockstep mode) from upright at rest and is classified with
:func:`tsla_tools.analysis.metrics.compute_metrics`.

* **Track limit** (hardware-like safety stop, default ±1 m). Each run is integrated once
  with an unlimited track; the trip instant is the first sample with ``|x| > limit``,
  which is exactly when :class:`tsla_plant.simulator.PlantSim` would disable the
  amplifier, and the trajectory up to that sample is identical to a run with the limit
  and ``stop_on_trip`` (tested). This gives two verdicts from one run:

  - ``verdict`` (hardware-like, the headline): the first failure wins: ``diverged`` if
    ``|phi|`` exceeded the divergence limit (90 deg) before any trip, ``tripped`` if the
    cart left the track first, else ``stable``. Its metrics are those of the samples up to
    the trip (if any).
  - ``pole_verdict`` (unlimited track): did the pole alone stay up for the whole run? Its
    metrics (``pole_metrics``) are those of the full run. A controller of the angle only
    (PI, PID) can keep the pole up while the cart drifts away; this separates the two.

* **Command signal for the metrics**: the command applied over each tick (after the
  delay), held at the last sample so that it has one value per state sample.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np

from tsla_controllers.base import Controller, output_stage
from tsla_msgs_py.types import BoolArray, FloatArray
from tsla_plant.errors import ParameterError
from tsla_plant.integrate import Trajectory, integrate
from tsla_plant.params import PendulumParams
from tsla_tools.analysis.metrics import compute_metrics
from tsla_tools.analysis.records import ResponseMetrics, Verdict
from tsla_tools.analysis.robustness.cases import (
    DEFAULT_CASES,
    DEFAULT_DURATION,
    DEFAULT_IMPULSE,
    DEFAULT_RATE_HZ,
    DEFAULT_SUBSTEPS,
    DEFAULT_TRACK_LIMIT,
    DIVERGE_DEG,
    RUNAWAY_LIMIT_M,
    Case,
    ImpulseSpec,
)
from tsla_tools.analysis.robustness.controllers import (
    ControllerFactory,
    Controllers,
    ModelSource,
    fresh,
    study_controllers,
)
from tsla_tools.analysis.robustness.results import ERROR, RunResult, StudyResult
from tsla_tools.errors import MetricsError, StudyError

ProgressCallback = Callable[[str, str, str], None]
"""``progress(case_name, controller_name, verdict)`` after every run."""


class _FiniteGuard:
    """Pass commands through; a non-finite one becomes 0 N (amplifier off) and is noted, and
    one beyond the graph's bound becomes 0 N (:func:`tsla_controllers.base.output_stage`)."""

    def __init__(self, ctrl: Controller) -> None:
        self.ctrl = ctrl
        self.first_bad: float | None = None

    def compute(self, t: float, state: FloatArray) -> float:
        u = float(self.ctrl.compute(t, state))
        if math.isfinite(u):
            return output_stage(u)  # beyond the graph's bound: 0 N, as the node answers
        if self.first_bad is None:
            self.first_bad = float(t)
        return 0.0


def simulate_case(case: Case, controller: ControllerFactory | Controller | _FiniteGuard, *,
                  impulse: ImpulseSpec = DEFAULT_IMPULSE, duration: float = DEFAULT_DURATION,
                  rate_hz: float = DEFAULT_RATE_HZ, substeps: int = DEFAULT_SUBSTEPS,
                  track_limit: float = math.inf, stop_on_trip: bool = False) -> Trajectory:
    """The raw trajectory of one controller on one case (the run :func:`run_case` rates).

    Upright at rest, the case's plant, actuator, sensors and delay, the impulse's
    disturbance; the plant's own track limit (default none; the study uses its runaway
    guard here). ``states`` are the true states (``measured`` what the controller saw).
    """
    ctrl = controller if isinstance(controller, _FiniteGuard) else fresh(controller)
    return integrate(duration, case.pendulum, controller=ctrl,
                     disturbance=impulse.schedule().value, actuator=case.actuator,
                     rate_hz=rate_hz, substeps=substeps, delay_ticks=case.delay_ticks,
                     track_limit=track_limit, stop_on_trip=stop_on_trip,
                     sensors=case.sensors)


def _first_index(mask: BoolArray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _metrics(t: FloatArray, dev: FloatArray, u: FloatArray, t0: float, *,
             tripped: bool) -> ResponseMetrics:
    try:
        return compute_metrics(t, dev, u, t0, tripped=tripped, diverge_deg=DIVERGE_DEG)
    except MetricsError:  # fewer than 2 samples after t0 (a failure before the knock)
        return ResponseMetrics.failed(Verdict.TRIPPED if tripped else Verdict.DIVERGED, t0)


def run_case(case: Case, controller: ControllerFactory | Controller, *,
             impulse: ImpulseSpec = DEFAULT_IMPULSE, duration: float = DEFAULT_DURATION,
             rate_hz: float = DEFAULT_RATE_HZ, substeps: int = DEFAULT_SUBSTEPS,
             track_limit: float = DEFAULT_TRACK_LIMIT,
             controller_name: str = "controller") -> RunResult:
    """Run and classify one controller on one case (see the module docstring).

    The run is integrated on an unlimited track, except for a runaway guard: it stops when
    ``|x|`` passes :data:`RUNAWAY_LIMIT_M` (or 10 × ``track_limit`` if larger), which then
    counts as a divergence of the pole run (an unbounded state). A non-finite command
    (an ANFIS evaluated where all its memberships vanish, say) is replaced by 0 N and
    counts as a divergence at that time.
    """
    t0 = float(impulse.time)
    started = time.perf_counter()
    guard = _FiniteGuard(fresh(controller))
    runaway_limit = (max(RUNAWAY_LIMIT_M, 10.0 * track_limit) if math.isfinite(track_limit)
                     else RUNAWAY_LIMIT_M)
    try:
        traj = simulate_case(case, guard, impulse=impulse, duration=duration,
                             rate_hz=rate_hz, substeps=substeps, track_limit=runaway_limit,
                             stop_on_trip=True)
    except (ParameterError, ArithmeticError, ValueError) as exc:
        return RunResult(case.name, controller_name, ERROR, None, None, ERROR, None, None,
                         time.perf_counter() - started, f"{type(exc).__name__}: {exc}")
    t = traj.t
    dev = traj.deviation
    cmd = traj.commands
    u = np.append(cmd, cmd[-1] if cmd.size else 0.0)
    # failure instants are searched over the whole run (a trip before the knock counts)
    k_trip = _first_index(np.abs(traj.states[:, 0]) > track_limit)
    bad = ~np.isfinite(dev).all(axis=1) | (np.abs(dev[:, 2]) > math.radians(DIVERGE_DEG))
    if guard.first_bad is not None:
        bad |= t >= guard.first_bad - 1e-12
    if traj.tripped_at is not None:  # the runaway guard stopped the run
        bad[-1] = True
    k_div = _first_index(bad)
    tripped_at = None if k_trip is None else float(t[k_trip])
    pole = _metrics(t, dev, u, t0, tripped=False)
    if k_div is not None and pole.verdict != Verdict.DIVERGED:
        # runaway or non-finite command
        pole = dataclasses.replace(pole, verdict=Verdict.DIVERGED, settling_time_s=math.inf)
    failure: float | None
    if k_trip is not None and (k_div is None or k_trip < k_div):
        verdict, failure, end = Verdict.TRIPPED, float(t[k_trip]), k_trip + 1
    elif k_div is not None:
        verdict, failure, end = Verdict.DIVERGED, float(t[k_div]), k_div + 1
    else:
        verdict, failure, end = Verdict.STABLE, None, len(t)
    if end == len(t) and verdict == pole.verdict:
        metrics = pole
    else:
        # as a run stopped at that sample: its last command is held at the last sample
        u_end = np.append(cmd[:end - 1], cmd[end - 2] if end >= 2 else 0.0)
        metrics = _metrics(t[:end], dev[:end], u_end, t0, tripped=verdict == Verdict.TRIPPED)
    metrics = dataclasses.replace(metrics, verdict=verdict)
    if verdict == Verdict.DIVERGED:
        metrics = dataclasses.replace(metrics, settling_time_s=math.inf)
    note = (None if guard.first_bad is None
            else f"non-finite command at t = {guard.first_bad:g} s (replaced by 0 N)")
    return RunResult(case=case.name, controller=controller_name, verdict=verdict.value,
                     failure_time_s=failure, tripped_at=tripped_at,
                     pole_verdict=pole.verdict.value, metrics=metrics, pole_metrics=pole,
                     elapsed_s=time.perf_counter() - started, error=note)


def run_study(controllers: Controllers | Sequence[str],
              cases: Iterable[Case] = DEFAULT_CASES,
              impulse: ImpulseSpec = DEFAULT_IMPULSE, duration: float = DEFAULT_DURATION,
              progress: ProgressCallback | None = None, *, rate_hz: float = DEFAULT_RATE_HZ,
              substeps: int = DEFAULT_SUBSTEPS,
              track_limit: float = DEFAULT_TRACK_LIMIT,
              anfis: ModelSource | None = None,
              nominal: PendulumParams | None = None) -> StudyResult:
    """Run every controller on every case through the same impulse test.

    Parameters
    ----------
    controllers : mapping name -> factory, or sequence of str
        No-argument callables returning a fresh controller (designed on the nominal
        plant), e.g. :func:`.controllers.default_controllers`. A controller instance is
        accepted too and ``reset()`` before each run. Or registered controller names,
        built by :func:`.controllers.study_controllers` on ``nominal`` at ``rate_hz``
        (an unknown name is refused with the nearest known one).
    cases : iterable of Case
        Default :data:`.cases.DEFAULT_CASES`.
    impulse : ImpulseSpec
        The knock (default: 0.3 N m x 0.1 s on the pole at t = 1 s); the metrics window
        starts at its onset.
    duration : float
        Length of each run [s].
    progress : callable, optional
        ``progress(case, controller, verdict)`` after each run.
    rate_hz, substeps : control rate [Hz] and RK4 steps per tick.
    track_limit : float
        Hardware-like track limit [m] (``inf``: none, then ``verdict == pole_verdict``).
    anfis : model object or path, optional
        With names: the trained model of the controllers that need one (the ANFIS).
    nominal : PendulumParams, optional
        With names: the design model (default: the nominal plant).
    """
    if not isinstance(controllers, Mapping):
        controllers = study_controllers(controllers, anfis, nominal, rate_hz=rate_hz)
    case_list = tuple(cases)
    if not case_list:
        raise StudyError("cases is empty: give at least one Case")
    names = [c.name for c in case_list]
    if len(set(names)) != len(names):
        raise StudyError(f"case names must be unique, got {names}")
    if not controllers:
        raise StudyError("controllers is empty: give at least one name -> factory")
    if not (math.isfinite(duration) and duration > 0):
        raise StudyError(f"duration={duration!r} is invalid: use a number of seconds > 0")
    if not track_limit > 0:
        raise StudyError(f"track_limit={track_limit!r} is invalid: use > 0 (inf: none)")
    if not 0 <= impulse.time < duration:
        raise StudyError(f"the impulse onset t0={impulse.time!r} s must lie within the run "
                         f"[0, {duration!r}) s")
    started = time.perf_counter()
    runs: list[RunResult] = []
    for case in case_list:
        for name, factory in controllers.items():
            r = run_case(case, factory, impulse=impulse, duration=duration, rate_hz=rate_hz,
                         substeps=substeps, track_limit=track_limit, controller_name=name)
            runs.append(r)
            if progress is not None:
                progress(case.name, name, r.verdict)
    return StudyResult(cases=case_list, controllers=tuple(controllers), runs=tuple(runs),
                       impulse=impulse, duration=float(duration), rate_hz=float(rate_hz),
                       substeps=int(substeps), track_limit=float(track_limit),
                       elapsed_s=time.perf_counter() - started)
