"""Running sweeps: executors agree, outputs round-trip, resume works.

Small sweeps (a few dozen short runs) keep the suite fast on 2 shared cores.
"""

from __future__ import annotations

import json
import math
import multiprocessing
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tsla_tools.analysis import robustness as rb
from tsla_tools.sweep import (
    SweepRunError,
    SweepSummary,
    SweepTooLargeError,
    parse_spec,
    read_table,
    run_sweep,
)
from tsla_tools.sweep.runner import MANIFEST


def test_in_process_equals_forked_workers_and_the_study(small_spec: Any,
                                                         tables_equal: Any) -> None:
    spec = small_spec()
    one = run_sweep(spec, None, workers=1, progress=False)
    two = run_sweep(spec, None, workers=2, progress=False)
    assert two.summary.scheduler.startswith("local (2")
    tables_equal(one.table, two.table)
    assert not multiprocessing.active_children()
    t = one.table
    assert t["case"].tolist() == list(range(12)) * 2
    assert t["controller"].tolist() == ["lqr"] * 12 + ["pid"] * 12
    # every row is the robustness study's rating of that plant
    imp = rb.ImpulseSpec(target="pole", magnitude=0.4, width=0.1, time=0.5)
    factories = rb.default_controllers()
    for row in (0, 5, 11, 12, 17, 23):
        case = rb.Case("c", "", rb.scaled_pendulum(float(t["model.pole_mass:scale"][row]),
                                                   float(t["model.pole_length:scale"][row])))
        ref = rb.run_case(case, factories[str(t["controller"][row])], impulse=imp,
                          duration=2.0, track_limit=0.3)
        assert t["verdict"][row] == ref.verdict
        for col, key in (("peak_phi_deg", "peak_phi_deg"), ("effort_u2", "effort_u2"),
                         ("settling_time_s", "settling_time_s"), ("peak_x_m", "peak_x_m")):
            want = float(ref.metrics.get(key))
            assert t[col][row] == pytest.approx(want, rel=1e-12, abs=1e-12) or (
                math.isinf(want) and math.isinf(t[col][row])), (row, col)


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_outputs_round_trip(tmp_path: Path, fmt: str, small_spec: Any,
                            tables_equal: Any) -> None:
    spec = small_spec(format=fmt)
    res = run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    out = tmp_path / "out"
    table = read_table(out / f"cases.{fmt}")
    tables_equal(res.table, table)
    summary = SweepSummary.read(out / "summary.json")
    assert summary == res.summary and summary.n_runs == 24
    counts = summary.controller("lqr")
    assert counts.runs == 12 and counts.stable + counts.tripped + counts.diverged == 12
    assert counts.stable == int(np.sum((table["controller"] == "lqr")
                                       & (table["verdict"] == "stable")))
    assert json.loads((out / "summary.json").read_text())["schema"] == "tsla-sweep/1"
    figs = [out / f for f in summary.files["figures"]]
    assert {f.name for f in figs} >= {
        "region_lqr__model.pole_mass__model.pole_length.png",
        "region_pid__model.pole_mass__model.pole_length.png",
        "boundaries__model.pole_mass__model.pole_length.png", "stable_fraction.png"}
    assert all(f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in figs)
    assert not (out / "chunks").exists()
    assert json.loads((out / MANIFEST).read_text())["status"] == "complete"


class _Stop(KeyboardInterrupt):
    pass


@pytest.mark.parametrize("workers", [1, 2])
def test_interrupted_sweep_keeps_its_chunks_and_resumes(tmp_path: Path, workers: int,
                                                         small_spec: Any,
                                                         tables_equal: Any) -> None:
    spec = small_spec()
    out = tmp_path / "out"
    calls = []

    def stop_after_first(done: int, total: int, elapsed: float) -> None:
        calls.append(done)
        if len(calls) == 2:  # the initial report, then the first finished chunk
            raise _Stop

    with pytest.raises(_Stop):
        run_sweep(spec, out, workers=workers, progress=stop_after_first)
    assert not multiprocessing.active_children()
    kept = sorted((out / "chunks").glob("*.npz"))
    assert len(kept) >= 1 and not list((out / "chunks").glob("*.tmp*"))
    with pytest.raises(SweepRunError, match="--resume"):
        run_sweep(spec, out, workers=1, progress=False)
    with pytest.raises(SweepRunError, match="different sweep"):
        run_sweep(small_spec(duration=3.0), out, resume=True, progress=False)
    resumed = run_sweep(spec, out, workers=workers, resume=True, progress=False)
    assert resumed.summary.chunks_resumed == len(kept) and resumed.summary.chunks == 6
    fresh = run_sweep(spec, None, workers=1, progress=False)
    tables_equal(resumed.table, fresh.table)
    again = run_sweep(spec, out, resume=True, progress=False)  # complete: nothing to run
    tables_equal(again.table, fresh.table)
    run_sweep(spec, out, overwrite=True, workers=1, progress=False, figures=False)
    with pytest.raises(SweepRunError, match="no sweep to continue"):
        run_sweep(spec, tmp_path / "empty", resume=True, progress=False)


