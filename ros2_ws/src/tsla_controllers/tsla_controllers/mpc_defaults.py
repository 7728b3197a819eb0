"""Default design values of the predictive laws, shared by each law's configuration
(:class:`.mpc.MpcConfig`, :class:`.nmpc.NmpcConfig`) and its node's parameter spec
(:mod:`.mpc_spec`, :mod:`.nmpc_spec`). The specs load with the registry and must not import
the laws (OSQP, CasADi), so the values live here, below both. No imports.
"""

from __future__ import annotations

MPC_HORIZON = 100
"""Ticks of the MPC's prediction (0.5 s at 200 Hz)."""
NMPC_Q = (20.0, 0.5, 50.0, 0.5)
"""NMPC stage weights on ``[x^2, xdot^2, 2 (1 - cos phi), phidot^2]``."""
NMPC_R = 0.05
"""NMPC stage weight on ``u^2`` (V^2 for ``dc_motor``)."""
