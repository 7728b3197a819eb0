"""Robustness study: references computed here, independently of the module.

Linear references are written from the CTMS equations (errata) in this file, not taken
from ``tsla_plant.linear``; the PI polynomial is derived here from the physical constants.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import control
import numpy as np
import pytest
from scipy.linalg import expm

from tsla_controllers.anfis import save_model, train_anfis
from tsla_controllers.lqr import LqrController
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.config import PlantConfig
from tsla_plant.disturbance import DisturbanceSchedule, Impulse
from tsla_plant.integrate import integrate
from tsla_plant.params import PendulumParams
from tsla_tools.analysis import robustness as rb
from tsla_tools.analysis.metrics import compute_metrics
from tsla_tools.analysis.robustness import study as rb_study
from tsla_tools.analysis.strict_json import Fields, dumps

NOMINAL = PendulumParams()
CASES = {c.name: c for c in rb.DEFAULT_CASES}


# ----------------------------------------------------------------- independent references
def ctms_linear(p: PendulumParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B (force) and E (hinge torque) about upright, from the CTMS equations.

    Upright (cos = -1, sin theta = -phi): (M+m) xdd + b xd - m l phidd = F,
    (I + m l^2) phidd - m g l phi = m l xdd + tau; solved for (xdd, phidd).
    """
    M, m, b, l, inertia, g = (p.cart_mass, p.pole_mass, p.cart_friction, p.pole_length,
                              p.pole_inertia, p.gravity)
    q = (M + m) * (inertia + m * l**2) - (m * l) ** 2
    j = inertia + m * l**2
    A = np.array([[0, 1, 0, 0],
                  [0, -j * b / q, m**2 * g * l**2 / q, 0],
                  [0, 0, 0, 1],
                  [0, -m * l * b / q, m * g * l * (M + m) / q, 0]], dtype=float)
    B = np.array([[0], [j / q], [0], [m * l / q]])
    E = np.array([[0], [m * l / q], [0], [(M + m) / q]])
    return A, B, E


def nominal_K() -> np.ndarray:
    A, B, _ = ctms_linear(NOMINAL)
    K, _, _ = control.lqr(A, B, np.diag([1200.0, 0, 100.0, 0]), np.array([[1.0]]))
    return np.asarray(K).ravel()


def sampled_linear_response(p: PendulumParams, K: np.ndarray, torque: float, width: float,
                            onset: float, duration: float, rate: float = 200.0) -> tuple:
    """Zero-order-hold discrete linear loop u_k = -K x_k with a held torque pulse."""
    A, B, E = ctms_linear(p)
    Ts = 1.0 / rate
    n = 4
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n] = A
    aug[:n, n:n + 1] = B
    aug[:n, n + 1:n + 2] = E
    Phi = expm(aug * Ts)
    Ad, Bd, Ed = Phi[:n, :n], Phi[:n, n], Phi[:n, n + 1]
    steps = round(duration * rate)
    x = np.zeros(n)
    t = np.arange(steps + 1) * Ts
    X = np.zeros((steps + 1, n))
    k_on, k_off = round(onset * rate), round((onset + width) * rate)
    for k in range(steps):
        u = -K @ x
        d = torque if k_on <= k < k_off else 0.0
        x = Ad @ x + Bd * u + Ed * d
        X[k + 1] = x
    return t, X


def tiny_anfis(n: int = 300, seed: int = 0) -> Any:
    """A TS-LA stand-in: 2 gbellmf per input, trained a few epochs on LQR commands."""
    rng = np.random.default_rng(seed)
    X = rng.uniform([-0.3, -1.0, -0.4, -2.0], [0.3, 1.0, 0.4, 2.0], size=(n, 4))
    y = -X @ nominal_K()
    return train_anfis(X, y, epochs=3).model


def paper_pid() -> PidController:
    g = PAPER_PID
    return PidController(kp=g["kp"], ki=g["ki"], kd=g["kd"], n=g["n"])


class StepAt:
    """A command of 1 N from ``t_on`` on, whatever the state (to see a delay)."""

    name = "step"

    def __init__(self, t_on: float) -> None:
        self.t_on = t_on

    def reset(self) -> None:
        pass

    def track(self, applied_force: float) -> None:
        pass

    def compute(self, t: float, state: np.ndarray) -> float:
        return 1.0 if t >= self.t_on - 1e-12 else 0.0


