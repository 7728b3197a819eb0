"""Reference gradients of the squared error ``E = sum_n (y_n - yhat_n)^2`` of an ANFIS.

Straightforward implementations of the chain rule, one input at a time: the readable
definitions that the tests check against finite differences, and against which the fused
training kernel (:mod:`.kernel`) is checked. Training itself uses the kernel.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tsla_controllers.anfis.membership import mf_deriv
from tsla_controllers.anfis.model import AnfisModel, Forward, forward
from tsla_msgs_py.types import FloatArray


def premise_gradient(X: FloatArray, y: FloatArray, model: AnfisModel,
                     mf_params: Sequence[FloatArray] | None = None,
                     consequents: FloatArray | None = None,
                     fw: Forward | None = None) -> list[FloatArray]:
    """Gradient of ``E = sum_n (y_n - yhat_n)^2`` w.r.t. every MF parameter.

    With ``S = sum_j w_j``: ``d yhat / d w_j = (f_j - yhat) / S``, and
    ``d w_j / d mu_ik = weight_j prod_{l != i} mu_{l, rule_jl}`` for the rules with
    ``rule_ji == k``; the chain rule gives
    ``dE/dtheta_ik = sum_n -2 e_n sum_{j: rule_ji = k} (f_j - yhat)/S * w_excl_ij * dmu_ik/dtheta``.

    Returns
    -------
    list of ndarray, shape (m_i, P_i) per input (like ``model.mf_params``)
    """
    params = model.mf_params if mf_params is None else mf_params
    cons = model.consequents if consequents is None else consequents
    if fw is None:
        fw = forward(X, model.mf_types, params, model.rules, model.rule_weights, cons)
    n = X.shape[1]
    dEdy = -2.0 * (y - fw.y)
    dEdy = np.where(fw.dead, 0.0, dEdy)
    base = (dEdy / fw.s)[:, None] * (fw.f - fw.y[:, None])  # (N, R)
    rules = model.rules
    grads = []
    for i in range(n):
        excl = np.ones_like(fw.w) if model.rule_weights is None else \
            np.broadcast_to(model.rule_weights, fw.w.shape).copy()
        for l_ in range(n):
            if l_ != i:
                excl = excl * fw.mu[l_][:, rules[:, l_]]
        G = base * excl  # (N, R)
        m = params[i].shape[0]
        onehot = (rules[:, i][:, None] == np.arange(1, m + 1)[None, :]).astype(float)  # (R, m)
        D = G @ onehot  # (N, m) dE/dmu_ik per sample
        dmu = mf_deriv(model.mf_types[i], X[:, i], params[i])  # (N, m, P)
        grads.append(np.einsum("nk,nkp->kp", D, dmu))
    return grads


def consequent_gradient(X: FloatArray, y: FloatArray, fw: Forward, order: int) -> FloatArray:
    """Gradient of ``E`` w.r.t. the consequents ``(R, n + 1)``; zero-order: ``p`` columns 0.

    ``dE/dp_jl = sum_n -2 e_n wbar_nj x_nl``, ``dE/dr_j = sum_n -2 e_n wbar_nj``.
    """
    dEdy = np.where(fw.dead, 0.0, -2.0 * (y - fw.y))
    Xa = np.hstack([X, np.ones((X.shape[0], 1))])
    g: FloatArray = (fw.wbar * dEdy[:, None]).T @ Xa
    if order == 0:
        g[:, :-1] = 0.0
    return g
