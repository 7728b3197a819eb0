"""The controller interface shared by every control law and node."""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.types import FloatArray


@runtime_checkable
class Controller(Protocol):
    """A sampled state-feedback law on the deviation state.

    ``state`` is always the deviation ``[x (m), xdot (m/s), phi (rad), phidot (rad/s)]``
    with ``phi = theta - pi`` wrapped to (-pi, pi] (see
    :func:`tsla_plant.dynamics.to_deviation`); the output is the cart force [N].
    """

    name: str

    def reset(self) -> None:
        """Clear every internal state (integrators, filters, memories)."""

    def compute(self, t: float, state: FloatArray) -> float:
        """The force command for the sample at time ``t`` [s]."""

    def track(self, applied_force: float) -> None:
        """Make the next :meth:`compute` continue from ``applied_force`` [N].

        Used while the controller is on hot standby, so that when it becomes active its
        integrators start matched to the force being applied (bumpless transfer). A
        memoryless law has nothing to align and ignores it.
        """


def saturate(value: float, limit: float) -> float:
    """Clip ``value`` to ``[-limit, limit]`` (``limit = inf``: no clipping)."""
    return max(-limit, min(limit, value))


def output_stage(force: float, bound: float = LIMITS.force) -> float:
    """What leaves a controller for the plant [N]: ``force``, or 0 N (amplifier off) when it
    is not finite or beyond ``bound`` (the graph's plausibility bound, which the mux and the
    plant refuse).

    A fallen pendulum drives a law far outside its design range (an ANFIS extrapolates,
    an LQR multiplies a diverging state); its node then answers the sample with 0 N
    instead of a command every node would refuse, so that a lockstep loop still gets an
    answer for every sample. The offline cores apply the same rule
    (``tsla_plant.batch``, the robustness study, ``experiment.offline``).
    """
    return force if math.isfinite(force) and abs(force) <= bound else 0.0
