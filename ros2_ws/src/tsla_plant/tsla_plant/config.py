"""The plant's whole configuration, from flat ROS-style parameter names (no ROS import).

The plant node, ``tsla model --params FILE`` and the offline experiments all read a
parameter set through :func:`PlantConfig.from_flat`, so a YAML file means the same thing
everywhere. Flat names: ``model.<field of PendulumParams>``,
``actuator.<field of ActuatorParams>``, and the top-level names below.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from enum import Enum, StrEnum
from typing import TypeVar

from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.validation import Problems, nearest
from tsla_plant import hardware
from tsla_plant.actuator import ActuatorParams
from tsla_plant.errors import ParameterError, PlantConfigError
from tsla_plant.params import PendulumParams, as_flag
from tsla_plant.sensors import SensorParams

T = TypeVar("T")


class PlantMode(StrEnum):
    """How the plant's clock runs."""

    REALTIME = "realtime"
    LOCKSTEP = "lockstep"


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant node is configured with.

    Attributes
    ----------
    model, actuator : dataclasses
        Physical and actuator parameters.
    rate_hz : float
        Control rate [Hz], (0, 1000].
    substeps : int
        RK4 steps per tick, >= 1.
    mode : PlantMode
        ``realtime`` or ``lockstep``.
    initial_state : tuple
        ``[x, xdot, theta, thetadot]`` [m, m/s, rad, rad/s], theta from the downward
        vertical (upright = pi).
    track_limit : float
        Trip at |x| beyond this [m]; ``inf`` = no limit.
    track_end : float
        The track's end stops [m]: the cart stops dead at ``|x| = track_end`` (an inelastic
        impact; the pendulum takes the impulse, :func:`tsla_plant.dynamics.end_stop`);
        ``inf`` = no stops. ``initial_state`` must lie within them.
    watchdog_timeout : float
        No fresh command for this long [s] (plant time): the amplifier output goes to
        zero. ``<= 0`` disables the watchdog.
    lockstep_timeout : float
        Lockstep: wall time [s] to wait for the matching command before advancing with
        the held command (each such advance is counted).
    sync_disturbance : bool
        Lockstep: also wait for the ``disturbance`` message stamped with the current
        sample (the disturbance node sends one per sample), for deterministic runs.
    min_subscribers : int
        Start the clock only once ``joint_states`` has this many subscribers and
        ``cmd_force`` a publisher (lockstep: at least 1; realtime: 0 starts at once, as a
        free-running rig; the launcher sets it so a tilted start is not lost while the
        controllers connect).
    start_delay : float
        Wall time [s] to wait after the graph is connected before the first tick, so that
        the other nodes finish discovering each other.
    stop_time : float
        Plant time [s] of the last sample (Simulink's stop time): the plant publishes it and
        then holds, so a recorded run has exactly ``stop_time * rate_hz + 1`` samples.
        ``inf``: run until stopped.
    hold_start : bool
        Do not start the clock while true (settable live): a launcher holds the plant
        until a recorder has subscribed to every topic, then releases it.
    hold_until_command : bool
        Hold ``initial_state`` (re-sending sample 0) until the first command arrives on
        ``cmd_force``, then start the clock: a hand holds the pendulum until the
        controller is on. ``false``: a realtime plant runs free from the start.
    command_limit : float
        Commands and disturbance forces beyond ±this [N] are rejected as implausible
        (counted), never applied.
    hardware : HardwareProfile
        The profile whose defaults the flat parameters started from
        (:mod:`tsla_plant.hardware`).
    sensors : SensorParams
        Encoders, velocity estimation, measurement noise and delay.
    command_delay : int
        Ticks between a command's sample and the tick it is applied over.
    realtime_priority : int
        Realtime: SCHED_FIFO priority of the tick thread, 1-99, as ros2_control's
        controller manager asks for its update thread (0: normal scheduling). Where the
        process may not (no CAP_SYS_NICE or rtprio limit) the plant warns once and ticks
        with normal scheduling.
    """

    model: PendulumParams = field(default_factory=PendulumParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    rate_hz: float = 200.0
    substeps: int = 5
    mode: PlantMode = PlantMode.REALTIME
    initial_state: tuple[float, float, float, float] = (0.0, 0.0, math.pi, 0.0)
    track_limit: float = math.inf
    track_end: float = math.inf
    watchdog_timeout: float = 0.1
    lockstep_timeout: float = 1.0
    sync_disturbance: bool = False
    min_subscribers: int = 0
    start_delay: float = 0.3
    stop_time: float = math.inf
    hold_start: bool = False
    hold_until_command: bool = True
    command_limit: float = 1e6
    hardware: hardware.HardwareProfile = hardware.HardwareProfile.IDEAL
    sensors: SensorParams = field(default_factory=SensorParams)
    command_delay: int = 0
    realtime_priority: int = 50

    def __post_init__(self) -> None:
        if not (isinstance(self.rate_hz, (int, float)) and 0 < self.rate_hz <= 1000):
            raise ParameterError("rate_hz", self.rate_hz, "in (0, 1000] Hz")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ParameterError("substeps", self.substeps, "an integer >= 1")
        if not isinstance(self.mode, PlantMode):
            try:
                object.__setattr__(self, "mode", PlantMode(self.mode))
            except ValueError:
                raise ParameterError("mode", self.mode,
                                     "one of: " + ", ".join(m.value for m in PlantMode)) from None
        state = tuple(float(v) for v in self.initial_state)
        if len(state) != 4 or not all(math.isfinite(v) for v in state):
            raise ParameterError("initial_state", list(self.initial_state),
                                 "4 finite numbers [x, xdot, theta, thetadot]")
        object.__setattr__(self, "initial_state", state)
        if not (self.track_limit > 0):
            raise ParameterError("track_limit", self.track_limit, "> 0 (.inf for no limit)")
        if not (self.track_end > 0):
            raise ParameterError("track_end", self.track_end, "> 0 [m] (.inf for no end stops)")
        if abs(state[0]) > self.track_end:
            raise ParameterError("initial_state", list(state), f"a cart position within the "
                                 f"end stops, |x| <= track_end = {self.track_end:g} m")
        if not math.isfinite(self.watchdog_timeout):
            raise ParameterError("watchdog_timeout", self.watchdog_timeout, "finite (<= 0: off)")
        if not (math.isfinite(self.lockstep_timeout) and self.lockstep_timeout > 0):
            raise ParameterError("lockstep_timeout", self.lockstep_timeout, "a number > 0 [s]")
        if not (isinstance(self.min_subscribers, int) and self.min_subscribers >= 0):
            raise ParameterError("min_subscribers", self.min_subscribers, "an integer >= 0")
        if not (isinstance(self.realtime_priority, int) and 0 <= self.realtime_priority <= 99):
            raise ParameterError("realtime_priority", self.realtime_priority,
                                 "an integer in [0, 99] (0: normal scheduling)")
        if not (math.isfinite(self.start_delay) and self.start_delay >= 0):
            raise ParameterError("start_delay", self.start_delay, "a number >= 0 [s]")
        if not (self.stop_time > 0):
            raise ParameterError("stop_time", self.stop_time, "> 0 [s] (.inf: run until stopped)")
        if not (math.isfinite(self.command_limit) and self.command_limit > 0):
            raise ParameterError("command_limit", self.command_limit, "a finite force > 0 [N]")
        if not (isinstance(self.command_delay, int) and
                0 <= self.command_delay <= hardware.MAX_DELAY_TICKS):
            raise ParameterError(hardware.COMMAND_DELAY, self.command_delay,
                                 f"an integer in [0, {hardware.MAX_DELAY_TICKS}] ticks")
        object.__setattr__(self, "hardware", hardware.HardwareProfile.parse(self.hardware))
        if self.sensors.velocity_order and not (
                self.sensors.velocity_cutoff_hz < 0.5 * self.rate_hz):
            raise ParameterError("velocity.cutoff_hz", self.sensors.velocity_cutoff_hz,
                                 f"below the Nyquist frequency {0.5 * self.rate_hz:g} Hz of "
                                 "the plant rate")

    @property
    def last_tick(self) -> float:
        """Index of the last sample (``inf`` when there is no stop time)."""
        return round(self.stop_time * self.rate_hz) if math.isfinite(self.stop_time) else math.inf

    @property
    def period_ns(self) -> int:
        """Nominal tick length [ns] (for stamps use :meth:`stamp_ns`)."""
        return round(1e9 / self.rate_hz)

    def stamp_ns(self, tick: int) -> int:
        """Stamp of sample ``tick``: round(tick / rate_hz) in integer ns (no drift)."""
        return round(tick * 1_000_000_000 / self.rate_hz)

    @classmethod
    def from_flat(cls, values: Mapping[str, object],
                  source: str = "plant parameters") -> PlantConfig:
        """Build from flat parameter names; unknown names are refused.

        ``hardware.profile`` fills in the defaults of its profile first (explicit values
        win; :func:`tsla_plant.hardware.resolve`). Every name is checked before any is
        refused (the validation kit, :mod:`tsla_msgs_py.validation`): unknown names, each
        top-level value, the model's, the actuator's and the sensors' parameters, then the
        whole set (checks between values: Nyquist, end stops).

        Raises
        ------
        PlantConfigError
            A :class:`ParameterError` naming ``source`` and every problem, ``name: message``.
        """
        p = Problems(PlantConfigError)
        try:
            values = hardware.resolve(values)
        except ParameterError as exc:
            _add(p, exc)
            values = {k: v for k, v in values.items() if k != hardware.PROFILE}
        model: ParamValues = {}
        actuator: ParamValues = {}
        top: ParamValues = {}
        sensor: ParamValues = {}
        top_names = {f.name for f in fields(cls)} - set(_STRUCTURED)
        known = sorted([*top_names, hardware.PROFILE, *hardware.SENSOR_NAMES,
                        hardware.COMMAND_DELAY])
        for key, value in values.items():
            if key.startswith("model."):
                model[key[len("model."):]] = value
            elif key.startswith("actuator."):
                actuator[key[len("actuator."):]] = value
            elif key in hardware.SENSOR_NAMES or key == hardware.COMMAND_DELAY:
                sensor[key] = value
            elif key == hardware.PROFILE:
                top["hardware"] = value
            elif key in top_names:
                top[key] = value
            elif key in ("use_sim_time",):
                continue
            else:
                hint = nearest(key, known)
                p.add(key, "unknown plant parameter"
                      + ("" if hint else f"; known: {', '.join(known)}, model.*, actuator.*"),
                      hint=hint)
        for key in list(top):
            try:
                top[key] = _typed(key, top[key])
                cls(**{key: top[key]})  # its own range (checks between values: below)
            except ParameterError as exc:
                _add(p, exc)
                del top[key]
        sensors = _attempt(p, lambda: hardware.sensor_params(sensor))
        delay = _attempt(p, lambda: hardware.command_delay(sensor))
        pm = _attempt(p, lambda: PendulumParams.from_mapping(model), "model.")
        am = _attempt(p, lambda: ActuatorParams.from_mapping(actuator))
        if not p.items and sensors is not None and delay is not None and pm is not None \
                and am is not None:
            try:
                return cls(model=pm, actuator=am, sensors=sensors, command_delay=delay, **top)
            except ParameterError as exc:
                _add(p, exc)
        p.raise_if_any(source)
        raise AssertionError("unreachable: a problem was recorded")

    def to_flat(self) -> ParamValues:
        """Inverse of :meth:`from_flat` (plain values, mode as its name)."""
        out: ParamValues = {f"model.{k}": v for k, v in self.model.to_dict().items()}
        out.update({f"actuator.{k}": v for k, v in self.actuator.to_dict().items()})
        out[hardware.PROFILE] = self.hardware.value
        sensors = asdict(self.sensors)
        out.update({flat: sensors[name] for flat, name in hardware.SENSOR_NAMES.items()})
        out[hardware.COMMAND_DELAY] = self.command_delay
        for f in fields(self):
            if f.name in ("model", "actuator", "hardware", "sensors", "command_delay"):
                continue
            v = getattr(self, f.name)
            if isinstance(v, Enum):
                v = v.value
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


def _as_float(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, f"a number, not {type(value).__name__}")
    return float(value)


def _as_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
        raise ParameterError(name, value, "an integer")
    return int(value)


_STRUCTURED = ("model", "actuator", "hardware", "sensors", "command_delay")
"""The fields :meth:`PlantConfig.from_flat` builds from several flat names."""
_INTS = ("substeps", "min_subscribers", "realtime_priority")
_FLOATS = ("rate_hz", "track_limit", "track_end", "watchdog_timeout", "lockstep_timeout",
           "start_delay", "stop_time", "command_limit")
_FLAGS = ("sync_disturbance", "hold_start", "hold_until_command")


def _typed(key: str, value: object) -> object:
    """A top-level flat value in its field's type (ParameterError if it has another)."""
    if key in _INTS:
        return _as_int(key, value)
    if key in _FLOATS:
        return _as_float(key, value)
    if key in _FLAGS:
        return as_flag(key, value)
    if key == "initial_state":
        if not isinstance(value, (list, tuple)):
            raise ParameterError(key, value, "4 finite numbers [x, xdot, theta, thetadot]")
        return tuple(_as_float(key, v) for v in value)
    return value


def _attempt(p: Problems, build: Callable[[], T], prefix: str = "") -> T | None:
    """``build()``, or None after recording its ParameterError (its name after ``prefix``)."""
    try:
        return build()
    except ParameterError as exc:
        _add(p, exc, prefix)
        return None


def _add(p: Problems, exc: ParameterError, prefix: str = "") -> None:
    """One problem from a check that raised: ``name: value is invalid: it must be ...``."""
    p.add(prefix + exc.name, f"{exc.value!r} is invalid: it must be {exc.requirement}")