def test_size_needs_confirmation(small_spec: Any) -> None:
    spec = small_spec(confirm_above=10)
    with pytest.raises(SweepTooLargeError, match=r"24 runs .* exceed confirm_above=10: "
                                            r"confirm with --yes"):
        run_sweep(spec, None, progress=False)
    assert run_sweep(spec, None, yes=True, workers=1, progress=False).summary.n_runs == 24


def test_monte_carlo_with_actuator_delay_and_noise_axes(tmp_path: Path) -> None:
    spec = parse_spec({
        "name": "mc", "mode": "monte_carlo", "samples": 10, "seed": 5,
        "controllers": ["lqr"], "nominal": {"actuator.kind": "dc_motor"},
        "parameters": {"actuator.v_max": {"min": 2.0, "max": 12.0},
                       "delay.command_ticks": {"values": [0, 1, 3]},
                       "noise.power": {"min": 0.0, "max": 1e-4},
                       "initial.phi": {"min": -0.1, "max": 0.1}},
        "disturbance": {"impulse": None, "noise": {"power": 1e-5, "ts": 0.01,
                                                   "per_case_seed": True}},
        "duration": 1.5}, "mc.yaml")
    res = run_sweep(spec, tmp_path / "mc", workers=1, progress=False)
    t = res.table
    assert len(t["case"]) == 10 and set(t["delay.command_ticks"].tolist()) <= {0, 1, 3}
    assert (tmp_path / "mc" / "figures" / "stable_fraction.png").exists()
    # each row equals the per-case core's run of that case
    from tsla_controllers.lqr import LqrController
    from tsla_plant.actuator import ActuatorKind, ActuatorParams
    from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule
    from tsla_plant.integrate import integrate
    from tsla_plant.params import PendulumParams

    for i in (0, 7):
        sched = DisturbanceSchedule([], BandLimitedWhiteNoise(float(t["noise.power"][i]), 0.01,
                                                              seed=23341 + i))
        traj = integrate(1.5, PendulumParams(),
                         initial_state=[0, 0, math.pi + float(t["initial.phi"][i]), 0],
                         controller=LqrController(), disturbance=sched.value,
                         actuator=ActuatorParams(kind=ActuatorKind.DC_MOTOR,
                                                 v_max=float(t["actuator.v_max"][i])),
                         delay_ticks=int(t["delay.command_ticks"][i]))
        peak_x = float(np.max(np.abs(traj.states[:, 0])))
        if t["verdict"][i] == "stable":
            assert t["peak_x_m"][i] == pytest.approx(peak_x, rel=1e-12)


