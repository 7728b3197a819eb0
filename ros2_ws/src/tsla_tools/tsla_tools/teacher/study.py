"""The teacher study end to end: :func:`run_study`.

Per teacher (actuator limit) of the scenario: stage 1 records its controller (any
registered one; default the MPC) (:mod:`.record`), stage 2 trains the ANFIS on those bags
(:mod:`.student`), then the compared controllers (default the LQR), the teacher and the
ANFIS are compared offline (:mod:`.compare`). Writes, under ``out``:

- ``stage1/<teacher>/<episode>/`` bags, ``model/<teacher>.json`` (+ learning curve and
  ``.teacher.json`` setup), ``logs/`` of the graph runs;
- ``study.json`` (:class:`~tsla_tools.teacher.records.StudyRecord`);
- ``teacher.md`` (the report section, :func:`tsla_tools.teacher.report.section`) and
  ``figures/teacher_{comparison,trajectories,coverage}.png``;
- with the stages the scenario enables (:mod:`.stage_run`: regions of attraction, time per
  decision, the student in the realtime graph, the swing-up), their record in
  ``study.json`` and ``figures/teacher_{regions,regions_map,swingup}.png``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from tsla_controllers import registry
from tsla_controllers.mpc import MpcConfig, MpcController, SolveTiming, benchmark
from tsla_plant.actuator import Actuator
from tsla_plant.integrate import Trajectory
from tsla_tools import outdir
from tsla_tools.errors import OutputDirError, ToolError
from tsla_tools.teacher import compare, figures, record, report, stage_figures
from tsla_tools.teacher.checks import STUDENT
from tsla_tools.teacher.lineup import roa_plant
from tsla_tools.teacher.records import StudyRecord, TeacherResult
from tsla_tools.teacher.scenario import TeacherScenario
from tsla_tools.teacher.stage_run import StagesRecord, run_stages
from tsla_tools.teacher.student import train_student
from tsla_tools.types import Progress

STAGE1_SOURCES = ("graph", "offline")
FIGURES = {"comparison": "figures/teacher_comparison.png",
           "trajectories": "figures/teacher_trajectories.png",
           "coverage": "figures/teacher_coverage.png",
           "regions": "figures/teacher_regions.png",
           "regions_map": "figures/teacher_regions_map.png",
           "swingup": "figures/teacher_swingup.png"}
"""Every figure the study may write; the stages' (``regions*``, ``swingup``) only when they
run."""


def stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _load() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return math.nan


MARKER = ".tsla-teacher"
"""Marks a folder as a teacher study's (:mod:`tsla_tools.outdir`)."""
LEGACY_FILES = ("study.json", "teacher.md")
"""What a study wrote before it marked its folder: such a folder counts as a study's."""


def prepare_out(out: Path, overwrite: bool, reuse: bool) -> None:
    """Refuse to mix results (:func:`tsla_tools.outdir.claim`): ``out`` must be new, empty,
    or a previous study's (marked), replaced only with ``overwrite``, or kept with ``reuse``
    (complete stage-1 bags kept, the rest recorded again); a folder the study did not
    write is never written into."""
    if not (out / MARKER).exists() and all((out / f).is_file() for f in LEGACY_FILES):
        (out / MARKER).write_text("created by tsla teacher\n")  # a study from before the mark
    if reuse and (out / MARKER).exists():
        return
    if reuse and out.is_dir() and any(out.iterdir()):
        raise ToolError(f"{out} was not written by tsla teacher (no {MARKER} in it): "
                        "--reuse-stage1 keeps the bags of a previous study only; choose "
                        "another --out")
    try:
        outdir.claim(out, MARKER, "tsla teacher", overwrite or reuse)
    except OutputDirError as exc:
        hint = "" if overwrite else ", or --reuse-stage1 to keep its stage-1 bags"
        raise ToolError(str(exc).replace("or choose another --out",
                                         f"or choose another --out{hint}")) from None


