"""The plant node's parameters, declared once (no ROS import).

The names, types and defaults come from :class:`tsla_plant.config.PlantConfig` (and
through it from :class:`~tsla_plant.params.PendulumParams` and
:class:`~tsla_plant.actuator.ActuatorParams`), so the node, ``tsla model --params`` and
the offline experiments agree; this module adds what ROS users see: description, unit,
allowed range or choices, and whether a parameter is start-up only. A field of
``PlantConfig`` without an entry in :data:`_META` still gets a parameter (typed from its
default, validated by ``PlantConfig`` itself); ``tests/tsla_plant/test_plant_loop.py`` checks
that every field has one. The controllers' ``model.*`` parameters (the LQR's design
model) reuse :data:`MODEL_PARAMS`.
"""

from __future__ import annotations

from typing import TypedDict

from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.paramspec import Param, ParamScalar, ParamSpec, ParamType, ParamValue, Range
from tsla_plant.actuator import ActuatorKind
from tsla_plant.config import PlantConfig, PlantMode
from tsla_plant.hardware import MAX_DELAY_TICKS, PROFILE, HardwareProfile
from tsla_plant.params import PHYSICAL_MAX

POSITIVE = Range(0.0, None, low_open=True)
NON_NEGATIVE = Range(0.0, None)
MODEL_POSITIVE = Range(0.0, PHYSICAL_MAX, low_open=True)
MODEL_NON_NEGATIVE = Range(0.0, PHYSICAL_MAX)
FRACTION = Range(0.0, 1.0, low_open=True)
BOOL, INT, DOUBLE, STRING = ParamType.BOOL, ParamType.INT, ParamType.DOUBLE, ParamType.STRING


class _Extra(TypedDict, total=False):
    """The optional :class:`~tsla_msgs_py.paramspec.Param` fields a plant parameter sets."""

    range: Range
    choices: tuple[str, ...]
    startup_only: bool
    allow_nan: bool
    allow_inf: bool
    lengths: tuple[int, ...]


