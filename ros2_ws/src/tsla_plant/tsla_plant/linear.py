"""Linear model about the upright equilibrium (paper Section 2, errata-consistent).

Deviation state ``[x, xdot, phi, phidot]`` with ``phi = theta - pi``, input the cart force
u [N], outputs ``y = [x, phi]``:

.. math::

    \\dot{\\mathbf{x}} = A\\mathbf{x} + Bu, \\qquad
    A = \\begin{pmatrix}0&1&0&0\\\\0&-(I+ml^2)b/p&m^2gl^2/p&0\\\\0&0&0&1\\\\
        0&-mlb/p&mgl(M+m)/p&0\\end{pmatrix},\\quad
    B = \\begin{pmatrix}0\\\\(I+ml^2)/p\\\\0\\\\ml/p\\end{pmatrix}

with ``p = (M+m)(I+ml^2) - (ml)^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.dynamics import derivatives
from tsla_plant.params import PendulumParams


@dataclass(frozen=True)
class LinearModel:
    """State-space model ``(A, B, C, D)``; A (4, 4), B (4, 1), C (2, 4), D (2, 1)."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray

    def controllability(self) -> FloatArray:
        """Controllability matrix ``[B, AB, A^2B, A^3B]``, shape (4, 4) (paper eq. 52)."""
        cols = [self.B]
        for _ in range(self.A.shape[0] - 1):
            cols.append(self.A @ cols[-1])
        return np.hstack(cols)

    def controllability_rank(self) -> int:
        """Rank of the controllability matrix (4: controllable)."""
        return int(np.linalg.matrix_rank(self.controllability()))

    def poles(self) -> FloatArray:
        """Open-loop poles (eigenvalues of A) sorted by real part, descending [1/s]."""
        eig = np.linalg.eigvals(self.A)
        return np.array(sorted(eig, key=lambda z: -z.real))


def linear_model(p: PendulumParams | None = None) -> LinearModel:
    """Analytic linearisation of the nonlinear model about upright (theta = pi)."""
    p = p or PendulumParams()
    M, m, b, l, inertia, g = (p.cart_mass, p.pole_mass, p.cart_friction, p.pole_length,
                              p.pole_inertia, p.gravity)
    q = p.denominator
    j = inertia + m * l**2
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, -j * b / q, m**2 * g * l**2 / q, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, -m * l * b / q, m * g * l * (M + m) / q, 0.0]])
    B = np.array([[0.0], [j / q], [0.0], [m * l / q]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    D = np.zeros((2, 1))
    return LinearModel(A=A, B=B, C=C, D=D)


def linearise_numeric(p: PendulumParams | None = None, eps: float = 1e-6) -> LinearModel:
    """Numeric Jacobians of the nonlinear model at upright, by central differences.

    Parameters
    ----------
    p : PendulumParams
        Physical parameters.
    eps : float
        Perturbation of each state and of the input.
    """
    p = p or PendulumParams()
    x0 = np.array([0.0, 0.0, math.pi, 0.0])
    A = np.zeros((4, 4))
    for i in range(4):
        d = np.zeros(4)
        d[i] = eps
        A[:, i] = (derivatives(p, x0 + d, 0.0) - derivatives(p, x0 - d, 0.0)) / (2 * eps)
    B = ((derivatives(p, x0, eps) - derivatives(p, x0, -eps)) / (2 * eps)).reshape(4, 1)
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return LinearModel(A=A, B=B, C=C, D=np.zeros((2, 1)))


@dataclass(frozen=True)
class TransferFunction:
    """A SISO transfer function, coefficients in descending powers of s."""

    num: FloatArray
    den: FloatArray

    def normalised(self) -> TransferFunction:
        """Divide numerator and denominator by the leading denominator coefficient."""
        lead = self.den[0]
        return TransferFunction(num=self.num / lead, den=self.den / lead)


def transfer_functions(p: PendulumParams | None = None) -> dict[str, TransferFunction]:
    """X(s)/U(s) and Phi(s)/U(s) of the linear model, in the paper's unnormalised form.

    With ``q = (M+m)(I+ml^2) - (ml)^2`` (the paper's alpha, errata-corrected):

    .. math::

        \\frac{X}{U} = \\frac{(I+ml^2)s^2 - mgl}{q s^4 + b(I+ml^2)s^3 - (M+m)mgl s^2
                     - bmgl s}, \\qquad
        \\frac{\\Phi}{U} = \\frac{ml\\,s}{q s^3 + b(I+ml^2)s^2 - (M+m)mgl s - bmgl}

    Returns
    -------
    dict
        ``{"x": TransferFunction, "theta": TransferFunction}``.
    """
    p = p or PendulumParams()
    M, m, b, l, inertia, g = (p.cart_mass, p.pole_mass, p.cart_friction, p.pole_length,
                              p.pole_inertia, p.gravity)
    q = p.denominator
    j = inertia + m * l**2
    den3 = np.array([q, b * j, -(M + m) * m * g * l, -b * m * g * l])
    return {
        "x": TransferFunction(num=np.array([j, 0.0, -m * g * l]), den=np.append(den3, 0.0)),
        "theta": TransferFunction(num=np.array([m * l, 0.0]), den=den3),
    }