# ----------------------------------------------------------------- cases
def test_default_grid_and_modelling_choices() -> None:
    names = [c.name for c in rb.DEFAULT_CASES]
    assert names[0] == "nominal" and len(set(names)) == len(names) >= 10
    # uniform rod: I = m l^2 / 3 holds nominally and in every pendulum case
    for c in rb.DEFAULT_CASES:
        pp = c.pendulum
        assert pp.pole_inertia == pytest.approx(pp.pole_mass * pp.pole_length**2 / 3, rel=1e-12)
    assert CASES["mass_x1.5"].pendulum.pole_mass == pytest.approx(0.3)
    assert CASES["mass_x1.5"].pendulum.pole_inertia == pytest.approx(0.009)
    assert CASES["length_x0.5"].pendulum.pole_length == pytest.approx(0.15)
    assert CASES["length_x0.5"].pendulum.pole_inertia == pytest.approx(0.0015)
    assert CASES["friction_x5"].pendulum.cart_friction == pytest.approx(0.5)
    assert CASES["motor_5V"].actuator.kind is ActuatorKind.DC_MOTOR
    assert CASES["motor_5V"].actuator.v_max == 5.0
    assert CASES["motor_10V"].actuator.v_max == 10.0
    assert [CASES["delay_1"].delay_ticks, CASES["delay_2"].delay_ticks] == [1, 2]
    # the sensor chain: each case adds one thing to the one before
    enc, noisy = CASES["encoders"].sensors, CASES["encoders_noise"].sensors
    assert (enc.cart_resolution, enc.pole_resolution) == (2.275e-5, 2 * math.pi / 4096)
    assert enc.velocity_order == 0 and enc.cart_noise_std == enc.pole_noise_std == 0
    assert noisy == dataclasses.replace(enc, cart_noise_std=2.275e-5,
                                        pole_noise_std=2 * math.pi / 4096, noise_seed=1)
    for name, hz in (("velocity_50Hz", 50.0), ("velocity_20Hz", 20.0), ("velocity_10Hz", 10.0)):
        assert CASES[name].sensors == dataclasses.replace(
            noisy, velocity_order=2, velocity_cutoff_hz=hz, velocity_damping=0.9), name
    assert CASES["sensors_delay_1"].sensors == CASES["velocity_50Hz"].sensors
    assert CASES["sensors_delay_1"].delay_ticks == 1
    assert all(CASES[n].pendulum == NOMINAL and CASES[n].actuator == ActuatorParams()
               for n in ("encoders", "encoders_noise", "velocity_10Hz", "sensors_delay_1"))
    # the whole ip02 profile, as the plant node resolves it
    ip02 = PlantConfig.from_flat({"hardware.profile": "ip02"})
    case = CASES["ip02"]
    assert (case.pendulum, case.actuator, case.sensors, case.delay_ticks) == (
        ip02.model, ip02.actuator, ip02.sensors, ip02.command_delay)
    assert case.kind == "hardware" and case.delay_ticks == 1