def run_study(scenario: TeacherScenario, out: Path, *, stage1: str = "graph",
              reuse_stage1: bool = False, progress: Progress = stderr,
              realtime: bool = True) -> StudyRecord:
    """Run the whole study (module docstring) and return its record (``realtime``: False
    skips the scenario's realtime stage)."""
    if stage1 not in STAGE1_SOURCES:
        raise ToolError(f"stage1={stage1!r}: use one of {STAGE1_SOURCES}")
    load0 = _load()
    phases = {"stage1": 0.0, "training": 0.0, "comparison": 0.0}
    results: list[TeacherResult] = []
    runs: dict[str, dict[str, Trajectory]] = {}
    volts: dict[str, dict[str, list[float]]] = {}
    titles: dict[str, str] = {}
    points: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    cfg = None
    for i, teacher in enumerate(scenario.teachers):
        name = teacher.controller
        shown = registry.display(name)
        progress(f"[{i + 1}/{len(scenario.teachers)}] teacher {teacher.name}: {shown} at "
                 f"±{teacher.v_max:g} V")
        cfg = compare.reference_mpc(scenario, teacher)
        law = compare.teacher_factory(scenario, teacher)
        t0 = time.monotonic()
        if stage1 == "graph":
            progress(f"  stage 1: {len(teacher.episodes)} episodes on lockstep graphs")
            bags = record.record_graph(out, scenario, teacher, progress, reuse_stage1)
        else:
            progress(f"  stage 1: {len(teacher.episodes)} episodes on the offline loop")
            bags = record.record_offline(out, scenario, teacher, law, progress, reuse_stage1)
        gcheck = None
        if stage1 == "graph":
            plant = compare.plant_of(scenario, teacher)
            ep = teacher.episodes[0]
            gcheck = record.graph_check(bags[ep.name], plant, law, ep, name)
            progress(f"  graph vs offline loop, {ep.name}: max |Δ(state, command)| = "
                     f"{gcheck:.2e}")
        fallen = _fallen(bags, scenario.track_limit, name)
        if fallen:
            progress(f"  WARNING: stage-1 episodes {', '.join(fallen)} fell or left the track: "
                     "their pairs teach the swing; make them gentler")
        phases["stage1"] += time.monotonic() - t0
        t0 = time.monotonic()
        progress(f"  stage 2: training the ANFIS on the {shown}'s bags")
        model = out / "model" / f"{teacher.name}.json"
        student, cov = train_student(scenario, teacher, bags, model, cfg, progress)
        progress(f"    held-out RMSE {student.heldout_rmse:.4f} N over "
                 f"{student.heldout_samples} pairs")
        phases["training"] += time.monotonic() - t0
        t0 = time.monotonic()
        s = compare.setup(scenario, teacher, model)
        progress("  comparison: " + ", ".join(
            "ANFIS" if n == STUDENT else registry.display(n) for n in s.factories))
        ctrl = tuple(compare.evaluate(s, n, progress) for n in s.factories)
        probe = law()
        khz = _khz(probe.config) if isinstance(probe, MpcController) else None
        if khz is not None:
            progress(f"  the same MPC at 1 kHz ({khz[0]} ticks of preview): median solve "
                     f"{1e3 * khz[1].median_s:.2f} ms over {khz[1].n} solves")
        student = dataclasses.replace(student, model=_rel(Path(student.model), out))
        results.append(TeacherResult(teacher.name, teacher.v_max,
                                     tuple(_rel(b, out) for b in bags.values()), cov, student,
                                     ctrl, gcheck, fallen, None if khz is None else khz[1],
                                     name))
        taught = results[-1].result(name)
        others = [c for c in ctrl if c.controller not in (name, STUDENT)]
        base = others[0] if others else taught
        lo, hi = base.roa_phi, taught.roa_phi
        hard = 0.5 * (lo + hi) if hi > lo else 0.95 * hi
        titles[teacher.name] = (f"±{teacher.v_max:g} V, φ₀ = {math.degrees(hard):.1f}° from "
                                "rest" + (f" (between {registry.display(base.controller)}'s "
                                          f"and {shown}'s regions)" if hi > lo else ""))
        runs[teacher.name], volts[teacher.name] = {}, {}
        act = Actuator(s.actuator)
        for key, make in s.factories.items():
            tr = compare.trial(s, make(), (0.0, 0.0, hard, 0.0))
            runs[teacher.name][key] = tr
            volts[teacher.name][key] = [act.voltage(float(u), float(x[1]))
                                        for u, x in zip(tr.commands, tr.states, strict=False)]
        points[teacher.name] = _points(bags, name, cfg)
        phases["comparison"] += time.monotonic() - t0
    assert cfg is not None
    stages, swing = _stages(scenario, out, progress, realtime, phases)
    rec = StudyRecord(scenario.name, cfg.rate_hz, cfg.horizon, cfg.track_limit,
                      tuple(results), compare.definitions(scenario.comparison), phases,
                      (load0, _load()), _source_text(stage1, reuse_stage1), cfg.track_margin,
                      stages)
    write_outputs(out, rec, runs, volts, titles, points)
    if stages is not None:
        write_stage_figures(out, scenario, stages, swing)
    return rec