def test_sweep_over_the_hardware_profile_equals_the_per_case_core() -> None:
    """Sensor quality x dry friction on the ip02 profile; rows checked against integrate()."""
    from tsla_controllers.lqr import LqrController
    from tsla_plant.hardware import command_delay, resolve, sensor_params
    from tsla_plant.integrate import integrate

    spec = parse_spec({
        "name": "hw", "mode": "grid", "controllers": ["lqr"],
        "nominal": {"hardware.profile": "ip02"},
        "parameters": {"encoder.pole_resolution": {"values": [0.0015, 0.02]},
                       "model.coulomb_friction": {"values": [0.0, 0.3]},
                       "sensor_noise.pole_std": {"values": [0.0, 0.002]}},
        "disturbance": {"impulse": {"target": "pole", "magnitude": 0.3, "width": 0.1,
                                    "time": 0.5}},
        "duration": 2.0}, "hw.yaml")
    res = run_sweep(spec, None, workers=1, progress=False)
    t = res.table
    nom = spec.nominal
    for i in range(8):
        flat = resolve({"hardware.profile": "ip02",
                        "encoder.pole_resolution": float(t["encoder.pole_resolution"][i]),
                        "sensor_noise.pole_std": float(t["sensor_noise.pole_std"][i])})
        pend = nom.pendulum.replace(coulomb_friction=float(t["model.coulomb_friction"][i]))
        from tsla_plant.disturbance import DisturbanceSchedule, Impulse

        sched = DisturbanceSchedule([Impulse(0.3, 0.1, "pole", time=0.5)])
        ref = integrate(2.0, pend, controller=LqrController(), disturbance=sched.value,
                        actuator=nom.actuator, delay_ticks=command_delay(flat),
                        sensors=sensor_params(flat))
        window = ref.t >= 0.5 - 1e-12
        if t["verdict"][i] == "stable":
            want = math.degrees(float(np.max(np.abs(ref.deviation[window, 2]))))
            assert t["peak_phi_deg"][i] == pytest.approx(want, rel=1e-12)
    assert set(t["verdict"].tolist()) <= {"stable", "tripped", "diverged"}


@pytest.mark.slow
def test_library_call_with_an_anfis_model(tmp_path: Path, small_spec: Any,
                                          tables_equal: Any) -> None:
    """The report's use: the shipped sweep's spec plus the ANFIS, in a few lines; a model
    object and a model file give the same rows, equal to the study's rating."""
    from tsla_controllers.anfis import save_model, train_anfis

    rng = np.random.default_rng(0)
    X = rng.normal(size=(300, 4)) * [0.05, 0.2, 0.05, 0.3]
    y = -X @ np.array([-34.641, -20.726, 67.034, 13.088])
    model = train_anfis(X, y, epochs=2).model
    path = tmp_path / "anfis.json"
    save_model(model, path)
    spec = small_spec().with_controllers(["lqr", "anfis"])
    a = run_sweep(spec, None, anfis=model, workers=1, progress=False)
    b = run_sweep(spec, None, anfis=str(path), workers=1, progress=False)
    tables_equal(a.table, b.table)
    t = a.table
    imp = rb.ImpulseSpec(target="pole", magnitude=0.4, width=0.1, time=0.5)
    for row in (12,):
        assert t["controller"][row] == "anfis"
        case = rb.Case("c", "", rb.scaled_pendulum(float(t["model.pole_mass:scale"][row]),
                                                   float(t["model.pole_length:scale"][row])))
        ref = rb.run_case(case, rb.anfis_factory(model), impulse=imp, duration=2.0,
                          track_limit=0.3)
        assert t["verdict"][row] == ref.verdict
        assert t["peak_phi_deg"][row] == pytest.approx(float(ref.metrics.get("peak_phi_deg")),
                                                      rel=1e-12)
    from tsla_tools.sweep import SweepSpecError

    with pytest.raises(SweepSpecError, match=r"controllers\.anfis: the ANFIS needs a trained"):
        run_sweep(spec, None, progress=False)


def test_resume_keeps_the_interrupted_runs_chunking(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    small_spec: Any,
                                                    tables_equal: Any) -> None:
    """With an automatic chunk size (it depends on the worker count) a resume with other
    workers still uses the first run's chunks."""
    from tsla_tools.sweep import runner

    monkeypatch.setattr(runner, "chunk_size", lambda spec, n, c, w: 3 if w == 2 else 4)
    spec = small_spec(chunk_size=0)
    out = tmp_path / "out"
    seen: list[int] = []

    def stop(done: int, total: int, elapsed: float) -> None:
        seen.append(done)
        if len(seen) == 3:
            raise _Stop

    with pytest.raises(_Stop):
        run_sweep(spec, out, workers=2, progress=stop)
    kept = len(list((out / "chunks").glob("*.npz")))
    assert kept >= 2 and json.loads((out / MANIFEST).read_text())["chunk_size"] == 3
    res = run_sweep(spec, out, workers=1, resume=True, progress=False)
    assert res.summary.chunks == 8 and res.summary.chunks_resumed == kept
    tables_equal(res.table, run_sweep(spec, None, workers=1, progress=False).table)
