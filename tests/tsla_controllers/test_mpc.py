"""The constrained MPC: discrete LQR where no constraint binds, the amplifier limit where one
does, the track limit, the infeasible fallback (checked against independent derivations)."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
import scipy.signal

from tsla_controllers.errors import GainError
from tsla_controllers.lqr import PAPER_Q, PAPER_R
from tsla_controllers.mpc import MoveSource, MpcConfig, MpcController, SolveTiming, benchmark
from tsla_controllers.mpc_qp import force_band, zoh
from tsla_plant.actuator import Actuator, ActuatorParams
from tsla_plant.integrate import integrate
from tsla_plant.linear import linear_model

V5 = ActuatorParams(kind="dc_motor", v_max=5.0)
RATE = 200.0


def discrete_lqr(rate_hz: float = RATE) -> np.ndarray:
    """K of control.dlqr on scipy's ZOH discretisation (both independent of mpc_qp)."""
    lm = linear_model()
    Ad, Bd, *_ = scipy.signal.cont2discrete((lm.A, lm.B, lm.C, lm.D), 1.0 / rate_hz, "zoh")
    K, _, _ = control.dlqr(Ad, Bd, np.diag(PAPER_Q), np.array([[PAPER_R]]))
    return np.asarray(K).ravel()


def unsaturated_voltage(u: float, xdot: float, act: ActuatorParams = V5) -> float:
    """Actuator.voltage of the same constants without the amplifier's clip."""
    wide = ActuatorParams(**{**act.to_dict(), "v_max": 1e9})
    return Actuator(wide).voltage(u, xdot)


def test_zoh_equals_scipy() -> None:
    lm = linear_model()
    Ad, Bd = zoh(lm.A, lm.B, 0.005)
    ref = scipy.signal.cont2discrete((lm.A, lm.B, lm.C, lm.D), 0.005, "zoh")
    np.testing.assert_allclose(Ad, ref[0], atol=1e-12)
    np.testing.assert_allclose(Bd, ref[1], atol=1e-12)


def test_force_band_is_the_amplifier_limit_through_the_conversion() -> None:
    band = force_band(V5)
    # |V| = |F / c_F + Kg Km / r_mp xdot| <= v_max  <=>  |F + d xdot| <= c_F v_max
    for xdot in (-1.0, 0.0, 0.7):
        lo, hi = band.interval(xdot)
        assert unsaturated_voltage(hi, xdot) == pytest.approx(5.0, abs=1e-9)
        assert unsaturated_voltage(lo, xdot) == pytest.approx(-5.0, abs=1e-9)
    no_comp = force_band(ActuatorParams(kind="dc_motor", v_max=5.0, back_emf_compensation=False))
    assert no_comp.damping == 0.0 and no_comp.limit == pytest.approx(5.0 * V5.force_per_volt)
    assert not force_band(ActuatorParams()).bounded  # ideal: no input constraint


@pytest.mark.parametrize("horizon", [1, 20, 100])
def test_unconstrained_first_move_is_the_discrete_lqr(horizon: int) -> None:
    K = discrete_lqr()
    mpc = MpcController(MpcConfig(actuator=V5, horizon=horizon, track_limit=0.5))
    np.testing.assert_allclose(mpc.K, K, atol=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(scale=[0.02, 0.02, 0.01, 0.02])
        step = mpc.step(x)
        assert step.source is MoveSource.UNCONSTRAINED
        assert step.force == pytest.approx(float(-K @ x), abs=1e-6)


def test_the_qp_gives_the_discrete_lqr_where_no_constraint_binds() -> None:
    """OSQP itself (not the closed-form shortcut) at tight tolerances."""
    K = discrete_lqr()
    mpc = MpcController(MpcConfig(actuator=V5, horizon=40, track_limit=0.5, eps_abs=1e-10,
                                  eps_rel=1e-10, max_iter=100_000))
    for x in ([0.01, 0.0, 0.02, 0.0], [-0.05, 0.1, -0.01, 0.05]):
        step = mpc.solve_qp(x)
        assert step.source is MoveSource.QP
        assert step.force == pytest.approx(float(-K @ np.asarray(x)), abs=1e-6)


def test_unconstrained_mpc_with_an_ideal_actuator_is_the_discrete_lqr() -> None:
    mpc = MpcController(MpcConfig(horizon=30))
    assert mpc.qp.n_constraints == 0
    x = np.array([0.3, -0.2, 0.4, 1.0])  # large: nothing limits the ideal actuator
    assert mpc.compute(0.0, x) == pytest.approx(float(-discrete_lqr() @ x), abs=1e-6)


def test_condensed_constraints_match_a_simulation_of_the_model() -> None:
    mpc = MpcController(MpcConfig(actuator=V5, horizon=15, track_limit=0.5))
    qp = mpc.qp
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=4) * 0.1
    U = rng.normal(size=15) * 3
    X = qp.predict(x0, U)  # step by step: x_{k+1} = Ad x_k + Bd u_k
    rows = qp.G @ U + qp.Gx @ x0
    band = qp.band
    np.testing.assert_allclose(rows[:15], (U + band.damping * X[:-1, 1]) / band.limit,
                               atol=1e-9)
    np.testing.assert_allclose(rows[15:], X[1:, 0] / 0.45, atol=1e-9)
    # the cost: 1/2 U'HU + x0'F'U is J up to a constant in U
    J = (sum(X[k] @ np.diag(PAPER_Q) @ X[k] + PAPER_R * U[k] ** 2 for k in range(15))
         + X[-1] @ qp.P @ X[-1])
    J0 = sum(X0 @ np.diag(PAPER_Q) @ X0 for X0 in qp.predict(x0, 0 * U)[:-1]) + \
        qp.predict(x0, 0 * U)[-1] @ qp.P @ qp.predict(x0, 0 * U)[-1]
    assert 0.5 * U @ qp.H @ U + x0 @ qp.F.T @ U == pytest.approx(J - J0, rel=1e-9)


