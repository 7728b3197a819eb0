"""The experiment's stages, each on a :class:`.runner.Runner` (lockstep graphs) or offline.

1. :func:`stage1`: the LQR drives the loop under the scenario's disturbances; every topic
   is recorded into ``stage1/<name>/``.
2. :func:`train_stage`: the ANFIS is trained from those bags into ``model/anfis.json``
   (+ learning curve); returns the training record.
3. :func:`test_stage`: every test and controller on a fresh graph, recorded into
   ``runs/<test>/<controller>/``; ``anfis`` is the stage-2 ANFIS, an external controller
   the user's own node (``GraphSpec.external``).
4. :func:`robustness_stage`: the offline study plus a graph re-run of a few of its cases
   (any case: delays and sensors are plant parameters), compared with the offline
   trajectories (true states).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from tsla_tools.analysis import robustness as rb
from tsla_tools.analysis.bag_metrics import load_run
from tsla_tools.experiment.lockstep import Runner
from tsla_tools.experiment.pool import RunJob, RunPool, run_jobs
from tsla_tools.experiment.scenario import Scenario
from tsla_tools.experiment.scenario_parts import STUDENT
from tsla_tools.training.records import TrainingSummary
from tsla_tools.types import Progress

MODEL = Path("model") / "anfis.json"
"""The stage-2 model, relative to the results directory."""


def stage1(out: Path, scenario: Scenario, runner: Runner, progress: Progress) -> list[Path]:
    """Record every stage-1 LQR run; returns the bag directories."""
    bags = []
    for run in scenario.stage1:
        bag = out / "stage1" / run.name
        rec = runner.run(f"stage1_{run.name}", "lqr", bag, run.duration,
                         run.disturbance_params())
        progress(f"    {run.name}: {rec.sim_s:.1f} s simulated in {rec.wall_s:.1f} s")
        bags.append(bag)
    return bags


def train_stage(out: Path, scenario: Scenario, bags: list[Path],
                progress: Progress) -> TrainingSummary:
    """Train the ANFIS from the stage-1 bags; the record's paths are relative to ``out``."""
    from tsla_tools.training.data import load_bags
    from tsla_tools.training.trainer import train_from_dataset

    t = scenario.training
    data = load_bags([str(b) for b in bags], teacher="lqr")

    def on_epoch(epoch: int, train: float, check: float, step: float) -> None:
        if epoch == 1 or epoch % 10 == 0 or epoch == t.epochs:
            progress(f"    epoch {epoch:3d}/{t.epochs}: train RMSE {train:.3e} N, check RMSE "
                     f"{check:.3e} N, step {step:.4g}")

    summary = train_from_dataset(
        data, out / MODEL, epochs=t.epochs, n_mfs=t.mfs, mf=t.mf, method=t.method,
        n_train=t.train, n_check=t.check, seed=t.seed,
        error_tolerance_percent=t.error_tolerance_percent, teacher="lqr",
        trained_by="tsla experiment", progress=on_epoch)
    return summary.relative_to(out)


def test_stage(out: Path, scenario: Scenario, runner: Runner, progress: Progress,
               pool: RunPool | None = None) -> None:
    """Every test run of every controller, one fresh graph each (on ``pool``'s workers
    side by side if given: lockstep runs give the same samples either way)."""
    jobs = [RunJob(f"{test.name}_{ctrl}", ctrl, out / "runs" / test.name / ctrl,
                   test.duration, test.disturbance, out / MODEL if ctrl == STUDENT else None,
                   external=ctrl in scenario.external)
            for test in scenario.test_runs() for ctrl in scenario.controllers]
    run_jobs(jobs, runner, pool, progress)


def robustness_stage(out: Path, scenario: Scenario, runner: Runner,
                     progress: Progress, pool: RunPool | None = None) -> rb.RobustnessRecord:
    """The offline study (heat map in ``figures/robustness.png``) and its graph re-runs
    (on ``pool`` if given).

    The study's controllers are the paper's set, :func:`~tsla_tools.analysis.robustness.
    controllers.default_controllers` (with the trained ANFIS when the scenario trains it),
    then every other controller of the scenario (:func:`~tsla_tools.analysis.robustness.
    controllers.study_controllers`, plugins included) but the external ones (their law is
    outside the project); the graph re-runs are of the ANFIS, else of the first scenario
    controller the study has.
    """
    cfg = scenario.robustness
    impulse, duration = cfg.impulse, cfg.duration
    model = out / MODEL
    controllers = rb.default_controllers(anfis=model if scenario.trains else None)
    extra = [c for c in scenario.with_law() if c not in controllers]
    if extra:
        controllers = {**controllers, **rb.study_controllers(extra)}
    t0 = time.monotonic()
    result = rb.run_study(controllers, impulse=impulse, duration=duration,
                          progress=lambda c, k, v: progress(f"    {c:<18} {k:<5} {v}"))
    offline_s = time.monotonic() - t0
    rb.plot_study(result, out / "figures" / "robustness.png")
    checks: list[rb.GraphCheck] = []
    ctrl = next((c for c in (STUDENT, *scenario.controllers) if c in controllers), "")
    cases = (rb.graph_cross_check_cases(result, n=cfg.graph_check)
             if cfg.graph_check and ctrl else [])
    jobs = [RunJob(f"robustness_{name}_{ctrl}", ctrl, out / "robustness" / name / ctrl,
                   duration, impulse.node_params(), model if ctrl == STUDENT else None,
                   result.case(name).plant_params(rate_hz=200.0, substeps=5))
            for name in cases]
    for name, job, rec in zip(cases, jobs, run_jobs(jobs, runner, pool, progress),
                              strict=True):
        # the true state when the case's sensors are not exact (read by the pool's worker)
        run = load_run(job.bag) if pool is None else pool.run_of(job.bag)
        ref = rb.simulate_case(result.case(name), controllers[ctrl], impulse=impulse,
                               duration=duration)
        n = min(len(run.states), len(ref.states))
        # up to the fall (|phi| > 90 deg, the study's 'diverged'): beyond it the states leave
        # every node's plausibility bounds, and the nodes answer with 0 N or not at all
        fallen = np.flatnonzero(np.abs(ref.deviation[:n, 2]) > np.pi / 2)
        n = int(fallen[0]) + 1 if fallen.size else n
        err = float(np.max(np.abs(run.states[:n] - ref.states[:n])))
        checks.append(rb.GraphCheck(name, ctrl, n, err, rec.wall_s))
        progress(f"    graph check {name}/{ctrl}: max |graph - offline| = {err:.2e}")
    return rb.RobustnessRecord(result, tuple(checks), offline_s)