# name -> (type, description, unit, extra Param fields)
_META: dict[str, tuple[ParamType, str, str, _Extra]] = {
    "model.cart_mass": (DOUBLE, "M, cart mass", "kg", {"range": MODEL_POSITIVE}),
    "model.pole_mass": (DOUBLE, "m, pendulum mass", "kg", {"range": MODEL_POSITIVE}),
    "model.cart_friction": (DOUBLE, "b, viscous friction of the cart on the track", "N s/m",
                            {"range": MODEL_NON_NEGATIVE}),
    "model.pole_length": (DOUBLE, "l, hinge to the pendulum's centre of mass", "m",
                          {"range": MODEL_POSITIVE}),
    "model.pole_inertia": (DOUBLE, "I, pendulum inertia about its centre of mass", "kg m^2",
                           {"range": MODEL_POSITIVE}),
    "model.gravity": (DOUBLE, "g, gravitational acceleration", "m/s^2", {"range": MODEL_POSITIVE}),
    "model.coulomb_friction": (DOUBLE, "F_c, kinetic (Coulomb) friction of the cart, beside "
                               "the viscous b xdot (0: none)", "N", {"range": MODEL_NON_NEGATIVE}),
    "model.static_friction": (DOUBLE, "F_s, breakaway (static) friction of the cart (0: no "
                              "stiction beyond F_c)", "N", {"range": MODEL_NON_NEGATIVE}),
    "actuator.kind": (STRING, "ideal (force = command) or dc_motor (Quanser IP02 "
                      "voltage-to-force with back-EMF and saturation)", "",
                      {"choices": tuple(k.value for k in ActuatorKind)}),
    "actuator.motor_resistance": (DOUBLE, "Rm, armature resistance", "ohm",
                                  {"range": POSITIVE}),
    "actuator.torque_constant": (DOUBLE, "Kt, motor torque constant", "N m/A",
                                 {"range": POSITIVE}),
    "actuator.back_emf_constant": (DOUBLE, "Km, back-EMF constant", "V s/rad",
                                   {"range": POSITIVE}),
    "actuator.gear_ratio": (DOUBLE, "Kg, planetary gearbox ratio", "", {"range": POSITIVE}),
    "actuator.pinion_radius": (DOUBLE, "r_mp, motor pinion radius", "m", {"range": POSITIVE}),
    "actuator.gearbox_efficiency": (DOUBLE, "eta_g, gearbox efficiency", "",
                                    {"range": FRACTION}),
    "actuator.motor_efficiency": (DOUBLE, "eta_m, motor efficiency", "", {"range": FRACTION}),
    "actuator.v_max": (DOUBLE, "amplifier saturation voltage (|V| <= v_max)", "V",
                       {"range": POSITIVE}),
    "actuator.back_emf_compensation": (BOOL, "add the back-EMF term for the measured cart "
                                       "velocity when converting a force command to volts",
                                       "", {}),
    "actuator.dac_bits": (INT, "DAC resolution in front of the amplifier: the voltage is "
                          "rounded to 2 v_max / 2^bits steps (0: exact; dc_motor only)", "bits",
                          {"range": Range(0, 32)}),
    "rate_hz": (DOUBLE, "control rate: one joint_states sample per tick", "Hz",
                {"range": Range(0.0, 1000.0, low_open=True), "startup_only": True}),
    "substeps": (INT, "RK4 steps per tick", "", {"range": Range(1, None),
                                                 "startup_only": True}),
    "mode": (STRING, "realtime: ticks on the wall clock; lockstep: publishes /clock and waits "
             "for the command of each sample (deterministic)", "",
             {"choices": tuple(m.value for m in PlantMode), "startup_only": True}),
    "initial_state": (ParamType.DOUBLE_ARRAY, "[x, xdot, theta, thetadot] at start and after "
                      "~/reset; theta from the downward vertical (upright = pi)",
                      "m, m/s, rad, rad/s", {"lengths": (4,)}),
    "track_limit": (DOUBLE, "the amplifier trips off at |x| beyond this (.inf: no limit)", "m",
                    {"range": POSITIVE, "allow_inf": True}),
    "track_end": (DOUBLE, "the track's end stops: the cart stops dead at |x| = this (an "
                  "inelastic impact, the pendulum takes the impulse; .inf: none)", "m",
                  {"range": POSITIVE, "allow_inf": True}),
    "watchdog_timeout": (DOUBLE, "no fresh command for this long: output zero (<= 0: off; "
                         "lockstep counts plant time)", "s", {}),
    "lockstep_timeout": (DOUBLE, "lockstep: wall time to wait for the command of a sample, "
                         "then advance with the held command (counted)", "s",
                         {"range": POSITIVE}),
    "sync_disturbance": (BOOL, "lockstep: also wait for the disturbance stamped with each "
                         "sample (deterministic disturbances)", "", {}),
    "min_subscribers": (INT, "joint_states subscribers (and a cmd_force publisher) needed "
                        "before the clock starts (lockstep: at least 1; realtime: 0 starts "
                        "at once, > 0 arms the start)", "", {"range": Range(0, None)}),
    "start_delay": (DOUBLE, "wall time to wait once the graph is connected, before the first "
                    "sample", "s", {"range": NON_NEGATIVE}),
    "stop_time": (DOUBLE, "plant time of the last sample; the plant then holds (.inf: never)",
                  "s", {"range": POSITIVE, "allow_inf": True}),
    "hold_start": (BOOL, "do not start the clock while true (a launcher releases it live once "
                   "a recorder listens)", "", {}),
    "hold_until_command": (BOOL, "hold initial_state (re-sending sample 0) until the first "
                           "command arrives on cmd_force, then start the clock, as a hand "
                           "holds the pendulum on the bench (false: run free)", "", {}),
    "command_limit": (DOUBLE, "commands and disturbance forces beyond +-this are rejected as "
                      "implausible (counted, never applied)", "N",
                      {"range": Range(0.0, 1e9, low_open=True)}),
    "realtime_priority": (INT, "realtime: SCHED_FIFO priority of the tick thread, as "
                          "ros2_control asks for its update thread (0: normal scheduling; "
                          "where not permitted the plant warns once and runs normally)", "",
                          {"range": Range(0, 99), "startup_only": True}),
    "hardware.profile": (STRING, "ideal: the exact state on joint_states; ip02: what a driver "
                         "on a Quanser IP02 measures (encoders, filtered velocities, 12-bit "
                         "DAC, dc_motor, 1 tick of command delay, dry friction); sets the "
                         "defaults of the parameters below", "",
                         {"choices": tuple(p.value for p in HardwareProfile),
                          "startup_only": True}),
    "encoder.cart_resolution": (DOUBLE, "cart encoder resolution: joint_states positions are "
                                "whole counts from the start position (0: exact)", "m/count",
                                {"range": Range(0.0, 0.1)}),
    "encoder.pole_resolution": (DOUBLE, "pendulum encoder resolution (0: exact)", "rad/count",
                                {"range": Range(0.0, 0.5)}),
    "velocity.filter_order": (INT, "velocity estimator: 0 = the true velocity; 1 or 2 = "
                              "filtered differentiator of the measured position, Tustin",
                              "", {"range": Range(0, 2)}),
    "velocity.cutoff_hz": (DOUBLE, "cut-off of the filtered differentiator (below Nyquist)",
                           "Hz", {"range": Range(0.0, 500.0, low_open=True)}),
    "velocity.damping": (DOUBLE, "damping ratio of the second-order differentiator", "",
                         {"range": Range(0.0, 10.0, low_open=True)}),
    "sensor_noise.cart_std": (DOUBLE, "Gaussian noise on the cart position before "
                              "quantisation, seeded (0: none)", "m", {"range": Range(0.0, 1.0)}),
    "sensor_noise.pole_std": (DOUBLE, "Gaussian noise on the pendulum angle before "
                              "quantisation, seeded (0: none)", "rad",
                              {"range": Range(0.0, 1.0)}),
    "sensor_noise.seed": (INT, "seed of the measurement noise (sample k's noise is a function of "
                          "(seed, k): lockstep runs repeat)", "", {"range": Range(0, 2**31 - 1)}),
    "delay.measurement_ticks": (INT, "joint_states carries the measurement of this many ticks "
                                "ago", "ticks", {"range": Range(0, MAX_DELAY_TICKS)}),
    "delay.command_ticks": (INT, "a command is applied this many ticks after its sample",
                            "ticks", {"range": Range(0, MAX_DELAY_TICKS)}),
}

