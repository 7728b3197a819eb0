"""The hardware profile in the batched plant: sensors, dry friction and the DAC.

Reference: :func:`tsla_plant.integrate.integrate` with ``sensors=SensorParams(...)`` (the
per-case :class:`~tsla_plant.sensors.SensorChain`), the stick-slip sub-step of
:mod:`tsla_plant.friction` and the actuator's DAC, on random cases; true and measured
trajectories must agree to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_controllers.batch import batch_law
from tsla_controllers.lqr import LqrController
from tsla_controllers.pid import PAPER_PID, PidController
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.batch import BatchPlant, simulate
from tsla_plant.batch_inputs import BatchDisturbance
from tsla_plant.batch_sensors import BatchSensors
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_plant.errors import ParameterError
from tsla_plant.integrate import integrate
from tsla_plant.params import PendulumParams
from tsla_plant.sensors import SensorParams

TOL = 1e-12


def _random(rng: np.random.Generator, n: int) -> tuple[list, list, list, np.ndarray]:
    pends, acts, sens = [], [], []
    for _ in range(n):
        pends.append(PendulumParams(coulomb_friction=float(rng.choice([0.0, 0.05, 0.1, 0.3])),
                                    static_friction=float(rng.choice([0.0, 0.15, 0.4])),
                                    pole_mass=0.2 * rng.uniform(0.5, 1.5)))
        acts.append(ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=float(rng.uniform(3, 12)),
                                   dac_bits=int(rng.choice([0, 6, 12])))
                    if rng.random() < 0.6 else ActuatorParams())
        sens.append(SensorParams(
            cart_resolution=float(rng.choice([0.0, 2.275e-5, 1e-3])),
            pole_resolution=float(rng.choice([0.0, 2 * math.pi / 4096, 0.01])),
            velocity_order=int(rng.integers(0, 3)),
            velocity_cutoff_hz=float(rng.uniform(10, 90)),
            velocity_damping=float(rng.uniform(0.4, 1.5)),
            cart_noise_std=float(rng.choice([0.0, 1e-4])),
            pole_noise_std=float(rng.choice([0.0, 1e-3])),
            noise_seed=int(rng.integers(100)), measurement_delay=int(rng.integers(0, 3))))
    init = np.array([[rng.uniform(-0.05, 0.05), 0.0, math.pi + rng.uniform(-0.05, 0.05), 0.0]
                     for _ in range(n)])
    return pends, acts, sens, init


@pytest.mark.parametrize("name", ["lqr", "pid"])
def test_sensors_friction_and_dac_equal_the_per_case_core(name: str) -> None:
    rng = np.random.default_rng(8 if name == "lqr" else 9)
    n, duration = 16, 3.0
    pends, acts, sens, init = _random(rng, n)
    make = LqrController if name == "lqr" else (lambda: PidController(**PAPER_PID))
    sched = DisturbanceSchedule([Impulse(0.3, 0.1, "pole", time=0.5)],
                                BandLimitedWhiteNoise(1e-4, 0.01, target="cart"))
    delays = rng.integers(0, 3, n)
    bt = simulate(BatchPlant.from_params(pends, acts), batch_law(make(), n), duration,
                  initial_state=init,
                  disturbance=BatchDisturbance.shared(sched, round(duration * 200), 200.0),
                  delay_ticks=delays, sensor=BatchSensors(sens, n, 1 / 200.0))
    for i in range(n):
        ref = integrate(duration, pends[i], initial_state=init[i], controller=make(),
                        disturbance=sched.value, actuator=acts[i], delay_ticks=int(delays[i]),
                        sensors=sens[i])
        got = bt.case(i)
        np.testing.assert_allclose(got.states, ref.states, rtol=0, atol=TOL)
        np.testing.assert_allclose(got.applied, ref.applied, rtol=0, atol=TOL)
        assert got.measured is not None
        np.testing.assert_allclose(got.measured, ref.states if ref.measured is None
                                   else ref.measured, rtol=0, atol=TOL)
    # the paths were exercised: cases held by static friction, measurements != true state
    assert np.any((bt.states[1] == 0.0).sum(axis=0) > 5)
    assert np.any(bt.measured != bt.states)


def test_sensor_stage_alone_equals_the_chain() -> None:
    """Open loop, one profile for all cases: the measured state equals the chain's."""
    from tsla_plant.sensors import SensorChain

    p = SensorParams(cart_resolution=1e-3, pole_resolution=0.01, velocity_order=2,
                     velocity_cutoff_hz=40.0, cart_noise_std=2e-4, noise_seed=3,
                     measurement_delay=2)
    bt = simulate(BatchPlant.from_params([PendulumParams()] * 3), None, 1.0,
                  initial_state=[0.0, 0.1, 3.0, 0.0], sensor=BatchSensors(p, 3, 0.005))
    chain = SensorChain(p, 0.005, (0.0, 0.1, 3.0, 0.0))
    want = np.array([chain.measure(k, tuple(bt.states[:, k, 0])) for k in range(201)])
    for i in range(3):
        np.testing.assert_array_equal(bt.measured[:, :, i].T, want)


def test_sensor_stage_refuses_a_cutoff_above_nyquist() -> None:
    with pytest.raises(ParameterError, match="Nyquist"):
        BatchSensors(SensorParams(velocity_order=1, velocity_cutoff_hz=150.0), 2, 0.005)
    with pytest.raises(ParameterError, match="sensors"):
        BatchSensors([SensorParams()] * 3, 2, 0.005)
