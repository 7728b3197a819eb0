"""What leaves a controller: the force, or 0 N when no node would accept it."""

from __future__ import annotations

import math

import pytest

from tsla_controllers.base import output_stage
from tsla_msgs_py.inputs import LIMITS, Reason, read_force


@pytest.mark.parametrize("force", [0.0, -3.5, 1e4, LIMITS.force, -LIMITS.force])
def test_a_plausible_force_passes_unchanged(force: float) -> None:
    assert output_stage(force) == force


@pytest.mark.parametrize("force", [math.nan, math.inf, -math.inf, 1.0000001e6, -2e7, 1e300])
def test_a_force_the_mux_would_refuse_becomes_zero(force: float) -> None:
    assert output_stage(force) == 0.0


def test_the_bound_is_the_one_the_inputs_check() -> None:
    """The mux and the plant refuse (read_force) exactly what the stage replaces."""
    from geometry_msgs.msg import WrenchStamped

    for force in (LIMITS.force, 1.5 * LIMITS.force):
        msg = WrenchStamped()
        msg.wrench.force.x = force
        accepted = not isinstance(read_force(msg), Reason)
        assert accepted == (output_stage(force) == force)
