"""One run of the data-aggregation loop: a start driven by the teacher or by the student,
every visited state labelled by the teacher, written as a bag.

A run is one trial of :func:`tsla_tools.analysis.roa.core.trial` (the offline core,
:func:`tsla_plant.integrate.integrate`, the graph's code path, on the plant of ``tsla roa``:
the IP02 actuator at ``±v_max``, the track limit and its end stops). The driver is the
teacher itself (iteration 0) or the student (a model file, the registered ``anfis``
controller built as ``tsla roa --set anfis:model=PATH`` builds it), or their mixture
(Ross et al.'s ``pi_i = beta_i pi* + (1 - beta_i) pi_i``): at every tick the teacher's
command is applied with probability ``beta`` (seeded), the student's otherwise. A fresh
teacher labels every visited sample ``0 .. N`` in order, in the loop (its warm start runs
along the trajectory, as when it drives). A state the
teacher answers from its fallback (the NMPC's LQR: IPOPT did not converge, or the cart is
beyond the OCP's track bound) is no teaching: its label is NaN, which the bag reader skips
(and counts). With ``label_every`` = n > 1 a student-driven run is labelled at every n-th
tick only (the others NaN; a tick the mixture hands to the teacher is labelled too): the
teacher's cost per run falls n-fold, which is what makes a 1 kHz plant affordable. On a
plant with a hardware profile (``RoaPlant.hardware``) the laws see the sensors' output, so
the teacher labels the *measured* state the student will see, and the bag holds that
measurement on ``joint_states`` (the true state on ``true_state``), as the graph's bag does.
The bag
(:func:`tsla_tools.teacher.record.write_episode_bag`) holds ``joint_states`` (the visited
states; effort: the force the driver applied) and the labels on
``controllers/<teacher>/cmd_force`` with matching stamps, so ``tsla train BAG --teacher
<teacher>`` and :func:`tsla_tools.training.data.load_bags` read it as any recorded run.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tsla_controllers.base import Controller
from tsla_msgs_py.formats import JsonObject, ParamValues
from tsla_msgs_py.types import FloatArray
from tsla_plant.dynamics import to_deviation
from tsla_plant.integrate import Trajectory
from tsla_tools.analysis.roa.core import Criterion, RoaPlant, law_factory, recovered, trial


@dataclass(frozen=True)
class Start:
    """A start of the loop: the deviation ``[0, 0, phi0, phidot0]``.

    Attributes
    ----------
    phi0 : float
        Initial angle from upright [rad].
    phidot0 : float
        Initial angular rate [rad/s].
    """

    phi0: float
    phidot0: float = 0.0

    @property
    def name(self) -> str:
        """Folder name of its bag, e.g. ``phi+24.0_w+0.00``."""
        return f"phi{math.degrees(self.phi0):+05.1f}_w{self.phidot0:+.2f}"

    def to_dict(self) -> JsonObject:
        return {"phi0_deg": math.degrees(self.phi0), "phidot0": self.phidot0}


@dataclass(frozen=True)
class RunJob:
    """Everything a worker needs for one run (picklable).

    Attributes
    ----------
    start : Start
    bag : Path
        Bag folder to write.
    plant : RoaPlant
    duration : float
        Run length [s].
    teacher : str
        Registered controller that labels.
    teacher_options : dict
        Its parameters beyond the plant's.
    student : Path or None
        The student's model file (None: the teacher drives).
    beta : float
        Probability that a tick applies the teacher's command instead of the student's.
    seed : int
        Seed of those draws.
    label_every : int
        A student-driven run is labelled at every this many ticks (module docstring).
    """

    start: Start
    bag: Path
    plant: RoaPlant
    duration: float
    teacher: str
    teacher_options: ParamValues = field(default_factory=dict)
    student: Path | None = None
    beta: float = 0.0
    seed: int = 0
    label_every: int = 1


@dataclass(frozen=True)
class RunResult:
    """What one run gave.

    Attributes
    ----------
    start : Start
    bag : str
        The bag folder written.
    samples : int
        Visited states (``N + 1``), each labelled but the ``fallbacks`` (and, with
        ``label_every`` > 1, the ticks between labels).
    recovered : bool
        The driver recovered by the criterion of ``tsla roa`` over the run's length.
    tripped : bool
        The driver tripped the track limit or met an end stop.
    driver : str
        ``teacher`` or ``student``.
    fallbacks : int
        Visited states the teacher answered from its fallback (the NMPC's LQR; 0 for other
        teachers): not labelled.
    seconds : float
        Wall time of the run and its labelling [s].
    """

    start: Start
    bag: str
    samples: int
    recovered: bool
    tripped: bool
    driver: str
    fallbacks: int
    seconds: float

    def to_dict(self) -> JsonObject:
        return {"start": self.start.to_dict(), "bag": self.bag, "samples": self.samples,
                "recovered": self.recovered, "tripped": self.tripped, "driver": self.driver,
                "fallbacks": self.fallbacks, "seconds": self.seconds}


class Labeller:
    """A teacher law that also keeps its labels [N], NaN where it answered from its fallback
    (a law with ``last.source == "fallback"``, the NMPC's; other laws have none)."""

    def __init__(self, law: Controller) -> None:
        self.law = law
        self.labels: list[float] = []
        self.skipped = 0

    def compute(self, t: float, state: FloatArray) -> float:
        u = float(self.law.compute(t, state))
        last = getattr(self.law, "last", None)
        fallback = last is not None and str(getattr(last, "source", "")) == "fallback"
        self.labels.append(math.nan if fallback else u)
        return u

    def skip(self) -> None:
        """A tick left unlabelled (NaN; not a fallback)."""
        self.labels.append(math.nan)
        self.skipped += 1

    @property
    def fallbacks(self) -> int:
        return sum(1 for v in self.labels if math.isnan(v)) - self.skipped


class Mixture:
    """The driver of a student run: labels with ``teacher`` at every ``every``-th tick and
    applies its command with probability ``beta``, the ``student``'s otherwise (module
    docstring)."""

    def __init__(self, teacher: Labeller, student: Controller, beta: float, seed: int,
                 every: int = 1) -> None:
        self.teacher, self.student, self.beta, self.every = teacher, student, beta, every
        self.rng = np.random.default_rng(seed)
        self.tick = 0

    def compute(self, t: float, state: FloatArray) -> float:
        k, self.tick = self.tick, self.tick + 1
        mixed = self.beta > 0.0 and self.rng.random() < self.beta
        u_student = float(self.student.compute(t, state))
        if mixed or k % self.every == 0:
            u_teacher = self.teacher.compute(t, state)
            return u_teacher if mixed else u_student
        self.teacher.skip()
        return u_student


def label_states(law: Controller, t: FloatArray, deviation: FloatArray) -> Labeller:
    """The teacher ``law``'s labels at every deviation state (rows of ``deviation``, at times
    ``t`` [s]), computed in order (a warm-started law runs along them)."""
    labeller = Labeller(law)
    for tk, dk in zip(t, deviation):
        labeller.compute(float(tk), dk)
    return labeller


def _last_seen(tr: Trajectory) -> FloatArray:
    """The deviation the laws saw at the last sample: the measurement, or the true state
    (exact sensors)."""
    return to_deviation(tr.states[-1] if tr.measured is None else tr.measured[-1])


def run(job: RunJob) -> RunResult:
    """Drive, label and write one run (module docstring)."""
    from tsla_tools.teacher.record import write_episode_bag

    begin = time.perf_counter()
    teacher = Labeller(law_factory(job.teacher, job.plant, job.teacher_options)())
    s = job.start
    if job.student is None:
        tr = trial(job.plant, teacher.compute, s.phi0, s.phidot0, job.duration)
        teacher.compute(float(tr.t[-1]), _last_seen(tr))
    else:
        student = law_factory("anfis", job.plant, {"model": str(job.student)})()
        mixture = Mixture(teacher, student, job.beta, job.seed, job.label_every)
        tr = trial(job.plant, mixture.compute, s.phi0, s.phidot0, job.duration)
        mixture.compute(float(tr.t[-1]), _last_seen(tr))
    labels = np.array(teacher.labels)
    labelled = replace(tr, commands=labels[:-1])
    write_episode_bag(job.bag, labelled, float(labels[-1]), job.plant.rate_hz, job.teacher)
    good = recovered(tr, Criterion(duration=job.duration))
    return RunResult(s, str(job.bag), len(tr.t), good,
                     tr.tripped_at is not None or tr.end_at is not None,
                     "teacher" if job.student is None else "student", teacher.fallbacks,
                     time.perf_counter() - begin)


def screen(model: Path, plant: RoaPlant, phis: tuple[float, ...],
           criterion: Criterion | None = None) -> tuple[float, ...]:
    """The starts from rest ``+-phi`` [rad] (both signs of each of ``phis``) that the
    student ``model`` loses on ``plant`` by ``criterion`` (default: ``tsla roa``'s), as
    signed ``phi_0`` [rad]: one offline trial each."""
    c = criterion or Criterion()
    factory = law_factory("anfis", plant, {"model": str(model)})
    lost = []
    for phi in phis:
        for signed in (phi, -phi):
            if not recovered(trial(plant, factory(), signed, 0.0, c.duration), c):
                lost.append(signed)
    return tuple(lost)
