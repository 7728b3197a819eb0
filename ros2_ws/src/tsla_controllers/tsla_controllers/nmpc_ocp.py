r"""The NMPC's optimal-control problem: multiple shooting, RK4, IPOPT (CasADi; no ROS).

Decision variables: the shooting states ``S_0 .. S_N`` (each ``[x, xdot, theta, thetadot]``)
and the inputs ``u_0 .. u_{N-1}`` (the amplifier voltage of ``dc_motor``, the force of
``ideal``), each held over one interval of ``interval`` seconds. Constraints: ``S_0 = s_0``
(the measured state), ``S_{k+1} = RK4(S_k, u_k)``
(:func:`~tsla_controllers.nmpc_model.rk4_function`),
``|u_k| <= u_max`` and ``|x_k| <= x_max`` for ``k >= 1``. Cost, with ``phi = theta - pi``
taken through ``cos`` and ``sin`` so that every upright ``theta = pi + 2 pi j`` is a target
(a swing through the bottom ends at ``theta = 3 pi``):

.. math::

    J = \sum_{k=0}^{N-1} \Delta t\,\big(q_x x_k^2 + q_v \dot x_k^2 + 2 q_\phi (1 - \cos\phi_k)
        + q_\omega \dot\phi_k^2 + r u_k^2\big) + V_f(S_N)

    V_f(s) = e^T P e + 2 P_{\phi\phi} (1 - \cos\phi) - P_{\phi\phi}\sin^2\phi,
    \quad e = [x, \dot x, \sin\phi, \dot\phi]

where ``P`` is the continuous-time Riccati solution of the linear model (with the actuator's
back-EMF damping) for the stage weights (in force units): ``V_f`` equals ``e^T P e`` to
second order at upright and is periodic in ``phi``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers.nmpc_model import input_gain, rk4_function
from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import ActuatorParams
from tsla_plant.linear import linear_model
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:
    import casadi


def terminal_weight(params: PendulumParams, actuator: ActuatorParams,
                    Q: tuple[float, ...], R: float) -> FloatArray:
    """P (4, 4): the CARE solution of the linear model with the input ``u`` of the OCP.

    The linear model's force input ``F = k_V u - c_emf xdot`` adds ``-c_emf`` to the cart's
    damping (``A[1, 1] -= B[1] c_emf``, ``A[3, 1] -= B[3] c_emf``) and scales ``B`` by ``k_V``.
    """
    import scipy.linalg

    lm = linear_model(params)
    A = np.array(lm.A, dtype=float, ndmin=2)
    B = np.array(lm.B, dtype=float, ndmin=2).reshape(4, 1)
    kv, cemf = input_gain(actuator)
    A = A - cemf * B @ np.array([[0.0, 1.0, 0.0, 0.0]])
    B = kv * B
    X = scipy.linalg.solve_continuous_are(A, B, np.diag(Q), np.array([[R]]))
    return np.asarray(X, dtype=float)


@dataclass(frozen=True)
class OcpShape:
    """Sizes and bounds of the NLP (the solver's ``x`` is ``[vec(S) (4 (N+1)), u (N)]``)."""

    horizon: int
    interval: float
    u_max: float
    x_max: float

    @property
    def n_states(self) -> int:
        return 4 * (self.horizon + 1)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """``(lbx, ubx)``: ``|x_k| <= x_max`` for ``k >= 1``, ``|u| <= u_max``."""
        n = self.horizon
        hi_s = np.tile([self.x_max, np.inf, np.inf, np.inf], n + 1)
        hi_s[0] = np.inf  # S_0 is fixed by its equality; a start beyond x_max is refused
        hi = np.r_[hi_s, np.full(n, self.u_max)]
        return -hi, hi

    def split(self, w: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``w`` -> (S (N+1, 4), u (N,))."""
        return w[: self.n_states].reshape(self.horizon + 1, 4), w[self.n_states:]


def build_solver(params: PendulumParams, actuator: ActuatorParams, *, horizon: int,
                 interval: float, substeps: int, Q: tuple[float, ...], R: float,
                 terminal: FloatArray, max_iter: int, tol: float,
                 time_budget: float = 0.0) -> casadi.Function:
    """The IPOPT ``casadi.nlpsol`` of the module's OCP (parameter: the start ``s_0``);
    ``time_budget`` > 0 [s] is IPOPT's wall-time limit per solve."""
    import casadi as ca

    n = horizon
    F = rk4_function(params, actuator, interval, substeps).map(n)
    S = ca.MX.sym("S", 4, n + 1)
    U = ca.MX.sym("U", 1, n)
    s0 = ca.MX.sym("s0", 4)
    phi = S[2, :] - math.pi
    stage = (Q[0] * S[0, :] ** 2 + Q[1] * S[1, :] ** 2 + 2.0 * Q[2] * (1.0 - ca.cos(phi))
             + Q[3] * S[3, :] ** 2)
    J = interval * (ca.sum2(stage[:, :n]) + R * ca.sumsqr(U))
    sN, phiN = S[:, n], S[2, n] - math.pi
    e = ca.vertcat(sN[0], sN[1], ca.sin(phiN), sN[3])
    P = ca.DM(terminal)
    p22 = float(terminal[2, 2])
    J = J + ca.bilin(P, e, e) + 2.0 * p22 * (1.0 - ca.cos(phiN)) - p22 * ca.sin(phiN) ** 2
    g = ca.vertcat(S[:, 0] - s0, ca.vec(F(S[:, :n], U) - S[:, 1:]))
    nlp: dict[str, ca.MX] = {"x": ca.vertcat(ca.vec(S), ca.vec(U)), "p": s0, "f": J, "g": g}
    opts: dict[str, bool | int | float | str] = {
            "expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
            "ipopt.acceptable_tol": 10.0 * float(tol), "ipopt.acceptable_iter": 3,
            "ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-3,
            "ipopt.linear_solver": "mumps"}
    if time_budget > 0:
        opts["ipopt.max_wall_time"] = float(time_budget)
    return ca.nlpsol("nmpc", "ipopt", nlp, opts)
