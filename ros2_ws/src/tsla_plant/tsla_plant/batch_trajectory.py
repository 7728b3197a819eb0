"""Result of a batched run: N sampled trajectories of the same length (no ROS)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.integrate import Trajectory

TWO_PI = 2.0 * math.pi


@dataclass
class BatchTrajectory:
    """N sampled runs of the same length.

    Attributes
    ----------
    t : ndarray (n + 1,)
        Sample times [s].
    states : ndarray (4, n + 1, N)
        ``[x, xdot, theta, thetadot]`` (component, sample, case), theta unwrapped.
    commands : ndarray (n, N)
        Command applied over each tick (after the delay) [N].
    applied : ndarray (n, N)
        Tick-mean force the actuator applied [N].
    disturbances : ndarray (2, n, N)
        ``[force, torque]`` held over each tick.
    tripped_at : ndarray (N,)
        Time of the first sample with ``|x| > track_limit`` [s] (nan: none).
    diverged_at : ndarray (N,)
        Time of the sample at which the integration froze (non-finite, or a velocity past
        ``DIVERGENCE_LIMIT``) [s] (nan: never).
    first_bad : ndarray (N,)
        Sample time of the first non-finite command, replaced by 0 N [s] (nan: none).
    measured : ndarray (4, n + 1, N) or None
        What the law saw (the sensor stage's output), when a sensor stage ran.
    """

    t: FloatArray
    states: FloatArray
    commands: FloatArray
    applied: FloatArray
    disturbances: FloatArray
    tripped_at: FloatArray
    diverged_at: FloatArray
    first_bad: FloatArray
    measured: FloatArray | None = None

    @property
    def n_cases(self) -> int:
        return int(self.states.shape[2])

    def deviation(self) -> FloatArray:
        """Deviation states ``(4, n + 1, N)``: theta replaced by phi in (-pi, pi]."""
        dev = self.states.copy()
        dev[2] = wrap_angle(self.states[2] - math.pi)
        return dev

    def case(self, i: int) -> Trajectory:
        """Case ``i`` as the per-case core's :class:`~tsla_plant.integrate.Trajectory`."""
        tr = self.tripped_at[i]
        return Trajectory(t=self.t.copy(), states=self.states[:, :, i].T.copy(),
                          commands=self.commands[:, i].copy(), applied=self.applied[:, i].copy(),
                          disturbances=self.disturbances[:, :, i].T.copy(),
                          tripped_at=None if math.isnan(tr) else float(tr),
                          measured=(None if self.measured is None
                                    else self.measured[:, :, i].T.copy()))


def wrap_angle(angle: FloatArray) -> FloatArray:
    """:func:`tsla_plant.dynamics.wrap_angle` elementwise: wrap to (-pi, pi]."""
    a = np.fmod(angle + math.pi, TWO_PI)
    a = np.where(a <= 0.0, a + TWO_PI, a)
    out: FloatArray = a - math.pi
    return out
