"""The scenario schema: the readers of the paper's sections of a decoded YAML document
(``stage1``, ``training``, ``tests``, ``metrics``, ``robustness``), each giving its record
of :mod:`.scenario_parts` and adding what is wrong to the document's
:class:`~.schema.Problems`; :func:`.scenario.parse_scenario` assembles them (one
:class:`tsla_tools.errors.SchemaError` listing every problem with its key path).

Bounds (all times in seconds): run durations in (0, 3600]; impulse widths in (0, 60];
onsets inside their run; magnitudes > 0 and distinct (each names a test folder);
noise power in [0, 1000], sample time in (0, 10]; seeds in [0, 2^32); ``training.epochs``
in [1, 10000], ``mfs`` in [2, 6]; ``tests.response.upright_band_deg`` in (0, 90].
Controllers are any registered names (:mod:`tsla_controllers.registry`) but a
``needs_model`` one other than ``anfis`` (the only model the experiment trains), or names
listed in ``external`` (nodes of the user's own, :mod:`.scenario_controllers`);
``stage1`` is required exactly when ``anfis`` is listed. Plant parameters are the plant
node's flat names, typed from :class:`tsla_plant.config.PlantConfig`'s fields and checked by
:meth:`PlantConfig.from_flat`; the ones the experiment sets itself are refused.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from tsla_controllers.anfis.membership import MF_TYPES
from tsla_controllers.anfis.training import METHODS
from tsla_tools.analysis.records import U_SOURCES, MetricOptions
from tsla_tools.analysis.robustness.cases import ImpulseSpec
from tsla_tools.experiment import schema as s
from tsla_tools.experiment.scenario_parts import (
    RESPONSE,
    STUDENT,
    ImpulseTest,
    NoiseTest,
    ResponseTest,
    RobustnessOptions,
    Stage1Run,
    StageImpulse,
    StageNoise,
    TrainingOptions,
    run_name,
)
from tsla_tools.training import limits

MAX_DURATION = 3600.0
MAX_SEED = limits.SEED[1]
TARGETS = ("pole", "cart")


def _duration(v: object, path: str, p: s.Problems) -> float | None:
    return s.number(v, path, p, 0.0, MAX_DURATION, lo_open=True, unit="s")


def _get(m: Mapping[str, object] | None, key: str, default: object = None) -> object:
    return default if m is None else m.get(key, default)


def _stage_run(v: object, path: str, p: s.Problems) -> Stage1Run | None:
    m = s.mapping(v, path, p, ("name", "duration", "impulse", "noise"), ("name", "duration"))
    if m is None:
        return None
    name = s.safe_name(m.get("name"), s.join(path, "name"), p) if "name" in m else None
    dur = _duration(m["duration"], s.join(path, "duration"), p) if "duration" in m else None
    imp = noise = None
    if m.get("impulse") is not None:
        ip = s.join(path, "impulse")
        im = s.mapping(m["impulse"], ip, p, ("target", "magnitude", "width", "times"),
                       ("target", "magnitude", "width", "times"))
        if im is not None:
            target = s.string(im.get("target"), s.join(ip, "target"), p, TARGETS)
            mag = s.number(im.get("magnitude"), s.join(ip, "magnitude"), p, -1e6, 1e6)
            width = s.number(im.get("width"), s.join(ip, "width"), p, 0, 60, lo_open=True,
                             unit="s")
            times = s.number_list(im.get("times"), s.join(ip, "times"), p, 0,
                                  dur if dur is not None else MAX_DURATION, hi_open=True,
                                  unit="s, inside the run")
            if None not in (target, mag, width, times):
                assert target is not None and mag is not None and width is not None
                assert times is not None
                imp = StageImpulse(target, mag, width, times)
    if m.get("noise") is not None:
        noise = _stage_noise(m["noise"], s.join(path, "noise"), p, dur)
    if name is None or dur is None:
        return None
    return Stage1Run(name, dur, imp, noise)


def _stage_noise(v: object, path: str, p: s.Problems, dur: float | None) -> StageNoise | None:
    keys = ("enabled", "target", "power", "ts", "seed", "start", "stop")
    nm = s.mapping(v, path, p, keys, ("target", "power", "ts", "seed"))
    if nm is None:
        return None
    target = s.string(nm.get("target"), s.join(path, "target"), p, TARGETS)
    power = s.number(nm.get("power"), s.join(path, "power"), p, 0, 1e3, unit="N² s or N² m² s")
    ts = s.number(nm.get("ts"), s.join(path, "ts"), p, 0, 10, lo_open=True, unit="s")
    seed = s.integer(nm.get("seed"), s.join(path, "seed"), p, 0, MAX_SEED)
    enabled = s.boolean(nm.get("enabled", True), s.join(path, "enabled"), p)
    start = s.number(nm.get("start", 0.0), s.join(path, "start"), p, 0,
                     dur if dur is not None else MAX_DURATION, hi_open=True, unit="s")
    stop = (None if nm.get("stop") is None
            else s.number(nm["stop"], s.join(path, "stop"), p, 0, unit="s, 0 = never"))
    if None in (target, power, ts, seed, enabled, start):
        return None
    assert target is not None and power is not None and ts is not None and seed is not None
    assert enabled is not None and start is not None
    return StageNoise(target, power, ts, seed, enabled, start, stop)


def parse_training(v: object, p: s.Problems) -> TrainingOptions:
    d = TrainingOptions()
    m = s.mapping(v, "training", p, [f.name for f in dataclasses.fields(TrainingOptions)]
                  ) if v is not None else None
    ints = {key: s.integer(_get(m, key, getattr(d, key)), f"training.{key}", p, *bounds)
            for key, bounds in (("epochs", limits.EPOCHS), ("mfs", limits.MFS),
                                ("train", limits.TRAIN), ("check", limits.CHECK),
                                ("seed", limits.SEED))}
    mf = s.string(_get(m, "mf", d.mf), "training.mf", p, list(MF_TYPES))
    method = s.string(_get(m, "method", d.method), "training.method", p, METHODS)
    tolerance = s.number(_get(m, "error_tolerance_percent", d.error_tolerance_percent),
                         "training.error_tolerance_percent", p, 0, 100, unit="%")
    if None in ints.values() or mf is None or method is None or tolerance is None:
        return d
    return TrainingOptions(mf=mf, method=method, error_tolerance_percent=tolerance,
                           **{k: int(x or 0) for k, x in ints.items()})


def parse_impulse_test(v: object, p: s.Problems) -> ImpulseTest | None:
    path = "tests.impulse"
    keys = ("target", "time", "width", "magnitudes", "unit", "duration")
    m = s.mapping(v, path, p, keys, ("target", "time", "width", "magnitudes", "duration"))
    if m is None:
        return None
    dur = _duration(m.get("duration"), s.join(path, "duration"), p) if "duration" in m else None
    target = s.string(m.get("target"), s.join(path, "target"), p, TARGETS) \
        if "target" in m else None
    t = (s.number(m["time"], s.join(path, "time"), p, 0, dur or MAX_DURATION, hi_open=True,
                  unit="s, inside the run") if "time" in m else None)
    width = (s.number(m["width"], s.join(path, "width"), p, 0, 60, lo_open=True, unit="s")
             if "width" in m else None)
    unit = s.number(m.get("unit", 1.0), s.join(path, "unit"), p, 0, 1e3, lo_open=True)
    mags = (s.number_list(m["magnitudes"], s.join(path, "magnitudes"), p, 0, 1e6,
                          lo_open=True) if "magnitudes" in m else None)
    if mags is not None:
        names = [run_name("impulse", x) for x in mags]
        for i, name in enumerate(names):
            if name in names[:i]:
                p.add(s.join(s.join(path, "magnitudes"), i),
                      f"{mags[i]:g} repeats an earlier magnitude (test {name!r})")
            else:
                s.safe_name(name, s.join(s.join(path, "magnitudes"), i), p)
    if None in (dur, target, t, width, unit, mags):
        return None
    assert dur is not None and target is not None and t is not None and width is not None
    assert unit is not None and mags is not None
    return ImpulseTest(target, t, width, mags, unit, dur)


def parse_noise_test(v: object, p: s.Problems) -> NoiseTest | None:
    path = "tests.noise"
    keys = ("target", "power", "ts", "seed", "duration")
    m = s.mapping(v, path, p, keys, keys)
    if m is None:
        return None
    target = s.string(m.get("target"), s.join(path, "target"), p, TARGETS) \
        if "target" in m else None
    power = (s.number(m["power"], s.join(path, "power"), p, 0, 1e3) if "power" in m else None)
    ts = (s.number(m["ts"], s.join(path, "ts"), p, 0, 10, lo_open=True, unit="s")
          if "ts" in m else None)
    seed = s.integer(m["seed"], s.join(path, "seed"), p, 0, MAX_SEED) if "seed" in m else None
    dur = _duration(m["duration"], s.join(path, "duration"), p) if "duration" in m else None
    if None in (target, power, ts, seed, dur):
        return None
    assert target is not None and power is not None and ts is not None
    assert seed is not None and dur is not None
    return NoiseTest(target, power, ts, seed, dur)


def parse_response_test(v: object, p: s.Problems) -> ResponseTest | None:
    path = s.join("tests", RESPONSE)
    m = s.mapping(v, path, p, ("duration", "upright_band_deg"), ("duration",))
    if m is None:
        return None
    dur = _duration(m["duration"], s.join(path, "duration"), p) if "duration" in m else None
    band = s.number(m.get("upright_band_deg", ResponseTest.upright_band_deg),
                    s.join(path, "upright_band_deg"), p, 0, 90, lo_open=True, unit="deg")
    if dur is None or band is None:
        return None
    return ResponseTest(dur, band)


METRIC_BOUNDS: dict[str, tuple[float, float, bool, bool]] = {
    # name: (low, high, low open, high open)
    "settling_fraction": (0, 1, True, True), "phi_band_floor_deg": (0, 90, False, False),
    "x_band_floor_m": (0, 100, False, False), "rise_low": (0, 1, True, True),
    "rise_high": (0, 1, True, False), "ss_fraction": (0, 0.5, True, False),
    "drift_factor": (1, 100, True, False), "drift_threshold_x_m": (0, 100, False, False),
    "drift_threshold_phi_deg": (0, 180, False, False), "diverge_deg": (0, 180, True, False),
}


def parse_metrics(v: object, p: s.Problems) -> MetricOptions:
    d = MetricOptions()
    if v is None:
        return d
    m = s.mapping(v, "metrics", p, [f.name for f in dataclasses.fields(MetricOptions)])
    if m is None:
        return d
    vals: dict[str, float | None] = {}
    for key, (lo, hi, lo_open, hi_open) in METRIC_BOUNDS.items():
        raw = m.get(key)
        vals[key] = (getattr(d, key) if raw is None else
                     s.number(raw, s.join("metrics", key), p, lo, hi, lo_open=lo_open,
                              hi_open=hi_open))
    window = (None if m.get("window") is None else
              s.number(m["window"], "metrics.window", p, 0, MAX_DURATION, lo_open=True,
                       unit="s"))
    u_source = s.string(m.get("u_source", d.u_source), "metrics.u_source", p, U_SOURCES)
    q = (None if m.get("Q") is None else s.number_list(m["Q"], "metrics.Q", p, 0, 1e9))
    if q is not None and len(q) != 4:
        p.add("metrics.Q", f"needs the 4 diagonal weights, got {len(q)}")
        q = None
    r = None if m.get("R") is None else s.number(m["R"], "metrics.R", p, 0, 1e9, lo_open=True)
    rl, rh = vals["rise_low"], vals["rise_high"]
    if rl is not None and rh is not None and not rl < rh:
        p.add("metrics.rise_low", f"{rl:g} must be below rise_high={rh:g}")
    if None in vals.values() or u_source is None:
        return d
    return dataclasses.replace(d, window=window, u_source=u_source,
                               Q=None if q is None else (q[0], q[1], q[2], q[3]), R=r,
                               **{k: float(x or 0.0) for k, x in vals.items()})


def parse_robustness(v: object, p: s.Problems, imp: ImpulseTest | None) -> RobustnessOptions:
    d = RobustnessOptions()
    keys = ("enabled", "duration", "impulse", "graph_check")
    m = s.mapping(v, "robustness", p, keys) if v is not None else None
    enabled = s.boolean(_get(m, "enabled", d.enabled), "robustness.enabled", p)
    dur = _duration(_get(m, "duration", d.duration), "robustness.duration", p)
    graph = s.integer(_get(m, "graph_check", d.graph_check), "robustness.graph_check", p, 0, 12)
    spec = _get(m, "impulse")
    path = "robustness.impulse"
    im = (s.mapping(spec, path, p, ("target", "magnitude", "width", "time"))
          if spec is not None else None)
    base = (ImpulseSpec() if imp is None else
            ImpulseSpec(target=imp.target, magnitude=max(imp.magnitudes) * imp.unit,
                        width=imp.width, time=ImpulseSpec().time))
    target = s.string(_get(im, "target", base.target), s.join(path, "target"), p, TARGETS)
    mag = s.number(_get(im, "magnitude", base.magnitude), s.join(path, "magnitude"), p,
                   -1e6, 1e6)
    width = s.number(_get(im, "width", base.width), s.join(path, "width"), p, 0, 60,
                     lo_open=True, unit="s")
    t = s.number(_get(im, "time", base.time), s.join(path, "time"), p, 0,
                 dur if dur is not None else MAX_DURATION, hi_open=True,
                 unit="s, inside the run")
    if None in (enabled, dur, graph, target, mag, width, t):
        return d
    assert enabled is not None and dur is not None and graph is not None
    assert target is not None and mag is not None and width is not None and t is not None
    return RobustnessOptions(enabled, dur, ImpulseSpec(target, mag, width, t), graph)


def _excites(run: Stage1Run) -> bool:
    """Whether a stage-1 run disturbs the loop (else its data cannot train the ANFIS)."""
    knocks = run.impulse is not None and run.impulse.magnitude != 0 and bool(run.impulse.times)
    noise = run.noise is not None and run.noise.enabled and run.noise.power > 0
    return knocks or noise


def parse_stage1(runs: object, p: s.Problems, trains: bool | None) -> list[Stage1Run]:
    """``stage1:``: required (and used) when the scenario trains the ANFIS (``trains``;
    None: unknown, the controllers have problems of their own). Its runs are checked in
    every case."""
    stage1: list[Stage1Run] = []
    if runs is None or runs == []:
        if trains:
            what = "missing" if runs is None else "expected a non-empty list of LQR runs"
            p.add("stage1", f"{what}: the {STUDENT} controller is trained from the stage-1 "
                  f"LQR runs; add stage1 (see scenarios/paper.yaml), or remove {STUDENT} "
                  "from controllers")
        return stage1
    if not isinstance(runs, list):
        p.add("stage1", f"expected a non-empty list of LQR runs, got {s.tname(runs)}")
        return stage1
    if trains is False:
        p.add("stage1", f"its runs only train the {STUDENT} controller, which is not among "
              f"the controllers: add {STUDENT} to controllers, or remove stage1")
    for i, run in enumerate(runs):
        r = _stage_run(run, s.join("stage1", i), p)
        if r is not None and r.name in [x.name for x in stage1]:
            p.add(s.join(s.join("stage1", i), "name"), f"{r.name!r} is used twice")
        elif r is not None:
            stage1.append(r)
    if stage1 and len(stage1) == len(runs) and not any(_excites(r) for r in stage1):
        p.add("stage1", "no run has a knock (impulse with a non-zero magnitude) or "
              "noise (enabled, power > 0): undisturbed runs cannot train the ANFIS "
              "(tsla train would refuse them); add an impulse or noise to a run")
    return stage1 if trains else []
