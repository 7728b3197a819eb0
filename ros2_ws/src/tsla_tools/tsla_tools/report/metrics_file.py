"""``metrics.json``: the experiment's result as one record (:class:`ExperimentResult`).

Written from the record (:func:`write_metrics`) and read back through it
(:func:`read_metrics`), schema :data:`SCHEMA`. It holds what was run and measured
(``scenario``, ``runs``, ``training``, ``robustness``, ``profiles`` (the paper's tests on
other hardware profiles), ``sweep``, ``animations``, ``extra_sections``, ``margins`` (the
linear loops' stability margins and the loop delays measured in the bags,
:mod:`.loops`), ``timings_s``, ``produced_by``) and, for a reader of the file, what
follows from them and from the code (``summary``, ``comparisons``,
``profile_comparisons``, ``errata``, ``paper``, ``definitions``, ``encoding``, and each
profile's ``summary``): those are recomputed when the file is read, and a file whose
stored copies disagree (an edited file, another version) is refused.

Strict JSON (``allow_nan=False``): non-finite floats are the strings ``"inf"``/``"-inf"``
and NaN is ``null`` (:data:`tsla_tools.analysis.strict_json.INF_ENCODING`).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from tsla_controllers.pid import PiRouth, pi_routh
from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.bag_metrics import Run, load_run, run_metrics
from tsla_tools.analysis.records import ALL_DEFINITIONS, UPRIGHT_DEFINITIONS, MetricOptions
from tsla_tools.analysis.robustness.results import RobustnessRecord
from tsla_tools.analysis.strict_json import INF_ENCODING, Fields, jsonable, read_json, write_json
from tsla_tools.errors import RecordError, ToolError
from tsla_tools.experiment.scenario import Scenario
from tsla_tools.report.extras import AnimationEntry, ExtraSection, SweepRecord
from tsla_tools.report.loops import MarginsRecord, margins_record
from tsla_tools.report.paper import DERIVED_DEFINITIONS, ERRATA_NOTES, PAPER
from tsla_tools.report.profiles import ProfileComparison, ProfileResult, compare_profile
from tsla_tools.report.summary import Comparisons, RunEntry, Summary, comparisons, summarise
from tsla_tools.training.records import TrainingSummary

SCHEMA = "tsla-metrics/2"
"""Version of metrics.json (1: the untyped dicts before the records; 2 gained the
optional profiles, sweep, animations and extra_sections, which older files lack)."""
DEFINITIONS: dict[str, str] = {**ALL_DEFINITIONS, **UPRIGHT_DEFINITIONS, **DERIVED_DEFINITIONS}
"""Every key of a run's metrics (``time_to_upright_s``: the runs of a test with an upright
band) and every derived number -> its definition."""


@dataclass(frozen=True)
class ProducedBy:
    command: str
    date: str

    @classmethod
    def now(cls, command: str | None) -> ProducedBy:
        return cls(command or "tsla_tools.report.metrics_file.build_metrics",
                   _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))

    def to_dict(self) -> JsonObject:
        return {"command": self.command, "date": self.date}


@dataclass(frozen=True)
class Errata:
    """The errata the report cites: the PI Routh test and the notes."""

    pi_routh: PiRouth
    notes: tuple[str, ...]

    def to_dict(self) -> JsonObject:
        return {"pi_routh": dict(self.pi_routh.to_dict()), "notes": list(self.notes)}


def current_errata() -> Errata:
    return Errata(pi_routh(), ERRATA_NOTES)


@dataclass(frozen=True)
class ExperimentResult:
    """What ``tsla experiment`` produced (module docstring). ``summary``, ``comparisons``
    and ``errata`` are derived from the runs and the code when the record is built."""

    produced_by: ProducedBy
    runs: tuple[RunEntry, ...]
    scenario: Scenario | None = None
    training: TrainingSummary | None = None
    robustness: RobustnessRecord | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    profiles: tuple[ProfileResult, ...] = ()
    sweep: SweepRecord | None = None
    animations: tuple[AnimationEntry, ...] = ()
    extra_sections: tuple[ExtraSection, ...] = ()
    margins: MarginsRecord | None = None
    summary: Summary = field(init=False, compare=False)
    comparisons: Comparisons = field(init=False, compare=False)
    profile_comparisons: tuple[ProfileComparison, ...] = field(init=False, compare=False)
    errata: Errata = field(init=False, compare=False)

    def __post_init__(self) -> None:
        summary = summarise(self.runs)
        object.__setattr__(self, "summary", summary)
        object.__setattr__(self, "comparisons", comparisons(summary))
        object.__setattr__(self, "profile_comparisons",
                           tuple(compare_profile(summary, p) for p in self.profiles))
        object.__setattr__(self, "errata", current_errata())

    def with_timings(self, timings: dict[str, float]) -> ExperimentResult:
        return dataclasses.replace(self, timings_s=dict(timings))

    def to_dict(self) -> JsonObject:
        return {
            "schema": SCHEMA, "produced_by": self.produced_by.to_dict(),
            "encoding": INF_ENCODING,
            "scenario": None if self.scenario is None else self.scenario.to_dict(),
            "definitions": dict(DEFINITIONS), "runs": [r.to_dict() for r in self.runs],
            "summary": self.summary.to_dict(), "paper": PAPER.to_dict(),
            "training": None if self.training is None else self.training.to_dict(),
            "robustness": None if self.robustness is None else self.robustness.to_dict(),
            "comparisons": self.comparisons.to_dict(), "errata": self.errata.to_dict(),
            "timings_s": dict(self.timings_s),
            "profiles": [p.to_dict() for p in self.profiles],
            "profile_comparisons": [c.to_dict() for c in self.profile_comparisons],
            "sweep": None if self.sweep is None else self.sweep.to_dict(),
            "animations": [a.to_dict() for a in self.animations],
            "extra_sections": [x.to_dict() for x in self.extra_sections],
            "margins": None if self.margins is None else self.margins.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: object, source: str = "<metrics.json>") -> ExperimentResult:
        f = Fields(data, "top level", source)
        f.schema(SCHEMA)
        pb = f.obj("produced_by")
        produced = ProducedBy(pb.str_("command"), pb.str_("date"))
        pb.done()
        scen = f.raw("scenario")
        train = f.raw("training")
        rob = f.raw("robustness")
        timings = f.obj("timings_s")
        sweep = f.raw("sweep", None)
        margins = f.raw("margins", None)
        out = cls(
            produced_by=produced, runs=tuple(RunEntry.read(r) for r in f.objs("runs")),
            scenario=None if scen is None else Scenario.from_dict(scen, f"{source}: scenario"),
            training=None if train is None else TrainingSummary.from_dict(train, source),
            robustness=None if rob is None else RobustnessRecord.from_dict(rob, source),
            timings_s={k: timings.float_(k) for k in list(timings.data)},
            profiles=tuple(ProfileResult.read(p) for p in f.objs("profiles", [])),
            sweep=None if sweep is None else SweepRecord.from_dict(sweep, source),
            animations=tuple(AnimationEntry.read(a) for a in f.objs("animations", [])),
            extra_sections=tuple(ExtraSection.read(x)
                                 for x in f.objs("extra_sections", [])),
            margins=None if margins is None else MarginsRecord.from_dict(margins, source))
        timings.done()
        derived = out.to_dict()
        stored_profiles = f.raw("profiles", [])
        if isinstance(stored_profiles, list):
            for i, p in enumerate(stored_profiles):
                if isinstance(p, dict) and jsonable(p.get("summary")) != jsonable(
                        out.profiles[i].summary.to_dict()):
                    raise RecordError(f"{source}: profiles[{i}].summary: does not match its "
                                      "runs (an edited file, or another version)")
        if jsonable(f.raw("profile_comparisons", [])) != jsonable(
                derived["profile_comparisons"]):
            raise RecordError(f"{source}: profile_comparisons: does not match what the runs "
                              "and this version of tsla give; rebuild it from the bags")
        for key in ("encoding", "definitions", "summary", "paper", "comparisons", "errata"):
            if jsonable(f.raw(key)) != jsonable(derived[key]):
                raise RecordError(f"{source}: {key}: does not match what the runs and this "
                                  "version of tsla give (an edited file, or another "
                                  "version); rebuild it from the bags")
        f.done()
        return out


def measure_runs(results_dir: str | os.PathLike[str],
                 options: MetricOptions | None = None,
                 loaded: dict[str, Run] | None = None,
                 upright_bands: Mapping[str, float] | None = None) -> tuple[RunEntry, ...]:
    """Every run under ``results_dir/runs`` measured from its bag (:func:`run_metrics`).

    ``upright_bands``: test name -> upright band [deg]; the runs of those tests also get
    ``time_to_upright_s``.

    A bag that cannot be read becomes an entry with ``metrics=None`` and its ``error``.
    ``loaded``: runs already read, by bag path relative to ``results_dir`` (used instead
    of reading those bags again), filled with the others as they are read (what
    :func:`~tsla_tools.report.figures.make_figures` takes, so that the report does not
    read every bag a second time).
    """
    from tsla_tools.report.summary import discover_runs

    root = Path(results_dir)
    runs: list[RunEntry] = []
    for test, ctrl, bag in discover_runs(root):
        rel = bag.relative_to(root).as_posix()
        try:
            run = loaded.get(rel) if loaded is not None else None
            if run is None:
                run = load_run(bag)
                if loaded is not None:
                    loaded[rel] = run
            band = (upright_bands or {}).get(test)
            runs.append(RunEntry(test, ctrl, rel,
                                 run_metrics(run, options, upright_band_deg=band)))
        except (ToolError, ValueError, OSError) as exc:
            runs.append(RunEntry(test, ctrl, rel, None, str(exc)))
    return tuple(runs)


def build_metrics(results_dir: str | os.PathLike[str], scenario: Scenario | None = None,
                  training: TrainingSummary | None = None,
                  robustness: RobustnessRecord | None = None, *, command: str | None = None,
                  options: MetricOptions | None = None,
                  profiles: tuple[ProfileResult, ...] = (), sweep: SweepRecord | None = None,
                  animations: tuple[AnimationEntry, ...] = (),
                  extra_sections: tuple[ExtraSection, ...] = (),
                  loaded: dict[str, Run] | None = None) -> ExperimentResult:
    """The record of a results directory: every run under ``runs/`` measured from its bag,
    with the records of the other stages.

    ``options`` default to the scenario's ``metrics:`` (else :class:`MetricOptions`);
    ``loaded``: see :func:`measure_runs`.
    """
    opts = options if options is not None else (
        scenario.metrics if scenario is not None else None)
    bands = scenario.upright_bands() if scenario is not None else None
    runs = measure_runs(results_dir, opts, loaded, bands)
    margins = (None if scenario is None else
               _margins(Path(results_dir), scenario, runs, profiles, loaded))
    return ExperimentResult(ProducedBy.now(command), runs, scenario, training, robustness,
                            profiles=profiles, sweep=sweep, animations=animations,
                            extra_sections=extra_sections, margins=margins)


def _margins(root: Path, scenario: Scenario, runs: tuple[RunEntry, ...],
             profiles: tuple[ProfileResult, ...],
             loaded: Mapping[str, Run] | None) -> MarginsRecord | None:
    """The margins of the scenario's linear loops at its rate, with the delay measured in
    an LQR bag of the main runs (else any) and in each profile's first graph bag."""
    from tsla_plant.config import PlantConfig

    plant = dict(scenario.plant)
    main = str(plant.get("hardware.profile", "ideal"))
    bags = [(main, r.bag) for r in sorted(runs, key=lambda r: r.controller != "lqr")
            if r.bag is not None and r.metrics is not None]
    for p in profiles:
        bags += [(p.profile, c.bag) for c in p.checks]
        bags += [(p.profile, r.bag) for r in p.runs if r.bag is not None]
    rate = PlantConfig.from_flat(plant).rate_hz
    own = [c for c in scenario.controllers if c not in scenario.external]
    return margins_record(root, own, plant, rate, bags, loaded)


def write_metrics(path: str | os.PathLike[str], result: ExperimentResult) -> Path:
    """Write ``result`` as strict JSON (see the module docstring)."""
    return write_json(path, result.to_dict())


def read_metrics(path: str | os.PathLike[str]) -> ExperimentResult:
    """Read metrics.json back into its record (:meth:`ExperimentResult.from_dict`)."""
    return ExperimentResult.from_dict(read_json(path, "metrics file"), str(path))
