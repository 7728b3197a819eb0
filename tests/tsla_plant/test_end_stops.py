"""The track's end stops: the impact rule against hand-derived values and the pendulum's
angular momentum about the hinge, the per-tick simulator on a coasting cart, the offline
core against the batched core on lost runs, and the plant's parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.batch import batch_law
from tsla_controllers.lqr import LqrController
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.batch import BatchPlant, simulate
from tsla_plant.config import PlantConfig
from tsla_plant.dynamics import end_stop
from tsla_plant.errors import ParameterError
from tsla_plant.integrate import integrate
from tsla_plant.node_spec import PLANT_SPEC
from tsla_plant.params import PendulumParams
from tsla_plant.simulator import PlantSim

P = PendulumParams()  # m = 0.2 kg, l = 0.3 m, I = 0.006 kg m^2
END = 0.55


def _hinge_momentum(p: PendulumParams, state: tuple[float, float, float, float]) -> float:
    """The pendulum's angular momentum about the hinge [kg m^2/s]: I w + m (r x v_cm) with
    r = l (sin th, -cos th) and v_cm = (xdot + l cos th w, l sin th w)."""
    _, v, th, w = state
    m, l = p.pole_mass, p.pole_length
    r = (l * math.sin(th), -l * math.cos(th))
    vcm = (v + l * math.cos(th) * w, l * math.sin(th) * w)
    return p.pole_inertia * w + m * (r[0] * vcm[1] - r[1] * vcm[0])


def test_a_hanging_pendulum_on_a_cart_hitting_the_stop_swings_on_at_the_hand_value() -> None:
    """m l / (I + m l^2) = 0.06 / 0.024 = 2.5 1/m: a cart at 0.8 m/s gives 2.0 rad/s, towards
    the stop (the bob's horizontal position is x + l sin(theta))."""
    after, hit = end_stop(P, (END + 1e-3, 0.8, 0.0, 0.0), END)
    assert hit and after == pytest.approx((END, 0.0, 0.0, 2.0), abs=1e-15)
    after, hit = end_stop(P, (-END - 1e-3, -0.8, 0.0, 0.0), END)
    assert hit and after == pytest.approx((-END, 0.0, 0.0, -2.0), abs=1e-15)


def test_an_upright_pendulum_falls_on_over_the_stop() -> None:
    """Upright (cos(theta) = -1) the bob is above the hinge: it keeps moving towards the
    stop, i.e. theta decreases, at the same 2.5 1/m x 0.8 m/s."""
    after, _ = end_stop(P, (END + 1e-4, 0.8, math.pi, 0.0), END)
    assert after[3] == pytest.approx(-2.0, abs=1e-12)


@pytest.mark.parametrize("theta, w, v", [(2.5, -1.0, 0.7), (0.3, 4.0, 1.9), (-1.2, 0.5, 0.2)])
def test_the_impact_keeps_the_pendulums_angular_momentum_about_the_hinge(
        theta: float, w: float, v: float) -> None:
    before = (END + 2e-3, v, theta, w)
    after, hit = end_stop(P, before, END)
    assert hit and after[0] == END and after[1] == 0.0 and after[2] == theta
    assert _hinge_momentum(P, after) == pytest.approx(_hinge_momentum(P, before), rel=1e-12)


def test_a_cart_inside_the_track_or_moving_back_in_keeps_its_velocity() -> None:
    inside = (0.3, 2.0, 1.0, 1.0)
    assert end_stop(P, inside, END) == (inside, False)
    assert end_stop(P, inside, math.inf) == (inside, False)
    back, hit = end_stop(P, (END + 1e-3, -0.5, 1.0, 1.0), END)
    assert hit and back == (END, -0.5, 1.0, 1.0)


def test_the_simulator_stops_a_coasting_cart_at_the_end_and_the_pendulum_swings() -> None:
    """No force, no friction: a cart at 1 m/s 2 mm short of the stop reaches it within the
    first 5 ms tick; it ends the tick on the stop at rest, and the hanging pendulum swings
    towards the stop at about 2.5 1/m x 1 m/s (less what gravity takes in the 3 ms left)."""
    p = P.replace(cart_friction=0.0)
    sim = PlantSim(p, initial_state=(END - 2e-3, 1.0, 0.0, 0.0), track_end=END)
    res = sim.tick(0.0)
    assert res.at_end and not res.tripped
    x, v, _, w = sim.state
    assert x == END and v == 0.0 and w == pytest.approx(2.5, rel=0.02)
    for _ in range(20):  # pushed on by the swinging pendulum, the cart stays at the stop
        sim.tick(0.0)
    assert sim.state[0] <= END


def _lost_case(friction: float) -> tuple[PendulumParams, ActuatorParams, list[float]]:
    p = P.replace(coulomb_friction=friction, static_friction=1.5 * friction)
    act = ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=5.0)
    return p, act, [0.0, 0.0, math.pi + math.radians(27.6), 0.0]


