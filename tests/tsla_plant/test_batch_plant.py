"""The batched plant: every trajectory equals the per-case core's.

The reference is :func:`tsla_plant.integrate.integrate` (``PlantSim``, scalar code) with
the same controller objects, on random cases: masses, lengths, frictions, actuator kinds,
amplifier limits, delays, initial states, impulses and noise on either target, track
trips, and LQR / PID / PI / ANFIS.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from tsla_controllers.anfis import train_anfis
from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.base import output_stage
from tsla_controllers.batch import batch_law
from tsla_controllers.lqr import LqrController
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.batch import BatchPlant, simulate, wrap_angle
from tsla_plant.batch_inputs import BatchDisturbance, schedule_series
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_plant.dynamics import wrap_angle as scalar_wrap
from tsla_plant.errors import ParameterError
from tsla_plant.integrate import integrate
from tsla_plant.params import PendulumParams

TOL = 1e-12


def _anfis() -> AnfisController:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 4)) * [0.05, 0.2, 0.05, 0.3]
    K = np.array([-34.641, -20.726, 67.034, 13.088])
    y = -X @ K + 0.01 * rng.normal(size=400)
    return AnfisController(train_anfis(X, y, epochs=3).model)


FACTORIES = {
    "lqr": lambda: LqrController(),
    "lqr_limited": lambda: LqrController(force_limit=4.0),
    "pid": lambda: PidController(**PAPER_PID),
    "pi": lambda: PidController(**PAPER_PI, output_limit=8.0),
    "anfis": _anfis,
}


def _random_cases(rng: np.random.Generator, n: int) -> dict[str, list]:
    p0 = PendulumParams()
    pends, acts, delays, inits, scheds = [], [], [], [], []
    for _ in range(n):
        pends.append(p0.replace(pole_mass=p0.pole_mass * rng.uniform(0.3, 2.5),
                                pole_length=p0.pole_length * rng.uniform(0.3, 2.5),
                                cart_mass=p0.cart_mass * rng.uniform(0.5, 2.0),
                                cart_friction=p0.cart_friction * rng.uniform(0.0, 5.0)))
        if rng.random() < 0.5:
            acts.append(ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=rng.uniform(1.0, 12.0),
                                       back_emf_compensation=bool(rng.random() < 0.7)))
        else:
            acts.append(ActuatorParams())
        delays.append(int(rng.integers(0, 4)))
        inits.append([rng.uniform(-0.1, 0.1), 0.0, math.pi + rng.uniform(-0.2, 0.2),
                      rng.uniform(-0.5, 0.5)])
        imps = [Impulse(rng.uniform(-1, 1) * (0.5 if tgt == "pole" else 3.0),
                        rng.uniform(0.02, 0.2), tgt, time=rng.uniform(0.1, 1.5))
                for tgt in rng.choice(["pole", "cart"], size=int(rng.integers(0, 3)))]
        noise = (BandLimitedWhiteNoise(rng.uniform(0, 1e-3), rng.choice([0.005, 0.01, 0.0123]),
                                       seed=int(rng.integers(1000)),
                                       target=str(rng.choice(["pole", "cart"])),
                                       start=rng.uniform(0, 1.0))
                 if rng.random() < 0.6 else None)
        scheds.append(DisturbanceSchedule(imps, noise))
    return {"pendulums": pends, "actuators": acts, "delays": delays, "initial": inits,
            "schedules": scheds}


class OutputStage:
    """The per-case law as a controller node answers: 0 N beyond the graph's force bound."""

    def __init__(self, law: object) -> None:
        self.law = law

    def compute(self, t: float, state: np.ndarray) -> float:
        return output_stage(float(self.law.compute(t, state)))  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", list(FACTORIES))
