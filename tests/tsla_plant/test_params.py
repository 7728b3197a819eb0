"""Parameter validation: clear errors that name the value."""

from __future__ import annotations

import math

import pytest

from tsla_plant import ParameterError, PendulumParams
from tsla_plant.actuator import ActuatorParams
from tsla_plant.config import PlantConfig, PlantMode


def test_defaults_are_ctms_with_errata_inertia() -> None:
    p = PendulumParams()
    assert (p.cart_mass, p.pole_mass, p.cart_friction, p.pole_length, p.pole_inertia,
            p.gravity) == (0.5, 0.2, 0.1, 0.3, 0.006, 9.8)
    assert p.denominator == pytest.approx(0.0132)


@pytest.mark.parametrize("field,value", [("cart_mass", -1.0), ("pole_mass", 0.0),
                                         ("pole_length", math.nan), ("pole_inertia", 0.0),
                                         ("gravity", -9.8), ("cart_friction", -0.1)])
def test_invalid_physical_parameters_are_refused(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=field) as info:
        PendulumParams(**{field: value})
    assert isinstance(info.value, ValueError)
    assert "must be" in str(info.value)


def test_zero_friction_is_allowed() -> None:
    assert PendulumParams(cart_friction=0.0).cart_friction == 0.0


def test_unknown_keys_are_refused() -> None:
    with pytest.raises(ParameterError, match="mass_of_cart"):
        PendulumParams.from_mapping({"mass_of_cart": 1.0})
    with pytest.raises(ParameterError, match=r"actuator\.volts"):
        ActuatorParams.from_mapping({"volts": 1.0})


def test_plant_config_from_flat() -> None:
    cfg = PlantConfig.from_flat({"model.pole_mass": 0.3, "mode": "lockstep", "rate_hz": 500,
                                 "actuator.kind": "dc_motor", "initial_state": [0, 0, 3, 0]})
    assert cfg.model.pole_mass == 0.3 and cfg.mode is PlantMode.LOCKSTEP
    assert cfg.actuator.kind.value == "dc_motor"
    assert cfg.stamp_ns(3) == 6_000_000
    assert PlantConfig.from_flat(cfg.to_flat()) == cfg
    with pytest.raises(ParameterError, match="mode: 'fast' is invalid"):
        PlantConfig.from_flat({"mode": "fast"})
    with pytest.raises(ParameterError, match=r"model\.pole_mass"):
        PlantConfig.from_flat({"model.pole_mass": -1})
    with pytest.raises(ParameterError, match="rate_hz"):
        PlantConfig.from_flat({"rate_hz": 5000})


def test_plant_config_from_flat_reports_every_problem_at_once() -> None:
    """A misspelt name, a wrong type and a value out of range: one error naming all three,
    each at its flat name, the misspelt one with the nearest known name."""
    from tsla_msgs_py.errors import ValidationError
    from tsla_plant.errors import PlantConfigError

    with pytest.raises(PlantConfigError) as info:
        PlantConfig.from_flat({"rate_hx": 100.0, "substeps": "five", "model.pole_mass": -1.0},
                              source="p.yaml")
    err = info.value
    assert isinstance(err, ParameterError) and isinstance(err, ValidationError)
    lines = str(err).splitlines()
    assert lines[0] == "p.yaml: 3 problems:"
    assert sorted(lines[1:]) == [
        "  model.pole_mass: -1.0 is invalid: it must be a finite number in (0, 1e+06]",
        "  rate_hx: unknown plant parameter (did you mean 'rate_hz'?)",
        "  substeps: 'five' is invalid: it must be an integer"]
    # checks between values run once each value is valid on its own
    with pytest.raises(PlantConfigError, match=r"velocity\.cutoff_hz: .*Nyquist"):
        PlantConfig.from_flat({"rate_hz": 100.0, "velocity.filter_order": 1,
                               "velocity.cutoff_hz": 60.0})


def test_realtime_priority_is_an_integer_from_0_to_99() -> None:
    assert PlantConfig().realtime_priority == 50  # what ros2_control's manager asks for
    assert PlantConfig.from_flat({"realtime_priority": 0}).realtime_priority == 0
    assert PlantConfig.from_flat({"realtime_priority": 99.0}).realtime_priority == 99
    for bad in (100, -1, 2.5, True):
        with pytest.raises(ParameterError, match="realtime_priority"):
            PlantConfig.from_flat({"realtime_priority": bad})
