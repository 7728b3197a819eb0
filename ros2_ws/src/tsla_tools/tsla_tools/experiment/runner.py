"""``tsla experiment``: the paper end to end on the ROS graph (lockstep, deterministic).

The scenario is validated completely first (:func:`.scenario.load_scenario`): nothing is
created or started for a scenario with problems. Then the stages (:mod:`.stages`,
:mod:`.beyond_stages`), each printed as it runs (those of sections the scenario does not
have are left out):

Stages 1 and 2 run only when the scenario's controllers list ``anfis`` (the student they
train); any registered controller runs in the tests, and so does an ``external`` one (a
node of the user's own, docs/external.md: every graph run then goes one at a time on this
ROS domain, and the stages that compute the laws themselves skip it).

1. **Stage 1** - the LQR drives the loop under the scenario's disturbances; every topic is
   recorded into ``stage1/<name>/`` (rosbag2 MCAP).
2. **Training** - the ANFIS is trained from those bags into ``model/anfis.json`` (+ learning
   curve); the training record is its metadata.
3. **Tests** - for every test (impulse magnitudes, white noise) and controller, a fresh
   graph (plant, that controller, mux, disturbance, recorder) runs in lockstep and is
   recorded into ``runs/<test>/<controller>/``; ``anfis`` is the stage-2 ANFIS. With
   ``jobs`` > 1 several run at a time, each on a ROS domain of its own.
4. **Hardware profiles** (``hardware_tests``) - the same tests on other profiles (``ip02``),
   on the offline core or the graph, with graph re-runs of a few.
5. **Robustness** - the offline study plus a graph re-run of a few of its cases, compared
   with the offline trajectories.
6. **Sweep** (``sweep``) - the stability region over a parameter grid, with TS-LA.
7. **Extra stages** given to :func:`run_experiment` (e.g. the MPC teacher): each
   returns a report section (:class:`ExtraStage`).
8. **Animations** (``animations``) - one GIF per test.
9. **Report** - metrics from the bags into ``metrics.json`` (the
   :class:`~tsla_tools.report.metrics_file.ExperimentResult` record), ``report.md`` and
   ``figures/``.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from tsla_tools import outdir
from tsla_tools.analysis.robustness.results import RobustnessRecord
from tsla_tools.errors import OutputDirError, ToolError
from tsla_tools.experiment.lockstep import Runner, stderr_progress
from tsla_tools.experiment.pool import RunPool
from tsla_tools.experiment.scenario import Scenario, load_scenario
from tsla_tools.report.extras import AnimationEntry, ExtraSection, SweepRecord
from tsla_tools.report.metrics_file import ExperimentResult
from tsla_tools.report.profiles import ProfileResult
from tsla_tools.types import Progress

if TYPE_CHECKING:
    from tsla_tools.analysis.bag_metrics import Run
    from tsla_tools.training.records import TrainingSummary

MARKER = ".tsla-experiment"


def prepare_output(out: Path, overwrite: bool) -> None:
    """Create ``out`` (marked as an experiment directory); replace an old experiment only
    with ``overwrite``, and never a directory that is not one (:func:`tsla_tools.outdir.
    claim`)."""
    try:
        outdir.claim(out, MARKER, "tsla experiment", overwrite)
    except OutputDirError as exc:
        raise ToolError(str(exc)) from None


class ExtraStage(Protocol):
    """A stage another study adds to the experiment (the slot the MPC teacher uses).

    ``run`` is called after the sweep with the results directory, the trained ANFIS
    (``out/model/anfis.json``) and the progress printer; it writes its files under
    ``out/<name>/`` and returns its report section (inserted before the conclusion, its
    record kept in ``metrics.json``). Example: a stage whose ``run`` calls
    ``tsla_tools.teacher.study.run_study`` and returns
    ``ExtraSection("teacher", tsla_tools.teacher.report.section(record, figures),
    record.to_dict())``.
    """

    @property
    def name(self) -> str:
        """The stage's name: its folder under ``out`` and its report section's name."""

    def run(self, out: Path, model: Path, progress: Progress) -> ExtraSection: ...


def _stage_names(scenario: Scenario, robustness: bool, sweep: bool,
                 extra: Sequence[ExtraStage]) -> list[str]:
    names = ["stage1", "training"] if scenario.trains else []
    names += ["tests"]
    names += ["hardware"] if scenario.hardware_tests is not None else []
    names += ["robustness"] if robustness else []
    names += ["sweep"] if sweep else []
    names += [x.name for x in extra]
    names += ["animations"] if scenario.animations is not None else []
    return [*names, "report"]


def _external_notice(scenario: Scenario, jobs: int, robustness: bool, sweep: bool,
                     progress: Progress) -> int:
    """Say how a scenario with external controllers runs; the graph runs at a time (1).

    Every graph run of an external controller must reach the user's node, which runs on
    this process's ROS domain: the runs go one at a time there, not on a pool's domains.
    """
    import os

    names = ", ".join(scenario.external)
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    given = f" (--jobs {jobs} ignored)" if jobs > 1 else ""
    progress(f"    external controller(s) {names}: not started here; every graph run one at "
             f"a time on ROS_DOMAIN_ID={domain}, where their node must run{given}")
    skipped = external_skips(scenario, robustness, sweep)
    if skipped:
        progress(f"    {names}: skipped by {', '.join(skipped)} (their law is outside the "
                 "project)")
    return 1


def external_skips(scenario: Scenario, robustness: bool, sweep: bool) -> list[str]:
    """The stages of this run that compute the laws themselves, and so skip the external
    controllers (the hardware profiles on the offline runner, the robustness study, the
    sweep)."""
    hw = scenario.hardware_tests
    out = ["the hardware profiles"] if hw is not None and hw.runner == "offline" else []
    out += ["the robustness study"] if robustness else []
    out += ["the sweep"] if sweep else []
    return out


def run_experiment(scenario_path: str | Path, out_dir: str | Path, *, overwrite: bool = False,
                   robustness: bool | None = None, sweep: bool | None = None,
                   progress: Progress = stderr_progress, command: str | None = None,
                   extra_stages: Sequence[ExtraStage] = (),
                   compose: bool = True, jobs: int = 1) -> ExperimentResult:
    """Run every stage; return the result (also written to ``out/metrics.json``).

    ``robustness`` / ``sweep``: False skips that stage (default: the scenario decides);
    ``extra_stages`` run after the sweep (:class:`ExtraStage`); ``compose``: each graph
    run's loop in one process (:class:`Runner`), False: a process per node; ``jobs``: the
    test runs this many at a time, each worker on a ROS domain of its own
    (:class:`~tsla_tools.experiment.pool.RunPool`; the same samples as one at a time),
    but 1 for a scenario with ``external`` controllers (their node runs on this domain).
    """
    from tsla_tools.experiment import beyond_stages, stages
    from tsla_tools.report.markdown import write_report
    from tsla_tools.report.metrics_file import build_metrics, write_metrics

    if jobs < 1:  # before anything is created
        raise ToolError(f"jobs={jobs}: run at least one graph at a time (--jobs 1 or more)")
    scenario = load_scenario(scenario_path)
    out = Path(out_dir).resolve()
    prepare_output(out, overwrite)
    assert scenario.path is not None
    shutil.copy(scenario.path, out / "scenario.yaml")
    do_rob = scenario.robustness.enabled if robustness is None else robustness
    do_sweep = scenario.sweep is not None and sweep is not False
    names = _stage_names(scenario, do_rob, do_sweep, extra_stages)

    def head(name: str, text: str) -> None:
        progress(f"[{names.index(name) + 1}/{len(names)}] {text}")

    timings: dict[str, float] = {}
    t_all = time.monotonic()
    if scenario.external:
        jobs = _external_notice(scenario, jobs, do_rob, do_sweep, progress)
    # the pool's workers start first: they spawn and import while stage 1 runs
    pool = RunPool(out, scenario.plant, compose=compose, jobs=jobs) if jobs > 1 else None
    runner = Runner(out, scenario.plant, progress, compose=compose)
    loaded: dict[str, Run] = {}  # every run's bag, read once for the metrics and figures
    rob: RobustnessRecord | None = None
    profiles: tuple[ProfileResult, ...] = ()
    sweep_rec: SweepRecord | None = None
    extra: list[ExtraSection] = []
    animations: tuple[AnimationEntry, ...] = ()
    try:
        try:
            training: TrainingSummary | None = None
            if scenario.trains:
                head("stage1", f"stage 1: LQR drives the loop and is recorded "
                     f"({len(scenario.stage1)} run(s))")
                t = time.monotonic()
                bags = stages.stage1(out, scenario, runner, progress)
                timings["stage1"] = time.monotonic() - t

                head("training", "stage 2: training the ANFIS from the stage-1 bags")
                t = time.monotonic()
                training = stages.train_stage(out, scenario, bags, progress)
                timings["training"] = time.monotonic() - t
                check = (math.nan if training.best_check_rmse is None
                         else training.best_check_rmse)
                progress(f"    error obtained {training.error_percent:.4g} % "
                         f"(check RMSE {check:.3g} N)")

            total = len(scenario.test_runs()) * len(scenario.controllers)
            head("tests", f"tests on the graph: {total} runs")
            t = time.monotonic()
            stages.test_stage(out, scenario, runner, progress, pool)
            timings["tests"] = time.monotonic() - t

            if scenario.hardware_tests is not None:
                hw = scenario.hardware_tests
                head("hardware", f"the tests on the hardware profile(s) "
                     f"{', '.join(hw.profiles)} ({hw.runner}; {len(hw.graph_check)} graph "
                     "check(s))")
                t = time.monotonic()
                profiles = beyond_stages.hardware_stage(out, scenario, runner, progress, pool)
                timings["hardware"] = time.monotonic() - t

            if do_rob:
                head("robustness", "robustness study (offline core, with graph re-runs of a "
                     "sample)")
                t = time.monotonic()
                rob = stages.robustness_stage(out, scenario, runner, progress, pool)
                timings["robustness"] = time.monotonic() - t
            else:
                progress("    robustness study skipped")
        finally:
            runner.close()

        if do_sweep:
            head("sweep", "sweep" + (" with TS-LA" if scenario.trains else "")
                 + " (offline, batched core)")
            t = time.monotonic()
            sweep_rec = beyond_stages.sweep_stage(out, scenario, progress)
            timings["sweep"] = time.monotonic() - t
        for stage in extra_stages:
            head(stage.name, f"extra stage {stage.name}")
            t = time.monotonic()
            extra.append(stage.run(out, out / stages.MODEL, progress))
            timings[stage.name] = time.monotonic() - t
        if scenario.animations is not None:
            head("animations", "animations of the tests")
            t = time.monotonic()
            animations = beyond_stages.animation_stage(out, scenario, profiles, progress, pool)
            timings["animations"] = time.monotonic() - t
        if pool is not None:  # the runs its workers read: the report reads no bag twice
            loaded.update({p.resolve().relative_to(out).as_posix(): r
                           for p, r in pool.loaded.items()})
    except BaseException:  # an error or a signal: the pool's runs under way stop in order
        if pool is not None:
            under_way = pool.running()
            if under_way:
                progress(f"stopping runs under way: {', '.join(under_way)}")
            pool.stop_running()
        raise
    finally:
        if pool is not None:
            pool.close()

    head("report", "metrics from the bags, report and figures")
    t = time.monotonic()
    result = build_metrics(out, scenario, training, rob, command=command, profiles=profiles,
                           sweep=sweep_rec, animations=animations,
                           extra_sections=tuple(extra), loaded=loaded)
    write_report(out, result, runs=loaded)  # it shows no timing: written before they end
    timings["report"] = time.monotonic() - t
    timings["total"] = time.monotonic() - t_all
    result = result.with_timings({k: round(v, 1) for k, v in timings.items()})
    write_metrics(out / "metrics.json", result)
    progress(f"done in {timings['total']:.0f} s: {out / 'report.md'}")
    return result


def metrics_digest(result: ExperimentResult) -> str:
    """A stable digest of the measured numbers (for the 'two runs agree' check).

    Every run's response metrics and bag facts except ``duplicates`` (start-up re-sends
    of sample 0, identical values kept once: a fact about the recording, not a response).
    """
    runs = []
    for r in result.runs:
        m = None if r.metrics is None else {k: v for k, v in r.metrics.to_dict().items()
                                            if k != "duplicates"}
        runs.append((r.test, r.controller, json.dumps(m, sort_keys=True)))
    return json.dumps(sorted(runs))