@pytest.mark.parametrize("track_limit", [math.inf, 0.5])
def test_random_cases_equal_the_per_case_core(name: str, track_limit: float) -> None:
    rng = np.random.default_rng(zlib.crc32(f"{name}/{track_limit}".encode()))
    n, duration = 14, 3.0
    c = _random_cases(rng, n)
    ctrl = FACTORIES[name]()
    n_ticks = round(duration * 200.0)
    dist = BatchDisturbance.per_case(c["schedules"], n_ticks, 200.0)
    bt = simulate(BatchPlant.from_params(c["pendulums"], c["actuators"]), batch_law(ctrl, n),
                  duration, initial_state=np.array(c["initial"]), disturbance=dist,
                  delay_ticks=c["delays"], track_limit=track_limit)
    kinds = set()
    for i in range(n):
        ref = integrate(duration, c["pendulums"][i], initial_state=c["initial"][i],
                        controller=OutputStage(FACTORIES[name]() if name != "anfis" else ctrl),
                        disturbance=c["schedules"][i].value, actuator=c["actuators"][i],
                        delay_ticks=c["delays"][i], track_limit=track_limit)
        got = bt.case(i)
        np.testing.assert_allclose(got.states, ref.states, rtol=0, atol=TOL)
        np.testing.assert_allclose(got.commands, ref.commands, rtol=0, atol=TOL)
        np.testing.assert_allclose(got.applied, ref.applied, rtol=0, atol=TOL)
        np.testing.assert_array_equal(got.disturbances, ref.disturbances)
        np.testing.assert_array_equal(got.t, ref.t)
        assert got.tripped_at == ref.tripped_at
        kinds.add("tripped" if ref.tripped_at is not None else "free")
    if math.isfinite(track_limit):
        assert "tripped" in kinds  # the trip path (amplifier off for good) is exercised


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the scalar core overflowing, on purpose
def test_a_diverging_case_freezes_like_plantsim() -> None:
    """Positive feedback on the cart: the state leaves the representable range, and both
    cores freeze at the last finite state (|velocity| past DIVERGENCE_LIMIT)."""
    from tsla_plant.simulator import DIVERGENCE_LIMIT, PlantSim

    p = PendulumParams()
    ctrl = LqrController(K=[-500.0, -50.0, 0.0, 0.0])
    sched = DisturbanceSchedule([Impulse(1.0, 0.1, "cart", time=0.5)],
                                BandLimitedWhiteNoise(1e-4, 0.01, target="cart"))
    duration = 3.0
    ref = integrate(duration, p, controller=ctrl, disturbance=sched.value)
    stable = LqrController()
    bt = simulate(BatchPlant.from_params([p, p]), batch_law([ctrl, stable], 2), duration,
                  disturbance=BatchDisturbance.shared(sched, round(duration * 200), 200.0),
                  command_bound=math.inf)  # let the positive feedback run away
    assert math.isfinite(bt.diverged_at[0]) and math.isnan(bt.diverged_at[1])
    k = round(bt.diverged_at[0] * 200)
    got = bt.case(0)
    np.testing.assert_array_equal(got.states, ref.states)
    np.testing.assert_array_equal(got.applied, ref.applied)
    assert k < 600 and np.all(ref.states[k:] == ref.states[k])  # frozen from there on
    # the scalar simulator agrees that this tick leaves the representable range
    sim = PlantSim(p)
    sim.state = tuple(float(v) for v in ref.states[k - 1])
    assert sim.tick(float(ref.commands[k - 1]), *ref.disturbances[k - 1]).diverged
    assert np.max(np.abs(ref.states[:, 1])) < DIVERGENCE_LIMIT


def test_disturbance_series_equal_the_schedule_values() -> None:
    rng = np.random.default_rng(4)
    for _ in range(10):
        sched = DisturbanceSchedule(
            [Impulse(rng.normal(), rng.uniform(0.001, 0.3), str(rng.choice(["cart", "pole"])),
                     time=rng.uniform(0, 2)) for _ in range(3)],
            [BandLimitedWhiteNoise(rng.uniform(0, 0.1), float(rng.choice([0.005, 0.0071])),
                                   seed=int(rng.integers(50)), target=t, start=rng.uniform(0, 1),
                                   stop=rng.choice([None, 4.0]))
             for t in ("cart", "pole")])
        rate = float(rng.choice([200.0, 333.0, 1000.0]))
        n = 3000
        force, torque = schedule_series(sched, n, rate)
        ref = np.array([sched.value(k / rate) for k in range(n)])
        np.testing.assert_array_equal(force, ref[:, 0])
        np.testing.assert_array_equal(torque, ref[:, 1])


def test_wrap_angle_matches_the_scalar_one() -> None:
    a = np.concatenate([np.linspace(-20, 20, 4001), [math.pi, -math.pi, 3 * math.pi, 0.0]])
    np.testing.assert_array_equal(wrap_angle(a), [scalar_wrap(v) for v in a])


def test_open_loop_and_shared_inputs_broadcast() -> None:
    p = PendulumParams()
    bt = simulate(BatchPlant.from_params([p] * 3), None, 1.0, initial_state=[0, 0, 3.0, 0])
    ref = integrate(1.0, p, initial_state=[0, 0, 3.0, 0])
    for i in range(3):
        np.testing.assert_array_equal(bt.case(i).states, ref.states)


def test_bad_inputs_are_refused_with_their_names() -> None:
    plant = BatchPlant.from_params([PendulumParams()] * 2)
    with pytest.raises(ParameterError, match="delay_ticks"):
        simulate(plant, None, 1.0, delay_ticks=[0, -1])
    with pytest.raises(ParameterError, match="initial_state"):
        simulate(plant, None, 1.0, initial_state=np.zeros((3, 4)))
    with pytest.raises(ParameterError, match="substeps"):
        simulate(plant, None, 1.0, substeps=0)
    with pytest.raises(ParameterError, match="actuators"):
        BatchPlant.from_params([PendulumParams()] * 2, [ActuatorParams()] * 3)
    with pytest.raises(ParameterError, match="disturbance"):
        simulate(plant, None, 1.0, disturbance=BatchDisturbance.zero(10))