_INFERRED = {bool: BOOL, int: INT, float: DOUBLE, str: STRING, list: ParamType.DOUBLE_ARRAY}


def _param(name: str, given: ParamValue | list[ParamScalar]) -> Param:
    default = tuple(given) if isinstance(given, list) else given  # the flat form lists arrays
    if name in _META:
        type_, description, unit, extra = _META[name]
        return Param(name, type_, default, description, unit, **extra)
    return Param(name, _INFERRED[type(given)], default,
                 "see tsla_plant.config.PlantConfig", allow_inf=True, allow_nan=True)


DEFAULTS: ParamValues = PlantConfig().to_flat()
"""Flat name -> default, in PlantConfig's order (model.*, actuator.*, the loop)."""
UNDOCUMENTED: tuple[str, ...] = tuple(n for n in DEFAULTS if n not in _META)
"""PlantConfig fields without ROS metadata here (should be empty: a test checks)."""

_ALL = tuple(_param(n, v) for n, v in DEFAULTS.items())
MODEL_PARAMS: tuple[Param, ...] = tuple(p for p in _ALL if p.name.startswith("model."))
"""The physical parameters (:class:`~tsla_plant.params.PendulumParams`), flat ROS names."""

_SUMMARY = ("the emulated cart-pole: nonlinear dynamics, actuator, sampled sensors, loop "
            "clock")


def plant_spec(profile: str = HardwareProfile.IDEAL.value) -> ParamSpec:
    """The plant's spec whose defaults are those of hardware profile ``profile``.

    Raises
    ------
    ValueError
        An unknown profile (the message lists the known ones).
    """
    defaults = PlantConfig.from_flat({PROFILE: profile}).to_flat()
    return ParamSpec("plant", tuple(_param(n, defaults[n]) for n in DEFAULTS),
                     package="tsla_plant", executable="plant", summary=_SUMMARY)


PLANT_SPEC = plant_spec()
"""The spec with the ``ideal`` profile's defaults (what ``ros2 param describe`` shows for a
plant started without ``hardware.profile``)."""


def spec_for(overrides: ParamValues) -> ParamSpec:
    """The spec for the start-up overrides of a plant node: its profile's defaults."""
    profile = overrides.get(PROFILE, HardwareProfile.IDEAL.value)
    if not isinstance(profile, str):
        raise ValueError(f"{PROFILE}={profile!r} is invalid: give one of "
                         f"{[p.value for p in HardwareProfile]}")
    return plant_spec(profile)

SPECS: tuple[ParamSpec, ...] = (PLANT_SPEC,)
"""Every node spec of this package (the README generator reads it)."""
