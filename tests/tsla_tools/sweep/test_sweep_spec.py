"""Sweep files: the shipped one, and bad input refused with its key path."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tsla_plant.params import PendulumParams
from tsla_tools.analysis.robustness import scaled_pendulum
from tsla_tools.errors import YamlError
from tsla_tools.sweep import SweepSpecError, case_table, load_spec, parse_spec
from tsla_tools.sweep.params import build_cases

ROOT = Path(__file__).resolve().parents[3]


def _base(**over: Any) -> dict[str, Any]:
    data: dict[str, Any] = {"name": "t", "mode": "grid", "controllers": ["lqr"],
                            "parameters": {"model.pole_mass": {"scale": [0.5, 2.0], "count": 3}}}
    data.update(over)
    return data


def _error(data: Any) -> str:
    with pytest.raises(SweepSpecError) as info:
        parse_spec(data, "my_sweep.yaml")
    return str(info.value)


def test_shipped_mass_length_sweep() -> None:
    spec = load_spec(ROOT / "scenarios" / "sweep_mass_length.yaml")
    assert spec.mode == "grid" and spec.n_cases == 41 * 41
    assert spec.controllers == ("lqr", "pid", "pi") and spec.inertia == "rod"
    table = case_table(spec)
    kmass = table.factors["model.pole_mass"]
    klen = table.factors["model.pole_length"]
    assert kmass.min() == 0.25 and kmass.max() == 2.0 and len(np.unique(kmass)) == 41
    assert len(np.unique(klen)) == 41
    # the first axis varies slowest
    assert np.all(kmass[:41] == 0.25) and np.all(klen[:41] == np.linspace(0.25, 2.0, 41))
    # the pendulum stays a uniform rod, exactly as robustness.scaled_pendulum builds it
    idx = np.array([0, 40, 100, 860, 1680])
    rows, factors = ({k: v[idx] for k, v in table.values.items()},
                     {k: v[idx] for k, v in table.factors.items()})
    ci = build_cases(rows, factors, idx, spec.nominal, spec.impulse, spec.noise, spec.inertia)
    for j, i in enumerate(idx):
        ref = scaled_pendulum(float(kmass[i]), float(klen[i]))
        assert ci.pendulums[j] == ref
        p = ci.pendulums[j]
        assert p.pole_inertia == pytest.approx(p.pole_mass * p.pole_length**2 / 3, rel=1e-12)


def test_monte_carlo_is_seeded_and_within_bounds() -> None:
    data = _base(mode="monte_carlo", samples=500, seed=3, parameters={
        "model.cart_friction": {"min": 0.0, "max": 0.5},
        "actuator.kind": {"values": ["ideal", "dc_motor"]},
        "model.pole_mass": {"scale": [0.5, 2.0], "log": True},
        "delay.command_ticks": {"values": [0, 1, 2]}})
    a, b = case_table(parse_spec(data)), case_table(parse_spec(data))
    for k in a.values:
        np.testing.assert_array_equal(a.values[k], b.values[k])
    f = a.values["model.cart_friction"]
    assert f.min() >= 0 and f.max() <= 0.5
    m = a.factors["model.pole_mass"]
    assert m.min() >= 0.5 and m.max() <= 2.0 and np.median(m) < 1.25  # log-uniform
    assert set(a.values["actuator.kind"]) == {"ideal", "dc_motor"}
    assert set(a.values["delay.command_ticks"].tolist()) == {0, 1, 2}
    c = case_table(parse_spec({**data, "seed": 4}))
    assert not np.array_equal(a.values["model.cart_friction"], c.values["model.cart_friction"])


def test_unknown_parameter_suggests_the_nearest() -> None:
    msg = _error(_base(parameters={"model.pole_mas": {"scale": [0.5, 2], "count": 3}}))
    assert "my_sweep.yaml" in msg and "parameters.model.pole_mas" in msg
    assert "did you mean 'model.pole_mass'" in msg
    msg = _error(_base(parameters={"pole_length": {"scale": [0.5, 2], "count": 3}}))
    assert "did you mean 'model.pole_length'" in msg


@pytest.mark.parametrize("axis, key, words", [
    ({"min": 2.0, "max": 1.0, "count": 3}, "parameters.model.pole_mass", "empty range"),
    ({"scale": [1.0, 2.0], "count": 0}, "parameters.model.pole_mass.count", "empty range"),
    ({"values": []}, "parameters.model.pole_mass.values", "empty range"),
    ({"scale": [1.0, 1.0], "count": 4}, "parameters.model.pole_mass", "empty range"),
    ({"scale": [0.5, 2.0], "count": -3}, "parameters.model.pole_mass.count", "negative count"),
    ({"scale": [math.nan, 2.0], "count": 3}, "parameters.model.pole_mass.scale[0]", "finite"),
    ({"min": 0.1, "max": math.inf, "count": 3}, "parameters.model.pole_mass.max", "finite"),
    ({"min": -1.0, "max": 1.0, "count": 3}, "parameters.model.pole_mass", "domain"),
    # past the plant's own bound (1e6): refused here, not mid-run after chunks were written
    ({"min": 0.1, "max": 1.0e7, "count": 3}, "parameters.model.pole_mass", "(0, 1e+06]"),
    ({"scale": [0.5, 1e8], "count": 3}, "parameters.model.pole_mass", "(0, 1e+06]"),
    ({"scale": [0.5, 2.0]}, "parameters.model.pole_mass.count", "missing"),
    ({"scale": [0.5, 2.0], "count": 3, "step": 1}, "parameters.model.pole_mass.step",
     "unknown key"),
])
def test_bad_axes_are_refused_with_path_and_key(axis: dict, key: str, words: str) -> None:
    msg = _error(_base(parameters={"model.pole_mass": axis}))
    assert "my_sweep.yaml" in msg and f"{key}:" in msg and words in msg, msg


def test_every_problem_is_listed_at_once() -> None:
    msg = _error({"name": "t", "mode": "grd", "controlers": ["lqr"], "duration": -1,
                  "parameters": {"model.pole_mas": {"scale": [0.5, 2], "count": 3},
                                 "actuator.v_max": {"values": [5, 10]}}})
    for part in ("mode:", "controlers: unknown key (did you mean 'controllers'?)",
                 "controllers: missing", "duration:", "parameters.model.pole_mas:",
                 "parameters.actuator.v_max: has no effect with the ideal actuator"):
        assert part in msg, (part, msg)


def test_controllers_and_options_are_checked() -> None:
    assert "did you mean 'lqr'" in _error(_base(controllers=["lqrr"]))
    assert "controllers.pid.kq" in _error(_base(controllers={"pid": {"kq": 1}}))
    assert "controllers: empty" in _error(_base(controllers=[]))
    spec = parse_spec(_base(controllers={"pid": {"kp": 40.0}, "lqr": None}))
    assert spec.controllers == ("pid", "lqr") and spec.controller_options == {"pid": {"kp": 40.0}}
    with pytest.raises(SweepSpecError, match="unknown"):
        spec.with_controllers(["lqr", "mpcc"])


def test_monte_carlo_and_disturbance_rules() -> None:
    assert "samples" in _error(_base(mode="monte_carlo"))
    msg = _error(_base(mode="monte_carlo", samples=10))
    assert "parameters.model.pole_mass.count: a monte_carlo axis is drawn" in msg
    msg = _error(_base(parameters={"noise.power": {"values": [0.0, 1e-3]}}))
    assert "define disturbance.noise" in msg
    msg = _error(_base(disturbance={"impulse": {"target": "hinge"}}))
    assert "disturbance.impulse.target" in msg
    spec = parse_spec(_base(disturbance={"impulse": None,
                                         "noise": {"power": 1e-4, "ts": 0.01}}))
    assert spec.impulse is None and spec.noise is not None and spec.t0 == 0.0


def test_nominal_plant_and_integer_parameters() -> None:
    spec = parse_spec(_base(nominal={"model.cart_mass": 0.8, "actuator.kind": "dc_motor"},
                            parameters={"actuator.v_max": {"values": [5.0, 10.0]},
                                        "delay.command_ticks": {"values": [0, 2]}}))
    assert spec.nominal.pendulum == PendulumParams(cart_mass=0.8) and spec.n_cases == 4
    assert "integer" in _error(_base(parameters={"delay.command_ticks": {"min": 0, "max": 3,
                                                                 "count": 4}}))
    msg = _error(_base(nominal={"model.cart_mas": 1.0, "model.pole_mass": -1.0}))
    assert "nominal.model.cart_mas: unknown key (did you mean 'model.cart_mass'?)" in msg
    assert "nominal.model.pole_mass: -1.0 is invalid: it must be" in msg


def test_yaml_is_read_bounded(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.yaml"
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, "
              f"*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]" for i in range(1, 8)]
    bomb.write_text("\n".join(lines) + "\n")
    with pytest.raises(YamlError, match="alias bomb"):
        load_spec(bomb)
    bad = tmp_path / "list.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(SweepSpecError, match=r"list\.yaml"):
        load_spec(bad)


def test_hardware_profile_and_sensor_parameters() -> None:
    spec = parse_spec(_base(
        nominal={"hardware.profile": "ip02", "velocity.cutoff_hz": 40.0},
        parameters={"encoder.pole_resolution": {"values": [0.0, 0.0015, 0.01]},
                    "model.coulomb_friction": {"min": 0.0, "max": 0.5, "count": 3},
                    "velocity.filter_order": {"values": [1, 2]}}))
    nom = spec.nominal
    assert nom.actuator.kind.value == "dc_motor" and nom.actuator.dac_bits == 12
    assert nom.command_delay == 1 and nom.pendulum.static_friction == 0.15
    assert nom.sensors.velocity_order == 2 and nom.sensors.velocity_cutoff_hz == 40.0
    assert spec.n_cases == 18
    msg = _error(_base(nominal={"hardware.profile": "ip03"}))
    assert "nominal.hardware.profile" in msg and "ip02" in msg
    msg = _error(_base(parameters={"velocity.cutoff_hz": {"values": [50.0, 120.0]}}))
    assert "parameters.velocity.cutoff_hz: reaches 120 Hz, not below the Nyquist" in msg
    msg = _error(_base(parameters={"delay.command_tick": {"values": [0, 1]}}))
    assert "did you mean 'delay.command_ticks'" in msg