@pytest.mark.parametrize("friction", [0.0, 0.4])
def test_the_offline_and_the_batched_core_agree_on_a_run_lost_into_the_stop(
        friction: float) -> None:
    """The LQR at ±5 V loses 27.6 deg from rest: the cart trips the 0.5 m limit and rolls
    into the 0.55 m stop, where it ends (today's core without stops runs it metres away)."""
    p, act, s0 = _lost_case(friction)
    ref = integrate(5.0, p, s0, LqrController(), actuator=act, track_limit=0.5,
                    track_end=END)
    assert ref.tripped_at is not None and ref.end_at is not None
    assert np.max(np.abs(ref.states[:, 0])) == END
    out = simulate(BatchPlant.from_params([p, p], act), batch_law(LqrController(), 2), 5.0,
                   initial_state=np.array([s0, s0]), track_limit=0.5, track_end=END)
    for case in range(2):
        np.testing.assert_allclose(out.states[:, :, case].T, ref.states, rtol=0, atol=1e-9)
        assert out.tripped_at[case] == pytest.approx(ref.tripped_at)
    free = integrate(5.0, p, s0, LqrController(), actuator=act, track_limit=0.5)
    assert np.max(np.abs(free.states[:, 0])) > 1.0 and free.end_at is None


def test_without_end_stops_the_cores_are_unchanged() -> None:
    p, act, s0 = _lost_case(0.0)
    a = integrate(2.0, p, s0, LqrController(), actuator=act, track_limit=0.5)
    b = integrate(2.0, p, s0, LqrController(), actuator=act, track_limit=0.5,
                  track_end=math.inf)
    np.testing.assert_array_equal(a.states, b.states)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_a_track_end_that_is_not_positive_is_refused_naming_it(bad: float) -> None:
    with pytest.raises(ParameterError, match="track_end"):
        PlantSim(P, track_end=bad)
    with pytest.raises(ParameterError, match="track_end"):
        PlantConfig.from_flat({"track_end": bad})
    with pytest.raises(ParameterError, match="track_end"):
        simulate(BatchPlant.from_params([P]), None, 0.1, track_end=bad)


def test_the_plant_declares_track_end_and_refuses_a_start_beyond_it() -> None:
    cfg = PlantConfig.from_flat({"track_end": 0.6, "track_limit": 0.5})
    assert cfg.track_end == 0.6 and cfg.to_flat()["track_end"] == 0.6
    assert PlantConfig().track_end == math.inf
    param = next(p for p in PLANT_SPEC.params if p.name == "track_end")
    assert param.unit == "m" and param.allow_inf and param.default == math.inf
    with pytest.raises(ParameterError, match="initial_state"):
        PlantConfig.from_flat({"track_end": 0.2, "initial_state": [0.3, 0.0, math.pi, 0.0]})
