"""The study's plants (:class:`Case`, :func:`default_cases`) and its knock (:class:`ImpulseSpec`).

Modelling choices (also in :data:`.table.STUDY_NOTES`, printed with every table):

* **Pendulum inertia.** The nominal inertia is exactly that of a uniform rod of length
  ``2 l`` about its centre: ``I = m (2l)^2 / 12 = m l^2 / 3`` (0.2 * 0.3^2 / 3 = 0.006).
  The pendulum stays a uniform rod in every case, so a mass factor ``k_m`` and a length
  factor ``k_l`` scale the inertia by ``k_m k_l^2`` (``I = m l^2 / 3`` is kept).
  The choice matters: the nominal LQR's linear loop loses stability near ``k_l = 1.38``
  with a rod's inertia, but stays stable beyond ``k_l = 1.6`` if ``I`` is kept at 0.006
  (``default_cases(rod_inertia=False)`` gives that variant).
* **Friction** scales the cart's viscous coefficient ``b`` only (no hinge friction).
* **Actuator.** ``dc_motor`` is the Quanser IP02 model of :mod:`tsla_plant.actuator` with
  its default constants and back-EMF compensation on; only ``v_max`` changes (10 V, the
  IP02's amplifier, and a harsher 5 V).
* **Delay.** ``delay_ticks`` of :func:`~tsla_plant.integrate.integrate`: the command
  computed at ``t_k`` is applied over ``[t_{k+d}, t_{k+d+1}]`` (5 ms per tick at 200 Hz);
  on the graph it is the plant's ``delay.command_ticks``.
* **Sensors** (:class:`tsla_plant.sensors.SensorParams`, what the controller measures; the
  metrics use the true state). A chain of cases, each adding one thing to the one before:
  the IP02 encoders alone (positions quantised to 2.275e-5 m and 2 pi / 4096 rad per
  count, exact velocities), plus Gaussian position noise of one count (std, seeded), plus
  velocities from the second-order filtered differentiator at 50 Hz (the ``ip02``
  profile's), 20 Hz and 10 Hz, plus one tick of command delay.
* **Hardware.** ``ip02``: the whole :mod:`tsla_plant.hardware` profile (encoders, 50 Hz
  velocity filter, the DC motor at ±10 V behind a 12-bit DAC, one tick of command delay,
  dry friction of the cart).

Every case is expressible as plant-node parameters (:meth:`Case.plant_params`), so any of
them can be re-run on the ROS graph.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from tsla_msgs_py.formats import JsonObject
from tsla_plant import hardware
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.config import PlantConfig
from tsla_plant.disturbance import DisturbanceSchedule, Impulse, Target
from tsla_plant.errors import ParameterError
from tsla_plant.params import PendulumParams
from tsla_plant.sensors import SensorParams
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import StudyError

DEFAULT_TRACK_LIMIT = 1.0
"""Hardware-like track limit |x| [m] (the cart trips beyond it)."""
DEFAULT_DURATION = 10.0
"""Length of one run [s]."""
DEFAULT_RATE_HZ = 200.0
DEFAULT_SUBSTEPS = 5
DIVERGE_DEG = 90.0
"""|phi| beyond this is "diverged" (compute_metrics' default)."""
RUNAWAY_LIMIT_M = 1000.0
"""A run is stopped when |x| passes this [m] (an unbounded state: diverged)."""
CASE_KINDS = ("nominal", "model", "actuator", "delay", "combined", "sensors", "hardware")
LOOP_KINDS = ("delay", "sensors", "hardware")
"""Kinds that change the loop (what is measured, when the command acts), not the plant."""
IP02_CART_COUNT = 2.275e-5
"""IP02 cart encoder resolution [m/count] (:data:`tsla_plant.hardware.PROFILES`)."""
IP02_POLE_COUNT = 2.0 * math.pi / 4096.0
"""IP02 pendulum encoder resolution [rad/count]."""


@dataclass(frozen=True)
class Case:
    """One perturbed plant.

    Attributes
    ----------
    name : str
        Short identifier (table row, progress, JSON).
    description : str
        What is changed, in words.
    pendulum : PendulumParams
        The plant's physical parameters in this case.
    actuator : ActuatorParams
        The plant's actuator in this case.
    delay_ticks : int
        Command transport delay [ticks] (the plant's ``delay.command_ticks``).
    kind : str
        One of :data:`CASE_KINDS`.
    sensors : SensorParams
        What the controller measures (default: the exact state).
    """

    name: str
    description: str
    pendulum: PendulumParams = field(default_factory=PendulumParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    delay_ticks: int = 0
    kind: str = "model"
    sensors: SensorParams = field(default_factory=SensorParams)

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise StudyError(f"case name={self.name!r} is invalid: use a non-empty string")
        if not (isinstance(self.delay_ticks, int) and self.delay_ticks >= 0):
            raise StudyError(f"case {self.name!r}: delay_ticks={self.delay_ticks!r} is "
                             "invalid: use an integer >= 0")
        if self.kind not in CASE_KINDS:
            raise StudyError(f"case {self.name!r}: kind={self.kind!r} is invalid: use one "
                             f"of {list(CASE_KINDS)}")

    def plant_params(self, *, track_limit: float | None = None, rate_hz: float | None = None,
                     substeps: int | None = None) -> dict[str, float | int | str | bool]:
        """Flat plant-node parameters (``model.*``, ``actuator.*``, the sensors' names and
        ``delay.command_ticks``) for this case.

        Every field is given explicitly, so the node does not rely on its own defaults (or
        on a hardware profile). ``track_limit``, ``rate_hz`` and ``substeps`` are added
        when given. :meth:`tsla_plant.config.PlantConfig.from_flat` turns the dict back
        into the same ``PendulumParams``, ``ActuatorParams``, ``SensorParams`` and delay.
        """
        out: dict[str, float | int | str | bool] = {
            f"model.{k}": float(v) for k, v in self.pendulum.to_dict().items()}
        out.update({f"actuator.{k}": v for k, v in self.actuator.to_dict().items()})
        out.update({flat: getattr(self.sensors, name)
                    for flat, name in hardware.SENSOR_NAMES.items()})
        out[hardware.COMMAND_DELAY] = int(self.delay_ticks)
        if track_limit is not None:
            out["track_limit"] = float(track_limit)
        if rate_hz is not None:
            out["rate_hz"] = float(rate_hz)
        if substeps is not None:
            out["substeps"] = int(substeps)
        return out

    def to_dict(self) -> JsonObject:
        return {"name": self.name, "description": self.description, "kind": self.kind,
                "delay_ticks": self.delay_ticks,
                "pendulum": dict(self.pendulum.to_dict()),
                "actuator": dict(self.actuator.to_dict()),
                "sensors": dict(dataclasses.asdict(self.sensors))}

    @classmethod
    def read(cls, f: Fields) -> Case:
        pend, act = f.obj("pendulum"), f.obj("actuator")
        sens = f.raw("sensors", {})  # absent in files written before the sensor cases
        f.bool_("graph_ok", True)  # written by earlier versions (delay cases were offline)
        try:
            if not isinstance(sens, dict):
                raise StudyError(f"sensors: expected a mapping, got {sens!r}")
            out = cls(name=f.str_("name"), description=f.str_("description"),
                      pendulum=PendulumParams.from_mapping(pend.data),
                      actuator=ActuatorParams.from_mapping(act.data),
                      delay_ticks=f.int_("delay_ticks"), kind=f.str_("kind"),
                      sensors=SensorParams(**sens))
        except (StudyError, ParameterError, TypeError) as exc:
            raise f.error("", str(exc)) from None
        f.done()
        return out


def scaled_pendulum(mass: float = 1.0, length: float = 1.0, friction: float = 1.0,
                    base: PendulumParams | None = None, rod_inertia: bool = True
                    ) -> PendulumParams:
    """``base`` with the pole mass, pole length and cart friction scaled.

    With ``rod_inertia`` (the study's choice) the pendulum is a uniform rod, so its
    inertia scales as ``mass * length**2`` (``I = m l^2 / 3`` holds for the CTMS values
    and is kept); without it, ``I`` stays at the base value.
    """
    for name, value in (("mass", mass), ("length", length), ("friction", friction)):
        if not (math.isfinite(value) and value > 0):
            raise StudyError(f"{name} factor={value!r} is invalid: use a number > 0")
    b = base or PendulumParams()
    inertia = b.pole_inertia * (mass * length**2 if rod_inertia else 1.0)
    return b.replace(pole_mass=b.pole_mass * mass, pole_length=b.pole_length * length,
                     pole_inertia=inertia, cart_friction=b.cart_friction * friction)


def dc_motor(v_max: float) -> ActuatorParams:
    """The IP02 DC-motor actuator with an amplifier limit of ``±v_max`` volts."""
    return ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=float(v_max))


def default_cases(base: PendulumParams | None = None, rod_inertia: bool = True
                  ) -> tuple[Case, ...]:
    """The study's case grid (see the module docstring for every modelling choice).

    ``rod_inertia=False`` keeps the pendulum inertia at its nominal value in the mass and
    length cases (a sensitivity check of the modelling choice).
    """
    p = base or PendulumParams()

    def pend(mass: float = 1.0, length: float = 1.0, friction: float = 1.0) -> PendulumParams:
        return scaled_pendulum(mass, length, friction, base=p, rod_inertia=rod_inertia)

    def inertia(k: float) -> str:
        return f"I x{k:g}, uniform rod" if rod_inertia else "I kept"

    return (
        Case("nominal", "nominal plant (CTMS, errata), ideal actuator", p, kind="nominal"),
        Case("mass_x0.5", f"pole mass x0.5 ({inertia(0.5)})", pend(mass=0.5)),
        Case("mass_x1.5", f"pole mass x1.5 ({inertia(1.5)})", pend(mass=1.5)),
        Case("length_x0.5", f"pole length x0.5 ({inertia(0.25)})", pend(length=0.5)),
        Case("length_x1.5", f"pole length x1.5 ({inertia(2.25)})", pend(length=1.5)),
        Case("friction_x5", "cart friction b x5 (0.5 N s/m)", pend(friction=5.0)),
        Case("motor_10V", "IP02 DC motor, amplifier limit ±10 V", p, dc_motor(10.0),
             kind="actuator"),
        Case("motor_5V", "IP02 DC motor, amplifier limit ±5 V", p, dc_motor(5.0),
             kind="actuator"),
        Case("delay_1", "command delay 1 tick (5 ms)", p, delay_ticks=1, kind="delay"),
        Case("delay_2", "command delay 2 ticks (10 ms)", p, delay_ticks=2, kind="delay"),
        Case("heavy_long_10V", f"mass x1.5, length x1.5 ({inertia(3.375)}), DC motor ±10 V",
             pend(mass=1.5, length=1.5), dc_motor(10.0), kind="combined"),
        Case("heavy_5V_delay_2", f"mass x1.5 ({inertia(1.5)}), DC motor ±5 V, delay 2 ticks",
             pend(mass=1.5), dc_motor(5.0), delay_ticks=2, kind="combined"),
        *sensor_cases(p),
        ip02_case(p),
    )


def sensor_cases(base: PendulumParams | None = None) -> tuple[Case, ...]:
    """The sensor chain (module docstring): each case adds one thing to the one before."""
    p = base or PendulumParams()
    enc = SensorParams(cart_resolution=IP02_CART_COUNT, pole_resolution=IP02_POLE_COUNT)
    noisy = dataclasses.replace(enc, cart_noise_std=IP02_CART_COUNT,
                                pole_noise_std=IP02_POLE_COUNT, noise_seed=1)

    def vel(hz: float) -> SensorParams:
        return dataclasses.replace(noisy, velocity_order=2, velocity_cutoff_hz=hz,
                                   velocity_damping=0.9)

    return (
        Case("encoders", "IP02 encoders: x in counts of 2.275e-5 m, theta in counts of "
             "2 pi/4096 rad; exact velocities", p, sensors=enc, kind="sensors"),
        Case("encoders_noise", "encoders + Gaussian position noise of 1 count (std)", p,
             sensors=noisy, kind="sensors"),
        Case("velocity_50Hz", "encoders + noise + velocities from a 2nd-order filtered "
             "differentiator at 50 Hz (zeta 0.9, the ip02 profile's)", p, sensors=vel(50.0),
             kind="sensors"),
        Case("velocity_20Hz", "as velocity_50Hz with the cut-off at 20 Hz", p,
             sensors=vel(20.0), kind="sensors"),
        Case("velocity_10Hz", "as velocity_50Hz with the cut-off at 10 Hz", p,
             sensors=vel(10.0), kind="sensors"),
        Case("sensors_delay_1", "velocity_50Hz + 1 tick (5 ms) of command delay", p,
             sensors=vel(50.0), delay_ticks=1, kind="sensors"),
    )


def ip02_case(base: PendulumParams | None = None) -> Case:
    """The whole ``ip02`` hardware profile (:mod:`tsla_plant.hardware`) on ``base``."""
    cfg = PlantConfig.from_flat({hardware.PROFILE: hardware.HardwareProfile.IP02.value})
    p = base or PendulumParams()
    pend = p.replace(coulomb_friction=cfg.model.coulomb_friction,
                     static_friction=cfg.model.static_friction)
    return Case("ip02", "the whole ip02 profile: encoders, 50 Hz velocity filter, DC motor "
                f"±{cfg.actuator.v_max:g} V behind a {cfg.actuator.dac_bits}-bit DAC, "
                f"{cfg.command_delay} tick of command delay, dry friction (Coulomb "
                f"{cfg.model.coulomb_friction:g} N, static {cfg.model.static_friction:g} N)",
                pend, cfg.actuator, delay_ticks=cfg.command_delay, kind="hardware",
                sensors=cfg.sensors)


DEFAULT_CASES: tuple[Case, ...] = default_cases()
"""The default grid: nominal, 4 pendulum changes, friction, 2 actuators, 2 delays, 2
combined, 6 sensor cases and the whole ip02 profile (19 cases)."""


@dataclass(frozen=True)
class ImpulseSpec:
    """The impulse test: a rectangular pulse (two cascaded steps) on the cart or the pole.

    Attributes
    ----------
    target : str
        ``"pole"`` (hinge torque, N m; default, a knock on the pendulum) or ``"cart"`` (N).
    magnitude : float
        Pulse height (N m or N).
    width : float
        Pulse width [s].
    time : float
        Onset [s]; the metrics window starts here.
    """

    target: str = "pole"
    magnitude: float = 0.3
    width: float = 0.1
    time: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", Target.parse(self.target).value)
        self.impulse()  # validates

    @property
    def unit(self) -> str:
        """``"N m"`` on the pole, ``"N"`` on the cart."""
        return "N m" if self.target == "pole" else "N"

    def impulse(self) -> Impulse:
        return Impulse(amplitude=float(self.magnitude), width=float(self.width),
                       target=self.target, time=float(self.time))

    def schedule(self) -> DisturbanceSchedule:
        return DisturbanceSchedule([self.impulse()])

    def node_params(self) -> dict[str, float | str | list[float]]:
        """The disturbance node's parameters for this knock."""
        return {"impulse.target": self.target, "impulse.magnitude": float(self.magnitude),
                "impulse.width": float(self.width), "impulse.times": [float(self.time)]}

    def to_dict(self) -> JsonObject:
        return {"target": self.target, "magnitude": float(self.magnitude),
                "width": float(self.width), "time": float(self.time)}

    @classmethod
    def read(cls, f: Fields) -> ImpulseSpec:
        out = cls(target=f.str_("target"), magnitude=f.float_("magnitude"),
                  width=f.float_("width"), time=f.float_("time"))
        f.done()
        return out


DEFAULT_IMPULSE = ImpulseSpec()
"""A knock on the pole: 0.3 N m for 0.1 s (0.03 N m s) at t = 1 s."""
