"""The experiment's stages beyond the paper (the scenario's sections of :mod:`.beyond`).

- :func:`hardware_stage`: the paper's tests, every controller, on each profile
  of ``hardware_tests`` - on the offline core (:mod:`.offline`, equal to the lockstep graph;
  not the external controllers, whose law is outside the project), with the
  ``graph_check`` runs re-run on the graph and compared, or every run on the graph;
- :func:`sweep_stage`: the sweep file with the trained ANFIS, into ``sweep/``;
- :func:`animation_stage`: one GIF per test (and per profile graph check) into
  ``animations/``.

Each returns the record the report reads (:mod:`tsla_tools.report.profiles`,
:mod:`tsla_tools.report.extras`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import TypedDict

import numpy as np

from tsla_msgs_py.formats import JsonValue
from tsla_plant import hardware
from tsla_tools.analysis.bag_metrics import Run, load_run, run_metrics
from tsla_tools.analysis.strict_json import jsonable
from tsla_tools.experiment import offline
from tsla_tools.experiment.beyond import profile_plant
from tsla_tools.experiment.lockstep import Runner, RunRecord
from tsla_tools.experiment.pool import RunJob, RunPool
from tsla_tools.experiment.scenario import Scenario
from tsla_tools.experiment.scenario_parts import STUDENT, RunPlan
from tsla_tools.report.extras import AnimationEntry, SweepRecord
from tsla_tools.report.profiles import ProfileCheck, ProfileResult
from tsla_tools.report.summary import RunEntry
from tsla_tools.types import PlantValue, Progress

MODEL = Path("model") / "anfis.json"


def _model(out: Path, controller: str) -> Path | None:
    return out / MODEL if controller == STUDENT else None


def hardware_stage(out: Path, scenario: Scenario, runner: Runner, progress: Progress,
                   pool: RunPool | None = None) -> tuple[ProfileResult, ...]:
    """Every profile of ``hardware_tests``: its runs, checks and overlay figures. With a
    ``pool``, the graph checks run on it while this process computes the offline runs."""
    from tsla_tools.report.figures import plot_overlay

    hw = scenario.hardware_tests
    if hw is None:
        return ()
    check_jobs = {(profile, item): _check_job(out, scenario, profile, item)
                  for profile in hw.profiles for item in hw.graph_check}
    started = ({key: pool.submit(job) for key, job in check_jobs.items()}
               if pool is not None else {})
    # offline, the law itself runs: not an external controller's (outside the project)
    run_ctrls = scenario.controllers if hw.runner == "graph" else scenario.with_law()
    results = []
    for profile in hw.profiles:
        plant = profile_plant(scenario.plant, profile)
        cfg = offline.plant_config(plant)
        settings: dict[str, JsonValue] = {
            k: jsonable(v) for k, v in hardware.PROFILES[hardware.HardwareProfile(profile)]
            .items()}
        runs: list[RunEntry] = []
        loaded: dict[str, dict[str, Run]] = {}
        t_start = time.monotonic()
        for plan in scenario.test_runs():
            for ctrl in run_ctrls:
                if hw.runner == "graph":
                    bag = out / "profiles" / profile / "runs" / plan.name / ctrl
                    runner.run(f"{profile}_{plan.name}_{ctrl}", ctrl, bag, plan.duration,
                               plan.disturbance, _model(out, ctrl), plant_base=plant,
                               external=ctrl in scenario.external)
                    run = load_run(bag)
                    rel: str | None = bag.relative_to(out).as_posix()
                else:
                    traj = offline.simulate_run(plant, ctrl, plan.duration, plan.disturbance,
                                                _model(out, ctrl))
                    run, rel = offline.trajectory_run(traj, cfg), None
                m = run_metrics(run, scenario.metrics,
                                upright_band_deg=scenario.upright_bands().get(plan.name))
                runs.append(RunEntry(plan.name, ctrl, rel, m))
                loaded.setdefault(plan.name, {})[ctrl] = run
                progress(f"    {profile} {plan.name}/{ctrl} ({hw.runner}): "
                         f"{m.response.verdict.value}, max |phi| "
                         f"{m.response.peak_phi_deg:.3g} deg")
        elapsed = time.monotonic() - t_start
        figures = {}
        for test, ctrls in loaded.items():
            t0 = next(r.metrics.response.t0_s for r in runs
                      if r.test == test and r.metrics is not None)
            png = plot_overlay(ctrls, out / "figures" / f"{profile}_{test}_overlay.png",
                               f"All controllers on {profile}: {test.replace('_', ' ')} test "
                               "(true state)", t0, actuator=cfg.actuator,
                               command_delay=cfg.command_delay)
            figures[test] = png.relative_to(out).as_posix()
        checks = []
        for item in hw.graph_check:
            job = check_jobs[(profile, item)]
            future = started.get((profile, item))
            if future is not None and pool is not None:
                rec = pool.result(job, future)
                graph = pool.run_of(job.bag)
            else:
                rec = job.run_on(runner)
                graph = load_run(job.bag)
            checks.append(_graph_check(out, scenario, profile, plant, item, runs, progress,
                                       rec, graph))
        results.append(ProfileResult(profile, hw.runner, settings, tuple(runs), tuple(checks),
                                     figures, round(elapsed, 3)))
    return tuple(results)


def _plan(scenario: Scenario, test: str) -> RunPlan:
    return next(p for p in scenario.test_runs() if p.name == test)


def _check_job(out: Path, scenario: Scenario, profile: str, item: str) -> RunJob:
    """The graph run that re-runs offline profile run ``item`` (``test/controller``)."""
    test, _, ctrl = item.partition("/")
    plan = _plan(scenario, test)
    return RunJob(f"{profile}_check_{test}_{ctrl}", ctrl,
                  out / "profiles" / profile / "graph_check" / test / ctrl, plan.duration,
                  plan.disturbance, _model(out, ctrl),
                  plant_base=profile_plant(scenario.plant, profile))


def _graph_check(out: Path, scenario: Scenario, profile: str,
                 plant: dict[str, PlantValue], item: str, runs: list[RunEntry],
                 progress: Progress, rec: RunRecord, graph: Run) -> ProfileCheck:
    """Compare one offline profile run with its graph re-run (``rec``, read into
    ``graph``): true states and metrics."""
    test, _, ctrl = item.partition("/")
    plan = _plan(scenario, test)
    bag = out / "profiles" / profile / "graph_check" / test / ctrl
    traj = offline.simulate_run(plant, ctrl, plan.duration, plan.disturbance, _model(out, ctrl))
    ref = offline.trajectory_run(traj, offline.plant_config(plant))
    n = min(graph.n, ref.n)
    err = float(np.max(np.abs(graph.states[:n] - ref.states[:n]))) if n else float("inf")
    gm = run_metrics(graph, scenario.metrics,
                     upright_band_deg=scenario.upright_bands().get(test))
    om = next(r.metrics for r in runs if r.test == test and r.controller == ctrl)
    same = om is not None and _same(gm.response.to_dict(), om.response.to_dict()) and \
        gm.state_source == om.state_source and graph.n == ref.n
    progress(f"    graph check {profile} {item}: max |graph - offline| = {err:.2e} "
             f"(true state, {n} samples), metrics identical: {same}")
    return ProfileCheck(test, ctrl, bag.relative_to(out).as_posix(), n, err, same, gm,
                        round(rec.wall_s, 3))


def _same(a: Mapping[str, object], b: Mapping[str, object]) -> bool:
    import json

    return json.dumps(jsonable(a), sort_keys=True) == json.dumps(jsonable(b), sort_keys=True)


def sweep_stage(out: Path, scenario: Scenario, progress: Progress) -> SweepRecord | None:
    """The scenario's sweep with the trained ANFIS (``out/sweep/``)."""
    from tsla_tools.sweep import load_spec, run_sweep

    opts = scenario.sweep
    if opts is None:
        return None
    spec = load_spec(opts.path(scenario.path))
    student = [STUDENT] if scenario.trains else []  # the trained ANFIS joins the file's
    names = opts.controllers or tuple(dict.fromkeys([*spec.controllers, *student]))
    spec = spec.with_controllers(list(names))
    last = [-1.0]

    def report(done: int, total: int, elapsed: float) -> None:
        if done >= total or done / max(total, 1) - last[0] >= 0.25:
            last[0] = done / max(total, 1)
            progress(f"    sweep {spec.name}: {done}/{total} runs in {elapsed:.0f} s")

    result = run_sweep(spec, out / "sweep", anfis=out / MODEL if STUDENT in names else None,
                       overwrite=True, progress=report, yes=True)
    cols = result.table
    verdicts: dict[str, dict[int, str]] = {}
    for case, ctrl, verdict in zip(cols["case"], cols["controller"], cols["verdict"],
                                   strict=True):
        verdicts.setdefault(str(ctrl), {})[int(case)] = str(verdict)
    tsla = verdicts.get(STUDENT, {})
    same = {c: sum(1 for k, v in vs.items() if tsla.get(k) == v)
            for c, vs in verdicts.items() if c != STUDENT}
    figures = tuple(p.relative_to(out).as_posix() for p in result.figures)
    return SweepRecord.create(result.summary, "sweep", figures, same)


