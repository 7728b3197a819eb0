"""Data aggregation (DAgger, Ross et al. 2011): an ANFIS student of a registered teacher,
trained on the states the student itself visits.

Iteration 0 records the teacher's own runs from every start (:mod:`.dagger_runs`, on the
offline core with the plant of ``tsla roa``) and trains the student on them. Iteration
``i >= 1`` lets student ``i - 1`` drive from every start (mixed with the teacher: each tick
applies the teacher's command with probability ``beta_i = mix ** i``, Ross et al.'s
schedule; ``mix = 0``: the student alone), has a fresh teacher label every state it visits
(warm-started along the trajectory), aggregates those labelled states with
all earlier ones, and trains student ``i`` on the aggregate. Training is the project's one
trainer (:func:`tsla_tools.training.trainer.train_from_dataset`, what ``tsla train`` runs)
on the bags of :func:`tsla_tools.training.data.load_bags`; with ``mirror`` the aggregate is
doubled by the plant's symmetry (state and label negated), and its states are mapped to the
student's inputs (:mod:`tsla_controllers.anfis.features`, e.g. ``trig``: ``x, xdot,
sin phi, cos phi, phidot``), which the model file records as its input names.

With a screen (``screen``: angles from rest), every iteration's student is tried from rest
at each of them, both signs, on the offline core by ``tsla roa``'s criterion, and the one
that loses the fewest (the later on a tie) becomes the result: an iteration does not always
improve on the one before (a student trained on the harder states it visited can hold the
upright less well), and the loop returns the best of its policies (Ross et al. choose theirs
on validation). The screen's starts are fixed angles, so a certificate's random draw
(``tsla roa certify``) stays independent of the choice.

Layout of ``out``: ``iter_NN/<start>/`` (one bag per start), ``iter_NN/student.json`` (the
student trained on iterations ``0 .. NN``), ``student.json`` (the last one, or the screen's
choice) and ``dagger.json`` (the :class:`DaggerRecord`).
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tsla_controllers.anfis.features import MAPS, features
from tsla_msgs_py.formats import JsonObject, ParamValues
from tsla_tools.analysis.roa.core import RoaPlant
from tsla_tools.teacher.dagger_runs import RunJob, RunResult, Start, run
from tsla_tools.training.data import Dataset, load_bags
from tsla_tools.types import Progress

SCHEMA = "tsla-dagger/1"
MARKER = ".tsla-dagger"


def default_starts() -> tuple[Start, ...]:
    """From rest at 2 .. 38 deg (every 4 deg), and with a rate at 10, 20 and 30 deg."""
    rest = tuple(Start(math.radians(d)) for d in range(2, 40, 4))
    moving = tuple(Start(math.radians(d), w) for d in (10, 20, 30) for w in (-1.5, 1.5))
    return rest + moving


@dataclass(frozen=True)
class DaggerConfig:
    """The loop's setup.

    Attributes
    ----------
    starts : tuple of Start
    iterations : int
        Iterations after iteration 0 (student-driven, teacher-labelled).
    teacher : str
        Registered controller that labels (default the NMPC).
    teacher_options : dict
        Its parameters beyond the plant's.
    plant : RoaPlant
        The plant (default: ``tsla roa``'s at 5 V).
    duration : float
        Length of every run [s].
    input_map : str
        The student's inputs (:data:`tsla_controllers.anfis.features.MAPS`).
    mfs : int
        Membership functions per input.
    mf : str
        Their type.
    epochs : int
        Training epochs per iteration.
    max_train : int
        At most this many training samples are drawn from the aggregate.
    check_fraction : float
        Share of the aggregate drawn as checking samples.
    mirror : bool
        Double the aggregate by the plant's symmetry.
    mix : float
        ``beta_i = mix ** i``: the teacher's share of the driving in iteration ``i >= 1``.
    seed : int
        Seed of the training draw.
    jobs : int
        Runs in parallel processes.
    screen : tuple of float
        ``phi_0`` from rest [rad] (each at both signs) every iteration's student is tried
        from; the result is the student that loses the fewest (module docstring). Empty: the
        last iteration's.
    label_every : int
        Label student-driven runs at every this many ticks (:mod:`.dagger_runs`).
    """

    starts: tuple[Start, ...] = field(default_factory=default_starts)
    iterations: int = 3
    teacher: str = "nmpc"
    teacher_options: ParamValues = field(default_factory=dict)
    plant: RoaPlant = field(default_factory=RoaPlant)
    duration: float = 4.0
    input_map: str = "trig"
    mfs: int = 2
    mf: str = "gbellmf"
    epochs: int = 40
    max_train: int = 20_000
    check_fraction: float = 0.1
    mirror: bool = True
    mix: float = 0.0
    seed: int = 0
    jobs: int = 1
    screen: tuple[float, ...] = ()
    label_every: int = 1

    def __post_init__(self) -> None:
        for name, ok, want in (
                ("starts", len(self.starts) > 0, "at least one start"),
                ("iterations", 0 <= self.iterations <= 100, "in [0, 100]"),
                ("duration", 0 < self.duration <= 600, "in (0, 600] s"),
                ("input_map", self.input_map in MAPS, f"one of {sorted(MAPS)}"),
                ("mfs", 2 <= self.mfs <= 5, "in [2, 5]"),
                ("epochs", self.epochs >= 1, ">= 1"),
                ("max_train", self.max_train >= 1, ">= 1"),
                ("check_fraction", 0 <= self.check_fraction < 1, "in [0, 1)"),
                ("mix", 0 <= self.mix < 1, "in [0, 1)"),
                ("jobs", 1 <= self.jobs <= 64, "in [1, 64]"),
                ("label_every", 1 <= self.label_every <= 1000, "in [1, 1000]"),
                ("screen", all(0 < p < math.pi for p in self.screen),
                 "angles in (0, pi) rad")):
            if not ok:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: give {want}")

    def to_dict(self) -> JsonObject:
        return {"starts": [s.to_dict() for s in self.starts], "iterations": self.iterations,
                "teacher": self.teacher, "teacher_options": dict(self.teacher_options),
                "plant": self.plant.to_dict(), "duration": self.duration,
                "input_map": self.input_map, "inputs": list(MAPS[self.input_map]),
                "mfs": self.mfs, "mf": self.mf, "epochs": self.epochs,
                "max_train": self.max_train, "check_fraction": self.check_fraction,
                "mirror": self.mirror, "mix": self.mix, "seed": self.seed,
                "jobs": self.jobs, "screen_deg": [math.degrees(p) for p in self.screen],
                "label_every": self.label_every}


def rest_and_moving(step_deg: float, top_deg: float) -> tuple[Start, ...]:
    """From rest every ``step_deg`` up to ``top_deg`` [deg], and 10, 20 and 30 deg at
    +-1.5 rad/s."""
    n = math.floor(top_deg / step_deg + 1e-9)
    rest = tuple(Start(math.radians(step_deg * k)) for k in range(1, n + 1))
    moving = tuple(Start(math.radians(d), w) for d in (10, 20, 30) for w in (-1.5, 1.5))
    return rest + moving


def every(step_deg: float, top_deg: float) -> tuple[float, ...]:
    """``step, 2 step, ... top`` [deg] as radians (a screen's angles)."""
    n = math.floor(top_deg / step_deg + 1e-9)
    return tuple(math.radians(step_deg * k) for k in range(1, n + 1))


PRESETS: dict[str, DaggerConfig] = {
    "swing": DaggerConfig(starts=rest_and_moving(2.0, 36.0), iterations=1,
                          teacher_options={"track_margin": 0.35}, mix=0.5, epochs=80,
                          max_train=65_000, screen=every(0.5, 30.0)),
}
"""Recorded recipes (``tsla dagger --preset NAME``; :data:`tsla_tools.cli.dagger.
PRESET_NAMES` says what each is). ``swing``: the NMPC keeps the cart within 0.15 m, so it
swings the pole through the bottom from about 13 deg from rest up, where its law at the
default 0.15 m margin still catches it far out on the track: the student's law has no
catch-or-swing jump in the band where a blurred one loses the pole. One student-driven
iteration (mixed with the teacher at beta 0.5), the student trained for 80 epochs on the
whole mirrored aggregate (65,000 samples at most): later iterations, or 40 epochs on 20,000
samples, gave students that hold the upright less well (measured), and the screen from rest
at 0.5 .. 30 deg keeps the better of the two iterations' students."""


@dataclass(frozen=True)
class IterationRecord:
    """One iteration.

    Attributes
    ----------
    index : int
    driver : str
        ``teacher`` (iteration 0) or ``student`` (the previous iteration's model).
    runs : tuple of RunResult
    new_samples : int
        States visited this iteration (each labelled but the teacher's fallbacks).
    total_samples : int
        Labelled states aggregated so far (before mirroring).
    trained_on : int
        Samples of the training set (after mirroring and the draw).
    model : str
        The student trained on the aggregate.
    train_rmse, check_rmse : float
        Its best training and checking RMSE [N] (NaN: no checking samples).
    recovered : int
        Starts the driver recovered.
    seconds : float
        Wall time [s].
    lost : tuple of float
        The screen's starts (signed ``phi_0`` [rad]) its student loses (empty: none, or no
        screen).
    """

    index: int
    driver: str
    runs: tuple[RunResult, ...]
    new_samples: int
    total_samples: int
    trained_on: int
    model: str
    train_rmse: float
    check_rmse: float
    recovered: int
    seconds: float
    lost: tuple[float, ...] = ()

    def to_dict(self) -> JsonObject:
        return {"index": self.index, "driver": self.driver,
                "runs": [r.to_dict() for r in self.runs], "new_samples": self.new_samples,
                "total_samples": self.total_samples, "trained_on": self.trained_on,
                "model": self.model, "train_rmse": self.train_rmse,
                "check_rmse": None if math.isnan(self.check_rmse) else self.check_rmse,
                "recovered": self.recovered, "seconds": self.seconds,
                "screen_lost_deg": [math.degrees(p) for p in self.lost]}


@dataclass(frozen=True)
class DaggerRecord:
    """The loop: its setup, every iteration, the final student's model file and the
    iteration it is the student of."""

    config: DaggerConfig
    iterations: tuple[IterationRecord, ...]
    student: str
    previous: str | None = None
    chosen: int = -1

    def to_dict(self) -> JsonObject:
        return {"schema": SCHEMA, "config": self.config.to_dict(),
                "iterations": [it.to_dict() for it in self.iterations],
                "student": self.student, "previous": self.previous, "chosen": self.chosen}


def student_dataset(bags: Sequence[Path], teacher: str, input_map: str,
                    mirror: bool) -> tuple[Dataset, int]:
    """The aggregate of ``bags`` as training data of the student, and its labelled states
    before mirroring (module docstring)."""
    data = load_bags([str(b) for b in bags], teacher=teacher)
    X, y = data.X, data.y
    if mirror:
        X, y = np.vstack([X, -X]), np.concatenate([y, -y])
    mapped = replace(data, X=features(input_map, X), y=y, input_names=MAPS[input_map])
    return mapped, data.n


def _draw(n: int, cfg: DaggerConfig) -> tuple[int, int]:
    """(training, checking) sample counts drawn from ``n`` samples."""
    check = int(n * cfg.check_fraction)
    return min(cfg.max_train, n - check), check


def _runs(jobs: list[RunJob], cfg: DaggerConfig, progress: Progress) -> list[RunResult]:
    def show(r: RunResult) -> None:
        verdict = "recovered" if r.recovered else ("tripped" if r.tripped else "lost")
        extra = f", {r.fallbacks} on the teacher's fallback: unlabelled" if r.fallbacks else ""
        progress(f"    {r.start.name}: {r.driver} {verdict}, {r.samples} states visited "
                 f"({r.seconds:.1f} s{extra})")
    if cfg.jobs == 1:
        out = []
        for job in jobs:
            out.append(run(job))
            show(out[-1])
        return out
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=cfg.jobs) as pool:
        results = list(pool.map(run, jobs))
    for r in results:
        show(r)
    return results


def train_iteration(bags: Sequence[Path], model: Path, cfg: DaggerConfig,
                    progress: Progress) -> tuple[int, int, float, float]:
    """Train the student on the aggregate ``bags`` into ``model``; returns the labelled
    states, the training samples and the best training and checking RMSE [N]."""
    from tsla_tools.training.trainer import train_from_dataset

    data, labelled = student_dataset(bags, cfg.teacher, cfg.input_map, cfg.mirror)
    n_train, n_check = _draw(data.n, cfg)

    def on_epoch(epoch: int, tr: float, ck: float, step: float) -> None:
        if epoch == 1 or epoch % 10 == 0 or epoch == cfg.epochs:
            progress(f"    epoch {epoch:3d}/{cfg.epochs}: train RMSE {tr:.4f} N, check RMSE "
                     f"{ck:.4f} N")
    s = train_from_dataset(data, model, epochs=cfg.epochs, n_mfs=cfg.mfs, mf=cfg.mf,
                           n_train=n_train, n_check=n_check, seed=cfg.seed,
                           teacher=cfg.teacher, trained_by="tsla dagger", plot=False,
                           progress=on_epoch)
    check = math.nan if s.best_check_rmse is None else s.best_check_rmse
    return labelled, s.n_train, s.best_train_rmse, check


def previous_result(folder: Path) -> tuple[list[Path], Path]:
    """The bags and the last student of an earlier ``tsla dagger`` result ``folder``.

    Raises
    ------
    FileNotFoundError
        ``folder`` holds no ``student.json`` or no bags.
    """
    model = folder / "student.json"
    bags = sorted(p.parent for p in folder.glob("iter_*/*/metadata.yaml"))
    if not model.is_file() or not bags:
        raise FileNotFoundError(f"{folder} is not a tsla dagger result (no student.json or no "
                                "iter_NN/<start>/ bags): give the --out of an earlier run")
    return bags, model


def run_dagger(cfg: DaggerConfig, out: Path, progress: Progress,
               previous: Path | None = None) -> DaggerRecord:
    """The loop (module docstring) into ``out`` (an empty or claimed folder).

    With ``previous`` (an earlier result, :func:`previous_result`) the loop continues it:
    its bags start the aggregate, its student drives iteration 1, and there is no
    iteration 0."""
    from tsla_tools.analysis.strict_json import dumps

    out.mkdir(parents=True, exist_ok=True)
    bags: list[Path] = []
    records: list[IterationRecord] = []
    model: Path | None = None
    if previous is not None:
        bags, model = previous_result(previous)
        progress(f"continuing {previous}: {len(bags)} bags, student {model}")
    for i in range(0 if previous is None else 1, cfg.iterations + 1):
        begin = time.perf_counter()
        folder = out / f"iter_{i:02d}"
        driver = ("teacher" if model is None else f"student {model.parent.name}" +
                  (f" mixed with the teacher (beta {cfg.mix ** i:.3g})" if cfg.mix else ""))
        progress(f"iteration {i}/{cfg.iterations}: {len(cfg.starts)} runs driven by the "
                 f"{driver}, labelled by {cfg.teacher}")
        beta = cfg.mix ** i if model is not None else 1.0
        jobs = [RunJob(s, folder / s.name, cfg.plant, cfg.duration, cfg.teacher,
                       dict(cfg.teacher_options), model, beta, cfg.seed + 1000 * i + k,
                       cfg.label_every)
                for k, s in enumerate(cfg.starts)]
        results = _runs(jobs, cfg, progress)
        new = [Path(r.bag) for r in results]
        bags.extend(new)
        new_model = folder / "student.json"
        labelled, trained_on, tr, ck = train_iteration(bags, new_model, cfg, progress)
        lost: tuple[float, ...] = ()
        if cfg.screen:
            from tsla_tools.teacher.dagger_runs import screen

            lost = screen(new_model, cfg.plant, cfg.screen)
            shown = ", ".join(f"{math.degrees(p):+.1f}" for p in lost[:12])
            more = f" and {len(lost) - 12} more" if len(lost) > 12 else ""
            progress(f"  screen: student {i} loses {len(lost)} of {2 * len(cfg.screen)} starts "
                     "from rest" + (f": {shown}{more} deg" if lost else ""))
        rec = IterationRecord(i, results[0].driver, tuple(results), sum(r.samples
                              for r in results), labelled, trained_on, str(new_model), tr,
                              ck, sum(r.recovered for r in results),
                              time.perf_counter() - begin, lost)
        records.append(rec)
        progress(f"  iteration {i}: driver recovered {rec.recovered}/{len(results)} starts; "
                 f"+{rec.new_samples} states visited, {rec.total_samples} labelled aggregated; "
                 f"student RMSE train {tr:.4f} N, check {ck:.4f} N ({rec.seconds:.0f} s)")
        model = new_model
        record = DaggerRecord(cfg, tuple(records), str(out / "student.json"),
                              None if previous is None else str(previous), _best(records))
        (out / "dagger.json").write_text(dumps(record.to_dict()) + "\n")
    assert model is not None
    if not records:  # continued for no iteration: the earlier result's student
        shutil.copyfile(model, out / "student.json")
        return DaggerRecord(cfg, (), str(out / "student.json"), str(previous))
    chosen = _best(records)
    best = next(r for r in records if r.index == chosen)
    if cfg.screen:
        progress(f"student.json: iteration {chosen}'s student (loses {len(best.lost)} of the "
                 f"screen's {2 * len(cfg.screen)} starts)")
    shutil.copyfile(best.model, out / "student.json")
    return DaggerRecord(cfg, tuple(records), str(out / "student.json"),
                        None if previous is None else str(previous), chosen)


def _best(records: Sequence[IterationRecord]) -> int:
    """The iteration whose student loses the fewest screened starts (the later on a tie;
    without a screen every one ties: the last)."""
    return min(records, key=lambda r: (len(r.lost), -r.index)).index
