"""The sampled plant: nonlinear dynamics + actuator + zero-order hold, one tick at a time.

The ROS plant node and the offline :func:`tsla_plant.integrate.integrate` both drive this
class, so the graph and the offline core share one code path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import Actuator, ActuatorParams
from tsla_plant.dynamics import State, end_stop, step_rk4
from tsla_plant.errors import ParameterError
from tsla_plant.friction import step_with_dry_friction
from tsla_plant.params import PendulumParams


@dataclass
class TickResult:
    """What one tick did.

    Attributes
    ----------
    applied_force : float
        Force the actuator applied on the cart, averaged over the tick [N].
    voltage : float
        Amplifier voltage held over the tick [V] (the force itself for ``ideal``).
    tripped : bool
        The track limit has been crossed (the amplifier is disabled until reset).
    diverged : bool
        The state left the representable range (non-finite, or |xdot|, |thetadot| beyond
        ``DIVERGENCE_LIMIT``): the simulation is frozen at the last finite state until
        reset, as a fallen pendulum resting on its stop would be.
    at_end : bool
        The cart met an end stop in this tick (it was put back on ``±track_end`` after at
        least one sub-step; :func:`tsla_plant.dynamics.end_stop`).
    """

    applied_force: float
    voltage: float
    tripped: bool
    diverged: bool = False
    at_end: bool = False


DIVERGENCE_LIMIT = 1e6
"""|velocity| [m/s or rad/s] past which the emulation stops integrating (diverged)."""


class PlantSim:
    """Nonlinear cart-pole integrated with RK4 sub-steps between control ticks.

    Parameters
    ----------
    params : PendulumParams
        Physical parameters.
    actuator : ActuatorParams, optional
        Actuator model (default ``ideal``).
    rate_hz : float
        Control rate [Hz]; one tick lasts ``1 / rate_hz``.
    substeps : int
        RK4 steps per tick.
    initial_state : array_like, shape (4,)
        ``[x, xdot, theta, thetadot]``; default upright at rest ``[0, 0, pi, 0]``.
    track_limit : float
        |x| beyond this [m] trips the amplifier off (``inf``: no limit).
    track_end : float
        The track's end stops [m] (``inf``: none): after each RK4 sub-step a cart past
        ``|x| = track_end`` is put back on the stop, stopped dead if it was moving outward,
        and the pendulum takes the impulse (:func:`tsla_plant.dynamics.end_stop`). Pushed
        against a stop, the cart stays on it. A start beyond a stop is put on it in the
        first sub-step.
    """

    def __init__(self, params: PendulumParams | None = None,
                 actuator: ActuatorParams | None = None, rate_hz: float = 200.0,
                 substeps: int = 5, initial_state: FloatArray | State | None = None,
                 track_limit: float = math.inf, track_end: float = math.inf) -> None:
        if not (math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
            raise ParameterError("rate_hz", rate_hz, "in (0, 1000] Hz")
        if int(substeps) != substeps or substeps < 1:
            raise ParameterError("substeps", substeps, "an integer >= 1")
        if not (track_limit > 0):
            raise ParameterError("track_limit", track_limit, "> 0 (inf for no limit)")
        if not (track_end > 0):
            raise ParameterError("track_end", track_end, "> 0 [m] (inf for no end stops)")
        self.params = params or PendulumParams()
        self.actuator = Actuator(actuator)
        self.rate_hz = float(rate_hz)
        self.substeps = int(substeps)
        self.track_limit = float(track_limit)
        self.track_end = float(track_end)
        init = (0.0, 0.0, math.pi, 0.0) if initial_state is None else initial_state
        self.initial_state: State = as_state(init)
        self.state: State = self.initial_state
        self.tick_count = 0
        self.tripped = False
        self.diverged = False
        self.stuck = False

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz

    @property
    def time(self) -> float:
        """Plant time [s] = tick count x period (exact multiples, no accumulated sum)."""
        return self.tick_count / self.rate_hz

    def reset(self, state: FloatArray | State | None = None) -> None:
        """Return to ``initial_state`` (or ``state``) at time 0 and clear a trip."""
        self.state = self.initial_state if state is None else as_state(state)
        self.tick_count = 0
        self.tripped = False
        self.diverged = False
        self.stuck = False

    def tick(self, command: float, disturbance_force: float = 0.0,
             disturbance_torque: float = 0.0) -> TickResult:
        """Advance one control period with the inputs held (zero-order hold).

        Parameters
        ----------
        command : float
            Commanded cart force [N]; must be finite.
        disturbance_force : float
            Extra force on the cart [N], held over the tick.
        disturbance_torque : float
            Torque on the pole hinge [N m], held over the tick.
        """
        for name, value in (("command", command), ("disturbance_force", disturbance_force),
                            ("disturbance_torque", disturbance_torque)):
            if not math.isfinite(value):
                raise ParameterError(name, value, "finite (NaN/Inf never reach the physics)")
        voltage = 0.0 if self.tripped else self.actuator.voltage(command, self.state[1])
        force_of_v = self.actuator.force
        tripped = self.tripped

        def law(xdot: float) -> float:
            motor = 0.0 if tripped else force_of_v(voltage, xdot)
            return motor + disturbance_force

        h = self.dt / self.substeps
        state = self.state
        total = 0.0
        p = self.params
        end = self.track_end
        at_end = False
        if not self.diverged:
            try:
                if p.has_dry_friction:
                    stuck = self.stuck
                    for _ in range(self.substeps):
                        state, mean, stuck = step_with_dry_friction(
                            p, state, h, law, disturbance_torque, stuck)
                        if abs(state[0]) > end:
                            state, at_end = end_stop(p, state, end)
                        total += mean
                    self.stuck = stuck
                else:
                    for _ in range(self.substeps):
                        state, mean = step_rk4(p, state, h, law, disturbance_torque)
                        if abs(state[0]) > end:
                            state, at_end = end_stop(p, state, end)
                        total += mean
            except (ValueError, OverflowError):
                state = (math.nan,) * 4
            if not (all(math.isfinite(v) for v in state)
                    and abs(state[1]) < DIVERGENCE_LIMIT and abs(state[3]) < DIVERGENCE_LIMIT):
                self.diverged = True
                state, total = self.state, 0.0
        self.state = state
        self.tick_count += 1
        if abs(state[0]) > self.track_limit:
            self.tripped = True
        applied = total / self.substeps - disturbance_force
        return TickResult(applied_force=applied, voltage=voltage, tripped=self.tripped,
                          diverged=self.diverged, at_end=at_end and not self.diverged)


def as_state(values: FloatArray | State | list[float]) -> State:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (4,) or not np.all(np.isfinite(arr)):
        raise ParameterError("initial_state", list(np.asarray(values).tolist()),
                             "4 finite numbers [x, xdot, theta, thetadot]")
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]))