class _AnimationArgs(TypedDict):
    """The keyword arguments of :func:`tsla_tools.view.animate.animate_bag` one GIF takes."""

    start: float
    seconds: float
    fps: float
    width: int
    height: int
    title: str


def animation_stage(out: Path, scenario: Scenario, profiles: tuple[ProfileResult, ...],
                    progress: Progress, pool: RunPool | None = None
                    ) -> tuple[AnimationEntry, ...]:
    """One GIF per test (the run of ``animations.controller``), and one per profile graph
    check, ``before`` s before the onset for ``seconds`` s (on ``pool``'s workers if
    given, side by side)."""
    from tsla_tools.view.animate import animate_bag

    opts = scenario.animations
    if opts is None:
        return ()
    jobs: list[tuple[str, str, str, Path, float]] = []
    main = str(scenario.plant.get(hardware.PROFILE, hardware.HardwareProfile.IDEAL.value))
    for plan in scenario.test_runs():
        onset = _onset(plan)
        jobs.append((plan.name, opts.controller, f"{opts.controller}, {main}",
                     out / "runs" / plan.name / opts.controller, onset))
    for prof in profiles:
        for c in prof.checks:
            jobs.append((c.test, c.controller, f"{c.controller}, {prof.profile} (graph)",
                         out / c.bag, _onset(_plan(scenario, c.test))))
    entries = []
    calls = []
    for test, ctrl, label, bag, onset in jobs:
        start = max(0.0, onset - opts.before)
        name = label.split(", ", 1)[1].split(" ")[0]
        gif = out / "animations" / f"{test}_{ctrl}_{name}.gif"
        args: _AnimationArgs = {"start": start, "seconds": opts.seconds, "fps": opts.fps,
                                "width": opts.width, "height": opts.height,
                                "title": f"{test.replace('_', ' ')}: {label}"}
        calls.append((gif, None if pool is None else pool.call(animate_bag, bag, gif, **args),
                      args))
    for (test, ctrl, label, bag, _start), (gif, future, args) in zip(jobs, calls,
                                                                     strict=True):
        rec = animate_bag(bag, gif, **args) if future is None else future.result()
        entries.append(AnimationEntry(test, ctrl, label, gif.relative_to(out).as_posix(),
                                      bag.relative_to(out).as_posix(), rec.frames, rec.fps,
                                      rec.start_s, rec.seconds, rec.width, rec.height,
                                      gif.stat().st_size, rec.with_truth))
        progress(f"    {gif.relative_to(out)}: {rec.frames} frames, "
                 f"{gif.stat().st_size / 1e3:.0f} kB")
    return tuple(entries)


def _onset(plan: RunPlan) -> float:
    """The disturbance onset of a test run [s]: its first impulse, or 0 for noise."""
    times = plan.disturbance.get("impulse.times", [])
    firsts = [t for t in times if isinstance(t, (int, float)) and t >= 0] \
        if isinstance(times, list) else []
    return float(min(firsts)) if firsts else 0.0