@pytest.mark.parametrize("x", [[0.0, 0.0, 0.3, 0.0], [0.0, 0.8, 0.2, 0.0],
                               [0.0, 0.9, -0.25, -0.5], [0.3, 0.0, 0.0, 0.0]])
def test_with_an_active_bound_the_command_stays_within_vmax(x: list[float]) -> None:
    mpc = MpcController(MpcConfig(actuator=V5, horizon=60, track_limit=0.5))
    K = discrete_lqr()
    assert abs(unsaturated_voltage(float(-K @ np.asarray(x)), x[1])) > 5.0  # LQR would exceed
    step = mpc.step(x)
    assert step.source in (MoveSource.QP, MoveSource.INACCURATE)
    assert abs(unsaturated_voltage(step.force, x[1])) <= 5.0 + 1e-9


def test_closed_loop_respects_the_amplifier_and_the_track() -> None:
    cfg = MpcConfig(actuator=V5, horizon=60, track_limit=0.5)
    mpc = MpcController(cfg)
    tr = integrate(3.0, initial_state=[0.0, 0.0, math.pi + 0.25, 0.0], controller=mpc,
                   actuator=V5, rate_hz=RATE, track_limit=0.5)
    assert tr.tripped_at is None
    dev = tr.deviation
    assert np.max(np.abs(dev[-40:, 2])) < 0.01 and np.max(np.abs(dev[:, 0])) <= 0.45 + 0.01
    volts = [unsaturated_voltage(float(u), float(s[1])) for u, s in zip(tr.commands, tr.states,
                                                                          strict=False)]
    assert max(abs(v) for v in volts) <= 5.0 + 1e-9
    assert mpc.counts[MoveSource.QP] + mpc.counts[MoveSource.INACCURATE] > 0
    assert mpc.counts[MoveSource.UNCONSTRAINED] > 0


def test_an_infeasible_qp_falls_back_to_the_saturated_lqr() -> None:
    mpc = MpcController(MpcConfig(actuator=V5, horizon=40, track_limit=0.5))
    x = np.array([0.44, 1.5, 0.0, 0.0])  # at the bound and leaving fast: cannot stop in time
    step = mpc.step(x)
    assert step.source is MoveSource.FALLBACK and "infeasible" in step.status
    lo, hi = force_band(V5).interval(1.5)
    assert step.force == pytest.approx(min(max(float(-mpc.K @ x), lo), hi), abs=1e-12)
    assert mpc.counts[MoveSource.FALLBACK] == 1


def test_a_non_finite_state_gives_zero_force_not_nan() -> None:
    mpc = MpcController(MpcConfig(actuator=V5, horizon=10, track_limit=0.5))
    step = mpc.step([0.0, math.nan, 0.1, 0.0])
    assert step.force == 0.0 and step.source is MoveSource.FALLBACK


def test_config_and_timing_round_trip() -> None:
    cfg = MpcConfig(actuator=V5, horizon=25, track_limit=0.5, Q=(1.0, 2.0, 3.0, 4.0))
    back = MpcConfig.from_dict(json.loads(json.dumps(cfg.to_dict(), default=str)))
    assert back == cfg
    t = SolveTiming.of([3e-4, 1e-4, 2e-4])
    assert t.n == 3 and t.median_s == pytest.approx(2e-4) and t.max_s == pytest.approx(3e-4)
    assert SolveTiming.from_dict(t.to_dict()) == t
    assert SolveTiming.of([]).n == 0


@pytest.mark.parametrize("key", ["params", "actuator"])
def test_a_config_whose_plant_part_is_not_a_mapping_is_refused_naming_it(key: str) -> None:
    data = {**MpcConfig().to_dict(), key: [0.2, 0.5]}
    with pytest.raises(GainError, match=rf"^mpc config {key}=\[0\.2, 0\.5\] is invalid: it "
                                        "must be a mapping of its fields$"):
        MpcConfig.from_dict(data)


def test_invalid_configurations_are_refused() -> None:
    with pytest.raises(ValueError, match="track_margin"):
        MpcController(MpcConfig(actuator=V5, track_limit=0.05, track_margin=0.05))
    with pytest.raises(ValueError, match="horizon"):
        MpcController(MpcConfig(horizon=0))
    with pytest.raises(ValueError, match="Q"):
        MpcController(MpcConfig(Q=(1.0, -1.0, 0.0, 0.0)))


def test_benchmark_times_only_solver_calls() -> None:
    assert benchmark(MpcConfig(horizon=20)).n == 0  # ideal, no track: never a QP
    assert benchmark(MpcConfig(actuator=V5, horizon=20, track_limit=0.5), ticks=20).n > 0


def test_the_law_and_the_study_import_no_ros() -> None:
    import subprocess
    import sys

    mods = ("tsla_controllers.mpc", "tsla_controllers.mpc_spec", "tsla_tools.teacher.study",
            "tsla_tools.teacher.compare", "tsla_tools.teacher.report")
    code = (f"import sys; import {', '.join(mods)}; "
            "print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    assert out[-1] == "False"


def test_a_copied_or_pickled_mpc_is_a_fresh_law_of_the_same_configuration() -> None:
    import copy
    import pickle

    law = MpcController()
    state = np.array([0.01, 0.0, 0.05, 0.0])
    first = law.compute(0.0, state)
    for other in (copy.deepcopy(law), pickle.loads(pickle.dumps(law))):
        assert other.config == law.config and other is not law
        assert other.counts == {s: 0 for s in other.counts}  # its own counters
        assert other.compute(0.0, state) == first  # same law, from the same (cold) start
