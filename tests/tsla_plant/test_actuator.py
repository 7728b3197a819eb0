"""The voltage-to-force actuator against the spec's motor equation, evaluated by hand."""

from __future__ import annotations

import math

import pytest

from tsla_plant.actuator import Actuator, ActuatorKind, ActuatorParams
from tsla_plant.simulator import PlantSim

RM, KT, KM, KG, R = 2.6, 0.00767, 0.00767, 3.71, 6.35e-3


def motor_force(v: float, xdot: float) -> float:
    return KG * KT * (v * R - KG * KM * xdot) / (RM * R**2)


def test_ideal_is_identity() -> None:
    a = Actuator(ActuatorParams())
    assert a.force(a.voltage(12.5, 3.0), 3.0) == 12.5


def test_dc_motor_equation_with_back_emf() -> None:
    a = Actuator(ActuatorParams(kind=ActuatorKind.DC_MOTOR, back_emf_compensation=False))
    for v, xd in [(3.0, 0.0), (5.0, 0.4), (-2.0, -1.0)]:
        assert a.force(v, xd) == pytest.approx(motor_force(v, xd), rel=1e-12)
    # conversion: V = F / (dF/dV) at standstill
    assert a.voltage(1.0, 0.0) == pytest.approx(RM * R / (KG * KT), rel=1e-12)


def test_dc_motor_saturates_and_compensates() -> None:
    a = Actuator(ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=10.0))
    assert a.voltage(1e3, 0.0) == 10.0 and a.voltage(-1e3, 0.0) == -10.0
    # with compensation an unsaturated command is applied exactly at the current velocity
    assert a.force(a.voltage(4.0, 0.7), 0.7) == pytest.approx(4.0, rel=1e-12)
    # max force at standstill: 10 V
    assert a.force(a.voltage(1e3, 0.0), 0.0) == pytest.approx(motor_force(10.0, 0.0))


def test_dc_motor_tick_applies_back_emf_damping() -> None:
    """With the voltage held, a moving cart gets less force than the ideal actuator."""
    p = ActuatorParams(kind=ActuatorKind.DC_MOTOR, back_emf_compensation=False)
    sim = PlantSim(actuator=p, initial_state=[0, 1.0, math.pi, 0])
    res = sim.tick(2.0)
    assert res.applied_force < 2.0 - 7.0 * 0.9  # about 7.7 N/(m/s) of damping at 1 m/s


def test_nan_command_never_reaches_the_physics() -> None:
    sim = PlantSim(initial_state=[0, 0, math.pi + 0.1, 0])
    before = sim.state
    with pytest.raises(ValueError, match="command"):
        sim.tick(math.nan)
    assert sim.state == before and sim.tick_count == 0


def test_track_limit_trips_the_amplifier() -> None:
    sim = PlantSim(track_limit=0.05)
    for _ in range(200):
        res = sim.tick(5.0)
    assert res.tripped and sim.tripped
    assert sim.tick(5.0).applied_force == 0.0
    sim.reset()
    assert not sim.tripped


def test_divergence_freezes_instead_of_crashing() -> None:
    sim = PlantSim(initial_state=[0, 0, math.pi, 0])
    for _ in range(50):
        res = sim.tick(1e12)
    assert res.diverged and sim.diverged
    assert all(math.isfinite(v) for v in sim.state)
    frozen = sim.state
    sim.tick(0.0)
    assert sim.state == frozen
    sim.reset()
    assert not sim.diverged


def test_dac_quantises_the_held_voltage_to_its_steps() -> None:
    """12 bits over ±10 V: steps of 20 / 4096 V; the voltage is the nearest step."""
    exact = Actuator(ActuatorParams(kind="dc_motor"))
    dac = Actuator(ActuatorParams(kind="dc_motor", dac_bits=12))
    step = 20.0 / 4096
    for command in (0.37, -2.9, 5.0, 40.0):
        v = exact.voltage(command, 0.05)
        q = dac.voltage(command, 0.05)
        assert q / step == pytest.approx(round(q / step), abs=1e-9)
        assert abs(q - v) <= step / 2 + 1e-12
        assert abs(q) <= 10.0
