"""The NMPC: its CasADi model against the plant's own dynamics, its command through the plant's
conversion, closed-loop recovery on the offline core, and every bad input's fallback."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from tsla_controllers import nmpc as nmpc_module
from tsla_controllers.nmpc import NmpcConfig, NmpcController, NmpcSource
from tsla_controllers.nmpc_model import derivative_function, rk4_function
from tsla_controllers.nmpc_spec import NMPC_SPEC, build_nmpc, nmpc_config
from tsla_msgs_py.errors import ParamError
from tsla_plant.actuator import Actuator, ActuatorParams
from tsla_plant.dynamics import derivatives, step_rk4
from tsla_plant.integrate import integrate
from tsla_plant.params import PendulumParams

V5 = ActuatorParams(kind="dc_motor", v_max=5.0)
TRACK = 0.5
#: a short, coarse horizon keeps the closed-loop tests quick (1.6 s in 20 intervals)
QUICK = dict(horizon=20, interval=0.08, substeps=2)


def random_plants(rng: np.random.Generator, n: int) -> list[PendulumParams]:
    return [PendulumParams(cart_mass=rng.uniform(0.3, 1.5), pole_mass=rng.uniform(0.05, 0.5),
                           cart_friction=rng.uniform(0.0, 0.5), pole_length=rng.uniform(0.1, 0.6),
                           pole_inertia=rng.uniform(0.001, 0.02), gravity=rng.uniform(9.0, 10.0))
            for _ in range(n)]


@pytest.mark.parametrize("actuator", [V5, ActuatorParams(), ActuatorParams(
    kind="dc_motor", gear_ratio=5.0, motor_resistance=1.5, back_emf_compensation=False)])
def test_model_derivative_equals_the_plants_at_random_states(actuator: ActuatorParams) -> None:
    rng = np.random.default_rng(3)
    act = Actuator(actuator)
    for p in [PendulumParams(), *random_plants(rng, 4)]:
        f = derivative_function(p, actuator)
        for _ in range(50):
            s = rng.uniform([-1, -3, -10, -20], [1, 3, 10, 20])
            u = rng.uniform(-10, 10)
            ours = np.asarray(f(s, u)).ravel()
            plant = derivatives(p, s, act.force(u, s[1]))
            np.testing.assert_allclose(ours, plant, rtol=1e-12, atol=1e-12)


def test_rk4_step_equals_the_plants_step_rk4_with_the_motor_force_per_stage() -> None:
    rng = np.random.default_rng(4)
    act = Actuator(V5)
    p = PendulumParams()
    step = rk4_function(p, V5, 0.05, 3)
    for _ in range(30):
        s = tuple(rng.uniform([-0.5, -2, 0, -10], [0.5, 2, 6.3, 10]))
        v = rng.uniform(-5, 5)
        ref = s
        for _ in range(3):
            ref, _ = step_rk4(p, ref, 0.05 / 3, lambda xdot: act.force(v, xdot))  # noqa: B023
        np.testing.assert_allclose(np.asarray(step(s, v)).ravel(), ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("compensation", [True, False])
def test_the_command_is_turned_back_into_the_planned_voltage(compensation: bool) -> None:
    act = ActuatorParams(kind="dc_motor", v_max=5.0, back_emf_compensation=compensation)
    ctrl = NmpcController(NmpcConfig(actuator=act, **QUICK))
    amp = Actuator(act)
    for u, xdot in ((3.2, 0.7), (-4.9, -1.3), (0.0, 2.0), (5.0, 0.0)):
        assert amp.voltage(ctrl.command(u, xdot), xdot) == pytest.approx(u, abs=1e-12)


def nmpc(**changes: object) -> NmpcController:
    values = {"actuator": V5, "track_limit": TRACK, **QUICK, **changes}
    return NmpcController(NmpcConfig(**values))  # type: ignore[arg-type]


def from_rest(deg: float) -> list[float]:
    return [0.0, 0.0, math.pi + math.radians(deg), 0.0]


def upright_at_end(states: np.ndarray) -> bool:
    """Every upright is theta = pi + 2 pi j: the last 0.5 s within 3 deg of one, at rest."""
    tail = states[-100:]
    phi = np.angle(np.exp(1j * (tail[:, 2] - math.pi)))
    return bool(np.all(np.abs(phi) < math.radians(3)) and np.all(np.abs(tail[:, 0]) < TRACK))


def test_small_start_converges_every_tick_and_recovers() -> None:
    ctrl = nmpc()
    tr = integrate(2.5, initial_state=from_rest(8.0), controller=ctrl, actuator=V5,
                   track_limit=TRACK)
    assert tr.tripped_at is None and upright_at_end(tr.states)
    assert ctrl.counts[NmpcSource.FALLBACK] == 0 and ctrl.counts[NmpcSource.NLP] == 500
    assert len(ctrl.solve_times) == 500


@pytest.mark.slow
def test_recovers_from_a_start_the_lqr_loses_by_swinging_through() -> None:
    """27.6 deg from rest at ±5 V: the saturated LQR (the fallback law itself) trips the
    track; the NMPC swings through the bottom and ends upright at theta = 3 pi."""
    ctrl = nmpc()
    lost = integrate(5.0, initial_state=from_rest(27.6),
                     controller=lambda t, dev: ctrl.lqr_force(dev),
                     actuator=V5, track_limit=TRACK)
    assert lost.tripped_at is not None or not upright_at_end(lost.states)
    tr = integrate(5.0, initial_state=from_rest(27.6), controller=ctrl, actuator=V5,
                   track_limit=TRACK)
    assert tr.tripped_at is None and upright_at_end(tr.states)
    assert abs(tr.states[-1, 2] - 3 * math.pi) < math.radians(3)
    assert ctrl.counts[NmpcSource.FALLBACK] == 0


def test_infeasible_start_falls_back_to_the_lqr_with_one_line(
        caplog: pytest.LogCaptureFixture) -> None:
    ctrl = nmpc()
    dev = np.array([0.48, 0.0, 0.05, 0.0])  # beyond the OCP's 0.45 m
    with caplog.at_level(logging.WARNING, logger=nmpc_module.__name__):
        first = ctrl.step(dev)
        second = ctrl.step(dev)
    assert first.source is NmpcSource.FALLBACK and first.status == "infeasible start"
    assert first.force == ctrl.lqr_force(dev) == second.force
    band = ctrl.band.interval(0.0)
    assert band[0] <= first.force <= band[1]
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and "infeasible start" in lines[0] and "0.48" in lines[0]
    assert ctrl.reasons == {"infeasible start": 2}


def test_not_converging_falls_back_and_drops_the_warm_start(
        caplog: pytest.LogCaptureFixture) -> None:
    ctrl = nmpc(max_iter=1)
    dev = np.array([0.0, 0.0, math.radians(25), 0.0])
    with caplog.at_level(logging.WARNING, logger=nmpc_module.__name__):
        step = ctrl.step(dev)
    assert step.source is NmpcSource.FALLBACK and step.status == "Maximum_Iterations_Exceeded"
    assert step.force == ctrl.lqr_force(dev) and ctrl._w is None
    assert len(caplog.records) == 1 and "Maximum_Iterations_Exceeded" in caplog.text


def test_a_solve_over_its_budget_is_a_miss_answered_by_the_fallback(
        caplog: pytest.LogCaptureFixture) -> None:
    ctrl = nmpc(time_budget=1e-6)
    dev = np.array([0.0, 0.0, math.radians(20), 0.0])
    with caplog.at_level(logging.WARNING, logger=nmpc_module.__name__):
        steps = [ctrl.step(dev) for _ in range(3)]
    assert all(s.source is NmpcSource.FALLBACK and s.status == "over budget" for s in steps)
    assert ctrl.misses == 3 and len(ctrl.solve_times) == 3
    assert len(caplog.records) == 1 and "time_budget" in caplog.text


def test_a_casadi_build_error_gives_one_line_and_the_lqr(
        monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("Error in Function::Function for 'nmpc'\n.../nlpsol.cpp: boom")

    monkeypatch.setattr(nmpc_module, "build_solver", broken)
    with caplog.at_level(logging.WARNING, logger=nmpc_module.__name__):
        ctrl = nmpc()
        dev = np.array([0.0, 0.0, 0.1, 0.0])
        steps = [ctrl.step(dev) for _ in range(2)]
    assert "boom" in ctrl.build_error
    assert all(s.status == "build error" and s.force == ctrl.lqr_force(dev) for s in steps)
    assert len(caplog.records) == 1 and "could not be built" in caplog.text
    assert "build error" in ctrl.describe()


def test_non_finite_state_gives_zero_force() -> None:
    step = nmpc().step(np.array([0.0, math.nan, 0.1, 0.0]))
    assert step.force == 0.0 and step.source is NmpcSource.FALLBACK


@pytest.mark.parametrize(("name", "value"), [("horizon", 1), ("horizon", 401),
                                             ("interval", 0.0), ("interval", 0.6),
                                             ("substeps", 0), ("R", 0.0), ("max_iter", 0),
                                             ("time_budget", -1.0), ("Q", [1.0, 2.0])])
def test_bad_parameters_are_refused_with_their_range(name: str, value: object) -> None:
    with pytest.raises(ParamError, match=name):
        NMPC_SPEC.validate({name: value})


def test_spec_builds_the_law_and_refuses_a_margin_past_the_track() -> None:
    values = NMPC_SPEC.validate({"track_limit": 0.5, "actuator.kind": "dc_motor",
                                 "actuator.v_max": 5.0, "horizon": 10})
    law = build_nmpc(values)
    assert law.config.x_max == pytest.approx(0.45) and law.config.u_max == 5.0
    assert law.config.actuator == V5 and law.config.params == PendulumParams()
    with pytest.raises(ValueError, match="track_margin"):
        nmpc_config({**values, "track_margin": 0.5})
    with pytest.raises(ValueError, match="Q"):
        NmpcConfig(Q=(1.0, -1.0, 1.0, 1.0))


def test_config_round_trips_through_a_dict() -> None:
    cfg = NmpcConfig(actuator=V5, track_limit=TRACK, horizon=30, Q=(1.0, 2.0, 3.0, 4.0))
    assert NmpcConfig.from_dict(cfg.to_dict()) == cfg


def test_a_cart_beyond_the_track_margin_is_brought_back_within_the_recovery_bound() -> None:
    """The OCP keeps |x| <= 0.45 m; from x = 0.455 m (no solution there) the recovery bound
    0.49 m gives the NMPC's own moves: the cart goes out first (to lean the pole inwards:
    the cart-pole is non-minimum phase) and comes back inside the 0.45 m."""
    ctrl = nmpc(recovery_margin=0.01)
    tr = integrate(2.5, initial_state=(0.455, 0.0, math.pi, 0.0), controller=ctrl,
                   actuator=V5, track_limit=TRACK)
    assert ctrl.counts[NmpcSource.FALLBACK] == 0 and ctrl.recoveries >= 1
    assert tr.tripped_at is None and np.max(np.abs(tr.states[:, 0])) <= 0.49 + 1e-3
    assert np.max(tr.states[:, 0]) > 0.46  # out first
    assert abs(tr.states[-1, 0]) < 0.05 and upright_at_end(tr.states)


def test_beyond_the_recovery_bound_the_fallback_answers_naming_both_bounds(
        caplog: pytest.LogCaptureFixture) -> None:
    ctrl = nmpc(recovery_margin=0.02)
    dev = np.array([0.49, 0.0, 0.05, 0.0])  # beyond 0.45 m and 0.48 m
    with caplog.at_level(logging.WARNING, logger=nmpc_module.__name__):
        step = ctrl.step(dev)
    assert step.source is NmpcSource.FALLBACK and step.status == "infeasible start"
    assert step.force == ctrl.lqr_force(dev) and ctrl.recoveries == 0
    line = caplog.records[0].getMessage()
    assert "0.45" in line and "0.48" in line and "recovery_margin" in line


def test_without_a_recovery_margin_a_start_inside_the_track_margin_is_unchanged() -> None:
    """The recovery bound is only tried when the OCP at track_margin has no solution: a
    start it solves gets the same move with and without it."""
    dev = np.array([0.1, 0.0, math.radians(5.0), 0.0])
    plain, wide = nmpc(), nmpc(recovery_margin=0.02)
    assert wide.step(dev).force == pytest.approx(plain.step(dev).force, abs=1e-9)
    assert wide.recoveries == 0


@pytest.mark.parametrize("margin", [0.05, 0.1, -0.01, math.nan])
def test_a_recovery_margin_not_below_the_track_margin_is_refused(margin: float) -> None:
    with pytest.raises(ValueError, match="recovery_margin"):
        NmpcConfig(actuator=V5, track_limit=TRACK, track_margin=0.05, recovery_margin=margin)


def test_the_spec_passes_the_recovery_margin_and_the_config_round_trips_it() -> None:
    values = NMPC_SPEC.validate({"track_limit": 0.5, "actuator.kind": "dc_motor",
                                 "actuator.v_max": 5.0, "track_margin": 0.35,
                                 "recovery_margin": 0.05})
    cfg = nmpc_config(values)
    assert cfg.x_max == pytest.approx(0.15) and cfg.x_recovery == pytest.approx(0.45)
    assert NmpcConfig.from_dict(cfg.to_dict()) == cfg
    assert nmpc_config(NMPC_SPEC.validate({})).x_recovery is None
    with pytest.raises(ParamError, match="recovery_margin"):
        NMPC_SPEC.validate({"recovery_margin": -1.0})
