"""The swing-up law: its pieces against the plant's own equations, and the whole law from
hanging on the ``ip02`` hardware profile (offline, on the plant's integrator).

``pytest`` in this package's folder; no ROS.
"""

from __future__ import annotations

import math

import numpy as np
from tsla_swingup.law import (
    NAME,
    RECORD,
    Mode,
    SwingUpController,
    force_for_acceleration,
    pole_energy,
)

from tsla_controllers import registry
from tsla_plant.config import PlantConfig
from tsla_plant.dynamics import derivatives, from_deviation
from tsla_plant.integrate import integrate
from tsla_plant.params import PendulumParams

TRACK_LIMIT = 0.4
"""|x| the run must stay within [m] (the IP02's track: about +-0.4 m of travel)."""
CATCH = (math.radians(15.0), math.radians(150.0))


def test_the_record_is_a_valid_controller_record() -> None:
    assert RECORD.name == NAME == "swingup"
    assert registry.check_record(RECORD) is None
    law = RECORD.factory({p.name: p.default for p in RECORD.params})
    assert isinstance(law, SwingUpController)


def test_the_energy_is_zero_upright_at_rest_and_minus_two_mgl_hanging() -> None:
    p = PendulumParams()
    mgl = p.pole_mass * p.gravity * p.pole_length
    assert pole_energy(p, 0.0, 0.0) == 0.0
    assert math.isclose(pole_energy(p, math.pi, 0.0), -2 * mgl)


def test_the_force_gives_the_asked_cart_acceleration_on_the_plant() -> None:
    p = PendulumParams()
    rng = np.random.default_rng(3)
    for _ in range(20):
        dev = rng.uniform([-0.3, -1.0, -math.pi, -5.0], [0.3, 1.0, math.pi, 5.0])
        a = float(rng.uniform(-5.0, 5.0))
        f = force_for_acceleration(p, dev, a)
        xddot = derivatives(p, from_deviation(dev), f)[1]
        assert math.isclose(xddot, a, rel_tol=1e-9, abs_tol=1e-9)


def test_it_swings_up_from_hanging_on_ip02_catches_and_holds_within_the_track() -> None:
    cfg = PlantConfig.from_flat({"hardware.profile": "ip02", "track_limit": TRACK_LIMIT,
                                 "initial_state": [0.0, 0.0, 0.0, 0.0]})
    assert cfg.actuator.kind.value == "dc_motor" and cfg.command_delay == 1
    law = SwingUpController()
    run = integrate(15.0, cfg.model, cfg.initial_state, law, None, cfg.actuator, cfg.rate_hz,
                    cfg.substeps, delay_ticks=cfg.command_delay, sensors=cfg.sensors,
                    track_limit=cfg.track_limit)
    dev = run.deviation
    assert run.tripped_at is None
    assert np.max(np.abs(dev[:, 0])) < TRACK_LIMIT - 0.1
    upright = (np.abs(dev[:, 2]) < CATCH[0]) & (np.abs(dev[:, 3]) < CATCH[1])
    first = int(np.argmax(upright))
    assert upright[first] and run.t[first] < 8.0  # caught within 8 s
    assert np.all(np.abs(dev[first:, 2]) < math.radians(30.0))  # and never released
    assert np.all(np.abs(dev[-400:, 2]) < math.radians(1.0))  # upright for the last 2 s
    assert law.mode is Mode.CATCH
    # the amplifier's limit: the dc_motor clips the voltage; the force stays in its range
    assert np.max(np.abs(run.applied)) < 20.0
