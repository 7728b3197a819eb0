"""Offline runs of the sampled plant, open or closed loop, on the same code as the node.

The loop at tick k (time ``t_k = k / rate_hz``): the state ``s_k`` is sampled and
measured (:class:`tsla_plant.sensors.SensorChain`: encoders, velocity estimation, noise,
measurement delay; exact by default), the controller computes ``u_k`` from the
measurement, the plant integrates ``[t_k, t_k+1]`` with the command of ``d_c`` ticks ago
(command delay) and the disturbance ``d(t_k)`` held. This is exactly what the ROS graph
does in lockstep mode, so the two agree to rounding.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import ActuatorParams
from tsla_plant.dynamics import State, to_deviation
from tsla_plant.errors import ParameterError
from tsla_plant.params import PendulumParams
from tsla_plant.sensors import SensorChain, SensorParams
from tsla_plant.simulator import PlantSim


class ForceLawController(Protocol):
    """Anything that maps (time [s], deviation state (4,)) to a cart force [N]."""

    def compute(self, t: float, state: FloatArray) -> float: ...


Disturbance = Callable[[float], tuple[float, float]]
"""``(force on the cart [N], torque on the hinge [N m]) = disturbance(t)``."""


@dataclass
class Trajectory:
    """A sampled run.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Sample times [s].
    states : ndarray, shape (N + 1, 4)
        True states ``[x, xdot, theta, thetadot]`` at the sample times.
    commands : ndarray, shape (N,)
        Command held over each tick [N].
    applied : ndarray, shape (N,)
        Force the actuator applied over each tick (tick mean) [N].
    disturbances : ndarray, shape (N, 2)
        ``[force, torque]`` held over each tick.
    tripped_at : float or None
        Time of a track-limit trip, if any [s].
    measured : ndarray, shape (N + 1, 4), or None
        What the controller saw at each sample (the sensors' output); None when the
        sensors are exact (then it equals ``states``).
    end_at : float or None
        End time of the first tick in which the cart met an end stop, if any [s].
    """

    t: FloatArray
    states: FloatArray
    commands: FloatArray
    applied: FloatArray
    disturbances: FloatArray
    tripped_at: float | None = None
    measured: FloatArray | None = None
    end_at: float | None = None

    @property
    def deviation(self) -> FloatArray:
        """States as deviations ``[x, xdot, phi, phidot]``, shape (N + 1, 4)."""
        return np.array([to_deviation(s) for s in self.states])


def integrate(duration: float, params: PendulumParams | None = None,
              initial_state: FloatArray | State | None = None,
              controller: ForceLawController | Callable[[float, FloatArray], float] | None = None,
              disturbance: Disturbance | None = None, actuator: ActuatorParams | None = None,
              rate_hz: float = 200.0, substeps: int = 5, delay_ticks: int = 0,
              track_limit: float = math.inf, stop_on_trip: bool = False,
              sensors: SensorParams | None = None,
              track_end: float = math.inf) -> Trajectory:
    """Run the sampled plant for ``duration`` seconds.

    Parameters
    ----------
    duration : float
        Simulated time [s]; ``round(duration * rate_hz)`` ticks are run.
    params, actuator : dataclasses
        Plant and actuator parameters (defaults: CTMS, ideal actuator).
    initial_state : array_like, shape (4,)
        ``[x, xdot, theta, thetadot]`` (default upright at rest).
    controller : object with ``compute(t, dev_state)`` or callable ``(t, dev_state)``
        Receives the *deviation* state ``[x, xdot, phi, phidot]``; ``None``: zero force.
    disturbance : callable ``t -> (force, torque)``, optional
        Sampled at each tick start and held.
    rate_hz, substeps : float, int
        Control rate [Hz] and RK4 steps per tick.
    delay_ticks : int
        Transport delay of the command, in ticks (the command computed at ``t_k`` is
        applied over ``[t_k+d, t_k+d+1]``; zero force before the first one arrives).
    track_limit : float
        Trip threshold on |x| [m].
    stop_on_trip : bool
        End the run at a trip (the remaining samples are dropped).
    sensors : SensorParams, optional
        What the controller measures (default: the exact state).
    track_end : float
        The track's end stops [m] (``inf``: none): the cart stops dead at ``|x| =
        track_end`` and the pendulum takes the impulse (:class:`PlantSim`); the run goes on
        from there (a trip past ``track_limit`` comes first when ``track_end`` is beyond it).
    """
    if not isinstance(delay_ticks, int) or delay_ticks < 0:
        raise ParameterError("delay_ticks", delay_ticks, "an integer >= 0")
    sim = PlantSim(params, actuator, rate_hz=rate_hz, substeps=substeps,
                   initial_state=initial_state, track_limit=track_limit,
                   track_end=track_end)
    n = round(duration * rate_hz)
    compute: Callable[[float, FloatArray], float] | None
    if controller is None:
        compute = None
    elif hasattr(controller, "compute"):
        compute = controller.compute
    else:
        compute = controller
    t = np.empty(n + 1)
    states = np.empty((n + 1, 4))
    commands = np.empty(n)
    applied = np.empty(n)
    dist = np.zeros((n, 2))
    pipeline: deque[float] = deque([0.0] * delay_ticks)
    tripped_at: float | None = None
    end_at: float | None = None
    chain = None if sensors is None or sensors.exact else SensorChain(sensors, sim.dt,
                                                                        sim.state)
    measured = None if chain is None else np.empty((n + 1, 4))
    t[0] = sim.time
    states[0] = sim.state
    last = n
    for k in range(n):
        tk = sim.time
        seen = sim.state if chain is None else chain.measure(k, sim.state)
        if measured is not None:
            measured[k] = seen
        u = 0.0 if compute is None else float(compute(tk, to_deviation(seen)))
        pipeline.append(u)
        u_applied = pipeline.popleft()
        d = disturbance(tk) if disturbance is not None else (0.0, 0.0)
        res = sim.tick(u_applied, d[0], d[1])
        commands[k] = u_applied
        applied[k] = res.applied_force
        dist[k] = d
        t[k + 1] = sim.time
        states[k + 1] = sim.state
        if res.at_end and end_at is None:
            end_at = sim.time
        if res.tripped and tripped_at is None:
            tripped_at = sim.time
            if stop_on_trip:
                last = k + 1
                break
    if measured is not None and chain is not None:
        measured[last] = chain.measure(last, sim.state)
    return Trajectory(t=t[: last + 1], states=states[: last + 1], commands=commands[:last],
                      applied=applied[:last], disturbances=dist[:last], tripped_at=tripped_at,
                      measured=None if measured is None else measured[: last + 1],
                      end_at=end_at)