def _stages(scenario: TeacherScenario, out: Path, progress: Progress, realtime: bool,
            phases: dict[str, float]) -> tuple[StagesRecord | None, Trajectory | None]:
    """The stages after the comparison (:mod:`.stage_run`), if the scenario enables any."""
    st = scenario.stages
    if not any(s.enabled for s in (st.regions, st.timing, st.realtime, st.swingup)):
        return None, None
    t0 = time.monotonic()
    rec, swing = run_stages(scenario, out, progress, realtime)
    phases["stages"] = time.monotonic() - t0
    return rec, swing


def write_stage_figures(out: Path, scenario: TeacherScenario, rec: StagesRecord,
                        swing: Trajectory | None) -> None:
    """The stages' figures (:mod:`.stage_figures`)."""
    if rec.regions is not None and rec.regions.entries:
        stage_figures.plot_regions(rec.regions, out / FIGURES["regions"])
        stage_figures.plot_region_maps(rec.regions, out / FIGURES["regions_map"])
    if rec.swingup is not None and swing is not None:
        act = Actuator(roa_plant(scenario, rec.swingup.v_max).actuator)
        volts = [act.voltage(float(u), float(x[1]))
                 for u, x in zip(swing.commands, swing.states, strict=False)]
        stage_figures.plot_swingup(rec.swingup, swing, volts, out / FIGURES["swingup"])


def _khz(cfg: MpcConfig) -> tuple[int, SolveTiming]:
    """:func:`benchmark` of ``cfg`` discretised at 1 kHz with the same preview time."""
    horizon = max(1, round(cfg.horizon * 1000.0 / cfg.rate_hz))
    fast = dataclasses.replace(cfg, rate_hz=1000.0, horizon=horizon)
    return horizon, benchmark(fast, ticks=15)


def _fallen(bags: dict[str, Path], track_limit: float, controller: str) -> tuple[str, ...]:
    """Episodes whose recorded states leave |phi| < pi/2 or the track."""
    from tsla_tools.training.data import load_bags

    out = []
    for name, bag in bags.items():
        X = load_bags([str(bag)], teacher=controller).X
        if np.max(np.abs(X[:, 2])) >= math.pi / 2 or np.max(np.abs(X[:, 0])) > track_limit:
            out.append(name)
    return tuple(out)


def _rel(path: Path, out: Path) -> str:
    """``path`` relative to the results directory (as written into ``study.json``)."""
    try:
        return str(path.resolve().relative_to(out.resolve()))
    except ValueError:
        return str(path)


def _source_text(stage1: str, reused: bool) -> str:
    base = "recorded on lockstep ROS graphs" if stage1 == "graph" else "on the offline loop"
    return base + (" (complete bags of an earlier run kept)" if reused else "")


def _points(bags: dict[str, Path], controller: str, cfg: MpcConfig
            ) -> tuple[np.ndarray, np.ndarray]:
    """The stage-1 pairs' states and which commands are on the amplifier's limit (the
    reference MPC's force band)."""
    from tsla_tools.training.data import load_bags

    data = load_bags([str(b) for b in bags.values()], teacher=controller)
    band = MpcController(cfg).qp.band
    sat = (np.abs(data.y + band.damping * data.X[:, 1]) >= 0.99 * band.limit
           if band.bounded else np.zeros(data.n, dtype=bool))
    return data.X, sat


def write_outputs(out: Path, rec: StudyRecord, runs: dict[str, dict[str, Trajectory]],
                  volts: dict[str, dict[str, list[float]]], titles: dict[str, str],
                  points: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """``study.json``, the figures and ``teacher.md``."""
    from tsla_tools.analysis.strict_json import write_json

    write_json(out / "study.json", rec.to_dict())
    figures.plot_comparison(rec, out / FIGURES["comparison"])
    figures.plot_trajectories(runs, volts, titles, out / FIGURES["trajectories"],
                              {t.name: t.teacher for t in rec.teachers})
    figures.plot_coverage(points, out / FIGURES["coverage"])
    (out / "teacher.md").write_text(report.section(rec, FIGURES))