@pytest.mark.parametrize("name", list(CASES))
def test_plant_params_round_trip_into_the_offline_run(name: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    case = CASES[name]
    seen: dict[str, Any] = {}
    real = rb_study.integrate

    def spy(duration: float, params: PendulumParams, **kw: Any) -> Any:
        seen["params"], seen["actuator"], seen["delay"] = params, kw["actuator"], kw[
            "delay_ticks"]
        seen["sensors"] = kw["sensors"]
        return real(duration, params, **kw)

    monkeypatch.setattr(rb_study, "integrate", spy)
    rb.run_case(case, rb.lqr_factory(), duration=1.5)
    flat = case.plant_params(track_limit=1.0, rate_hz=200.0, substeps=5)
    assert all(isinstance(v, (bool, int, float, str)) for v in flat.values())
    assert all(k.startswith(("model.", "actuator.", "encoder.", "velocity.", "sensor_noise.",
                             "delay.")) or k in ("track_limit", "rate_hz", "substeps")
               for k in flat)
    cfg = PlantConfig.from_flat(json.loads(json.dumps(flat)))  # as a YAML/ROS round trip
    assert cfg.model == seen["params"] == case.pendulum
    assert cfg.actuator == seen["actuator"] == case.actuator
    assert cfg.sensors == seen["sensors"] == case.sensors
    assert cfg.track_limit == 1.0 and cfg.rate_hz == 200.0 and cfg.substeps == 5
    assert cfg.command_delay == seen["delay"] == case.delay_ticks
    # the case record round-trips through strict JSON
    assert rb.Case.read(Fields(json.loads(dumps(case.to_dict())), "case")) == case


# ----------------------------------------------------------------- controllers' physics
def test_nominal_lqr_is_stable_and_settles_like_the_sampled_linear_loop() -> None:
    spec = rb.ImpulseSpec(target="pole", magnitude=0.05, width=0.1, time=1.0)
    r = rb.run_case(CASES["nominal"], rb.lqr_factory(), impulse=spec, duration=8.0,
                    controller_name="lqr")
    assert r.verdict == "stable" and r.pole_verdict == "stable" and r.tripped_at is None
    ts = r.metrics.settling_time_s
    assert 0.5 < ts < 4.0
    t, X = sampled_linear_response(NOMINAL, nominal_K(), 0.05, 0.1, 1.0, 8.0)
    phi = np.abs(X[:, 2])
    peak = phi.max()
    assert r.metrics.peak_phi_deg == pytest.approx(math.degrees(peak), rel=0.01)
    outside = np.flatnonzero(phi > 0.02 * peak)
    ts_lin_lo, ts_lin_hi = t[outside[-1]] - 1.0, t[outside[-1] + 1] - 1.0
    assert ts_lin_lo - 0.05 <= ts <= ts_lin_hi + 0.05
    assert r.metrics.peak_x_m == pytest.approx(np.abs(X[:, 0]).max(), rel=0.02)


def test_pi_with_paper_gains_is_not_hurwitz_and_fails_in_every_case() -> None:
    # Phi/U = c s / (s^3 + a2 s^2 + a1 s + a0) from the CTMS constants; PI u = -(Kp + Ki/s) phi
    M, m, b, l, inertia, g = 0.5, 0.2, 0.1, 0.3, 0.006, 9.8
    q = (M + m) * (inertia + m * l**2) - (m * l) ** 2
    a2, a1, a0 = b * (inertia + m * l**2) / q, -(M + m) * m * g * l / q, -b * m * g * l / q
    c = m * l / q
    kp, ki = PAPER_PI["kp"], PAPER_PI["ki"]
    poly = np.array([1.0, a2, a1 + c * kp, a0 + c * ki])
    # the errata's polynomial s^3 + 0.1818 s^2 + (4.545 Kp - 31.18) s + (4.545 Ki - 4.455)
    errata = np.array([1.0, 0.1818, 4.545 * kp - 31.18, 4.545 * ki - 4.455])
    np.testing.assert_allclose(poly, errata, rtol=2e-3)
    # Routh for a monic cubic: all coefficients > 0 and a2 * a1' > a0'
    assert not (poly[1] * poly[2] > poly[3])
    assert np.max(np.roots(poly).real) > 0
    res = rb.run_study({"pi": rb.pi_factory()}, rb.DEFAULT_CASES)
    for run in res.runs:
        assert run.verdict in ("diverged", "tripped"), run.case
        assert run.pole_verdict == "diverged", run.case


def test_lqr_margin_matches_linear_analysis_on_perturbed_plants() -> None:
    K = nominal_K()
    for name, expect_stable in (("mass_x1.5", True), ("length_x1.5", False)):
        A, B, _ = ctms_linear(CASES[name].pendulum)  # perturbed plant, nominal gain
        eig = np.linalg.eigvals(A - B @ K.reshape(1, 4))
        r = rb.run_case(CASES[name], rb.lqr_factory(), controller_name="lqr")
        if expect_stable:
            assert np.all(eig.real < 0)
            assert r.verdict == "stable" and r.pole_verdict == "stable"
            assert math.isfinite(r.metrics.settling_time_s)
        else:
            assert np.max(eig.real) > 0  # the nominal LQR loses this plant...
            assert r.pole_verdict == "diverged" and r.verdict != "stable"  # ...offline too


def test_encoder_cases_measure_whole_counts_and_the_study_judges_the_true_state() -> None:
    case = CASES["encoders"]
    tr = rb.simulate_case(case, rb.lqr_factory(), duration=3.0)
    assert tr.measured is not None
    # whole counts from the start position (upright at rest: x0 = 0, theta0 = pi)
    for col, res, zero in ((0, 2.275e-5, 0.0), (2, 2 * math.pi / 4096, math.pi)):
        counts = (tr.measured[:, col] - zero) / res
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    np.testing.assert_array_equal(tr.measured[:, [1, 3]], tr.states[:, [1, 3]])  # exact rates
    # the verdict's metrics are those of the true state, not of the counts
    r = rb.run_case(case, rb.lqr_factory(), duration=3.0)
    u = np.append(tr.commands, tr.commands[-1])
    ref = compute_metrics(tr.t, tr.deviation, u, 1.0, diverge_deg=90.0)
    assert r.metrics is not None and r.metrics.peak_phi_deg == ref.peak_phi_deg


def test_two_tick_delay_really_delays_the_first_command_effect() -> None:
    quiet = rb.ImpulseSpec(magnitude=0.0, time=5.0)
    k_on = 100  # 0.5 s at 200 Hz
    first: dict[int, tuple[int, int]] = {}
    for name in ("nominal", "delay_1", "delay_2"):
        tr = rb.simulate_case(CASES[name], StepAt(0.5), impulse=quiet, duration=1.0)
        k_cmd = int(np.flatnonzero(tr.commands != 0.0)[0])
        k_eff = int(np.flatnonzero(np.abs(tr.states[:, 1]) > 1e-9)[0])
        first[CASES[name].delay_ticks] = (k_cmd, k_eff)
    assert first[0] == (k_on, k_on + 1)
    assert first[1] == (k_on + 1, k_on + 2)
    assert first[2] == (k_on + 2, k_on + 3)


def test_post_hoc_trip_equals_the_plants_own_track_limit() -> None:
    r = rb.run_case(CASES["nominal"], rb.pid_factory(), controller_name="pid")
    sched = DisturbanceSchedule([Impulse(rb.DEFAULT_IMPULSE.magnitude,
                                         rb.DEFAULT_IMPULSE.width, "pole",
                                         rb.DEFAULT_IMPULSE.time)])
    tr = integrate(rb.DEFAULT_DURATION, NOMINAL, controller=paper_pid(),
                   disturbance=sched.value, track_limit=1.0, stop_on_trip=True)
    assert tr.tripped_at is not None  # PID on phi lets the cart run away (paper: x -> inf)
    assert r.verdict == "tripped" and r.tripped_at == tr.tripped_at == r.failure_time_s
    u = np.append(tr.commands, tr.commands[-1])
    ref = compute_metrics(tr.t, tr.deviation, u, 1.0, tripped=True)
    assert ref.verdict == "tripped"
    assert r.metrics is not None
    for key in ("peak_phi_deg", "peak_x_m", "samples", "effort_u2"):
        assert float(r.metrics.get(key)) == pytest.approx(float(ref.get(key)), rel=1e-12), key
    # the pole itself stays up on an unlimited track
    assert r.pole_verdict == "stable"


# ----------------------------------------------------------------- study API
def test_run_study_progress_fresh_controllers_and_json(tmp_path: Path) -> None:
    made: list[str] = []

    def pid() -> PidController:
        made.append("pid")
        return paper_pid()

    model = tiny_anfis()
    path = save_model(model, tmp_path / "tsla.json")
    ctrls = {"lqr": rb.lqr_factory(), "pid": pid, "anfis": rb.anfis_factory(path)}
    cases = [CASES["nominal"], CASES["mass_x1.5"]]
    calls: list[tuple[str, str, str]] = []
    res = rb.run_study(ctrls, cases, duration=4.0, progress=lambda *a: calls.append(a))
    assert [(c, k) for c, k, _ in calls] == [(c.name, k) for c in cases for k in ctrls]
    assert all(v == res.run(c, k).verdict for c, k, v in calls)
    assert made == ["pid", "pid"]
    assert res.run("nominal", "anfis").verdict == "stable"
    # a fresh PID per run: running it again gives the same numbers
    again = rb.run_study({"pid": pid}, cases, duration=4.0)
    for c in cases:
        assert again.run(c.name, "pid").metrics == res.run(c.name, "pid").metrics
    text = dumps(res.to_dict())  # strict JSON: inf as "inf"
    back = rb.StudyResult.from_dict(json.loads(text))
    assert back == res  # the record round-trips exactly
    assert rb.study_table_markdown(back) == rb.study_table_markdown(res)


def test_table_and_figure_files(tmp_path: Path) -> None:
    model = tiny_anfis()
    ctrls = rb.default_controllers(model)
    cases = [CASES["nominal"], CASES["motor_5V"], CASES["delay_2"]]
    res = rb.run_study(ctrls, cases, duration=3.0)
    md = rb.study_table_markdown(res)
    out = tmp_path / "robustness.md"
    out.write_text(md)
    lines = out.read_text().splitlines()
    assert lines[0] == "| case | lqr | pid | pi | anfis |"
    assert lines[2].startswith("| nominal | stable, Ts ")
    assert lines[4].startswith("| delay_2 |")
    assert "track limit ±1 m" in md and "0.3 N m × 0.1 s on the pole" in md
    png = rb.plot_study(res, tmp_path / "fig" / "robustness.png")
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_graph_cross_check_sample() -> None:
    res = rb.run_study({"lqr": rb.lqr_factory(), "pid": rb.pid_factory()}, duration=3.0)
    picks = rb.graph_cross_check_cases(res)
    assert len(picks) == 3 and picks[0] == "nominal"
    kinds = [res.case(p).kind for p in picks]
    assert kinds == ["nominal", "model", "actuator"]
    four = rb.graph_cross_check_cases(res, n=4)
    assert four[:3] == picks and res.case(four[3]).kind in rb.LOOP_KINDS
    # every case can run on the graph now (delays and sensors are plant parameters)
    assert sorted(rb.graph_cross_check_cases(res, n=40)) == sorted(c.name for c in res.cases)


def test_impulse_spec_drives_the_same_knock_as_a_hand_built_schedule() -> None:
    spec = rb.ImpulseSpec(target="cart", magnitude=10.0, width=0.1, time=1.0)
    a = rb.run_case(CASES["nominal"], rb.lqr_factory(), impulse=spec, duration=3.0)
    sched = DisturbanceSchedule([Impulse(10.0, 0.1, "cart", 1.0)])
    ref = integrate(3.0, NOMINAL, controller=LqrController(), disturbance=sched.value)
    u = np.append(ref.commands, ref.commands[-1])
    assert a.verdict == "stable"
    assert a.metrics == compute_metrics(ref.t, ref.deviation, u, 1.0)
    assert spec.node_params() == {"impulse.target": "cart", "impulse.magnitude": 10.0,
                                  "impulse.width": 0.1, "impulse.times": [1.0]}
    with pytest.raises(rb.StudyError, match="onset"):
        rb.run_study({"lqr": rb.lqr_factory()}, impulse=rb.ImpulseSpec(time=20.0),
                     duration=10.0)
    with pytest.raises(rb.StudyError, match="unique"):
        rb.run_study({"lqr": rb.lqr_factory()}, [CASES["nominal"], CASES["nominal"]])
    with pytest.raises(ValueError, match="target"):
        rb.ImpulseSpec(target="hinge")


def test_non_finite_command_counts_as_divergence() -> None:
    class Broken(StepAt):
        def compute(self, t: float, state: np.ndarray) -> float:
            return math.nan if t >= 1.2 else LqrController().compute(t, state)

    r = rb.run_case(CASES["nominal"], Broken(0.0), duration=3.0)
    assert r.verdict == "diverged" and r.failure_time_s == pytest.approx(1.2)
    assert r.error is not None and "non-finite" in r.error


@pytest.mark.slow
def test_whole_default_study_runs_every_pair() -> None:
    ctrls = rb.default_controllers(tiny_anfis())
    res = rb.run_study(ctrls)
    assert len(res.runs) == len(rb.DEFAULT_CASES) * 4
    assert [(r.case, r.controller) for r in res.runs] == [
        (c.name, k) for c in rb.DEFAULT_CASES for k in ctrls]
    assert res.run("nominal", "lqr").verdict == "stable"
    assert all(r.metrics is not None for r in res.runs)  # no run raised


def test_dc_motor_helper_and_validation() -> None:
    assert rb.dc_motor(7.5) == ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=7.5)
    with pytest.raises(rb.StudyError):
        rb.scaled_pendulum(mass=0.0)
    with pytest.raises(rb.StudyError):
        rb.Case("x", "bad", delay_ticks=-1)


def test_plotting_leaves_matplotlib_global_state_alone(tmp_path: Path) -> None:
    """plot_study draws on a Figure with the Agg canvas: no backend switch, no pyplot figure
    (python-control imports pyplot; a user's backend must survive the study)."""
    import os
    import subprocess
    import sys

    code = ("import matplotlib; from tsla_tools.analysis import robustness as rb; "
            "import matplotlib.pyplot as plt; "
            "res = rb.run_study({'lqr': rb.lqr_factory()}, [rb.DEFAULT_CASES[0]], duration=2.0); "
            f"rb.plot_study(res, {str(tmp_path / 'r.png')!r}); "
            "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend(); "
            "assert plt.get_fignums() == [], plt.get_fignums(); print('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "MPLBACKEND": "svg"})
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stdout + proc.stderr
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
