"""The numpy training loop: hybrid and back-propagation learning on parameter arrays.

:func:`run` is the loop :func:`.training.train_anfis` runs where the compiled loop
(:mod:`.compiled`) does not apply (and with ``kernel="numpy"``), and the reference that
loop is tested against. The epoch's steps are :mod:`.training`'s docstring; the
step-size rule is :func:`update_step_size`.

Speed: the loop runs on parameter arrays with the fused kernel of :mod:`.kernel`
(training and checking rows in one pass; :mod:`.gradients` and :func:`.model.forward`
are the readable references it is tested against) and the Kronecker-structured normal
equations of :class:`.lsq.ConsequentSolver`; it keeps the consequents in the solver's
centred form (``f_j = p_j . (x - xm) + r'_j``, converted back at the end) and evaluates
``yhat = sum_l zc_l (sum_j wbar_j cons_jl)`` with ``zc = [x - xm, 1]`` by one matrix
product; parameters are copied only when an error improves; the models are built once
at the end, and BLAS is pinned to one thread during training (:mod:`.threads`;
``blas_threads=None`` opts out).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tsla_controllers.anfis.kernel import Kernel
from tsla_controllers.anfis.lsq import ConsequentSolver
from tsla_controllers.anfis.model import AnfisModel
from tsla_msgs_py.types import FloatArray

EpochCallback = Callable[[int, float, float, float], None]
"""``callback(epoch, train_rmse, check_rmse, step_size)``; ``check_rmse`` is NaN without
checking data; ``epoch`` counts from 1."""


# --------------------------------------------------------------------------- step-size rule
def update_step_size(errors: Sequence[float], step: float, last_decrease: int,
                     last_increase: int, *, decrease_rate: float = 0.9,
                     increase_rate: float = 1.1, shared: bool = True
                     ) -> tuple[float, int, int, str]:
    """Step-size rule of MATLAB ``anfis`` after epoch ``i = len(errors) - 1`` (0-based).

    - decrease (``step * decrease_rate``) if the last five errors alternate
      up, down, up, down (``e[i-4] < e[i-3] > e[i-2] < e[i-1] > e[i]``: two consecutive
      up/down alternations), checked first;
    - otherwise increase (``step * increase_rate``) after four consecutive decreases
      (``e[i-4] > e[i-3] > e[i-2] > e[i-1] > e[i]``);
    - no change within four epochs of the last change (``i - last < 4``; ``last`` starts at
      0, so the first change can happen after the fifth epoch). With ``shared=True`` (the
      project's rule) one "last change" epoch is used for both directions; with
      ``shared=False`` MATLAB's separate counters for decreases and increases are used.
    - a rate of exactly 1 disables that direction.

    Parameters
    ----------
    errors : sequence of float
        Training errors of epochs ``0 .. i``.
    step : float
        Current step size.
    last_decrease, last_increase : int
        0-based epochs of the last decrease and increase (0 initially).

    Returns
    -------
    (step, last_decrease, last_increase, change)
        ``change`` is ``"decrease"``, ``"increase"`` or ``""``.
    """
    i = len(errors) - 1
    e = errors
    if i >= 4 and i - last_decrease >= 4 and decrease_rate != 1.0:
        if e[i] < e[i - 1] and e[i - 1] > e[i - 2] and e[i - 2] < e[i - 3] and e[i - 3] > e[i - 4]:
            return step * decrease_rate, i, (i if shared else last_increase), "decrease"
    if i >= 4 and i - last_increase >= 4 and increase_rate != 1.0:
        if e[i] < e[i - 1] and e[i - 1] < e[i - 2] and e[i - 2] < e[i - 3] and e[i - 3] < e[i - 4]:
            return step * increase_rate, (i if shared else last_decrease), i, "increase"
    return step, last_decrease, last_increase, ""


# --------------------------------------------------------------------------- training


# --------------------------------------------------------------------------- the loop
def fix_params(types: Sequence[str], params: list[FloatArray]) -> None:
    """Keep MF parameters valid after a gradient step (in place)."""
    tiny = 1e-12
    for t, p in zip(types, params):
        if t in ("gbellmf", "gaussmf"):
            w = p[:, 0]
            small = np.abs(w) < tiny
            if small.any():
                w[small] = np.where(w[small] < 0, -tiny, tiny)
        elif t == "trimf":
            p.sort(axis=1)


@dataclass
class Best:
    """The parameters at a minimum error: its epoch (1-based, 0: none), the MF parameters
    per input and the consequents ``[p_j, r_j]`` (both loops fill it)."""

    error: float = math.inf
    epoch: int = 0
    params: list[FloatArray] = field(default_factory=list)
    consequents: FloatArray | None = None


@dataclass
class LoopResult:
    """What a training loop returns (:func:`run`, :func:`.compiled.train`)."""

    train_rmse: list[float]
    check_rmse: list[float]
    steps: list[float]
    best_train: Best
    best_check: Best
    stop_reason: str
    refinements: int = 0
    fallback_epoch: int = 0
    """:func:`.compiled.train` only: nonzero, the epoch (1-based) that needs this loop;
    the other fields are then those of the epochs before it."""


def run(Xt: FloatArray, yt: FloatArray, chk: tuple[FloatArray, FloatArray] | None,
            base: AnfisModel, method: str, order: int, epochs: int, step_size: float,
            decrease_rate: float, increase_rate: float, error_goal: float,
            callback: EpochCallback | None, shared_step_rule: bool
            ) -> LoopResult:
    """The training loop (:mod:`.training`'s docstring) on packed parameter arrays."""
    nt, n = Xt.shape
    Z = Xt if chk is None else np.vstack([Xt, chk[0]])
    kern = Kernel(base.mf_types, base.n_mfs, base.rules, base.rule_weights, Z, nt)
    packed = kern.pack(base.mf_params)
    solver = (ConsequentSolver(Xt, yt, base.n_rules, order, base.rules, base.rule_weights)
              if method == "hybrid" else None)
    # consequents in the solver's centred form f_j = p_j . (x - xc) + r'_j (xc = 0 for
    # backprop, whose gradient steps are on [p_j, r_j] themselves)
    xc = solver.xm if solver is not None else np.zeros(n)
    Zc = np.vstack([(Z - xc).T, np.ones((1, Z.shape[0]))])  # (n + 1, N)
    Xa = np.ascontiguousarray(Zc[:, :nt].T)  # (nt, n + 1)
    cons = base.consequents.copy()
    cons[:, n] += cons[:, :n] @ xc
    dead_out = float(np.mean(base.output_range)) if base.output_range is not None else 0.0
    train_rmse: list[float] = []
    check_rmse: list[float] = []
    steps: list[float] = []
    best_train, best_check = Best(), Best()
    ss, last_dec, last_inc = float(step_size), 0, 0
    stop_reason = "epochs"
    f = np.empty((base.n_rules, nt))  # rule outputs (R, nt)
    B = np.empty((n + 1, Z.shape[0]))  # sum_j wbar_j [p_j, r'_j]
    yhat = np.empty(Z.shape[0])
    e = np.empty(Z.shape[0])  # y - yhat
    y_all = yt if chk is None else np.concatenate([yt, chk[1]])
    for epoch in range(1, epochs + 1):
        fp = kern.forward(packed, grad=epoch < epochs)
        if solver is not None:
            cons = solver.solve_centred(fp.wbar[:, :nt])
        # yhat = sum_j wbar_j f_j = sum_l zc_l (sum_j wbar_j cons_jl)
        np.einsum("ln,ln->n", np.matmul(cons.T, fp.wbar, out=B), Zc, out=yhat)
        if fp.any_dead:
            yhat[fp.dead] = dead_out
        np.subtract(y_all, yhat, out=e)
        et = e[:nt]
        e_tr = math.sqrt(float(et @ et) / nt)
        train_rmse.append(e_tr)
        e_ck = math.nan
        if chk is not None:
            ec = e[nt:]
            e_ck = math.sqrt(float(ec @ ec) / ec.shape[0])
            check_rmse.append(e_ck)
        if e_tr < best_train.error:
            best_train = Best(e_tr, epoch, [p.copy() for p in packed], cons.copy())
        if chk is not None and e_ck < best_check.error:
            best_check = (Best(e_ck, epoch, best_train.params, best_train.consequents)
                          if best_train.epoch == epoch else
                          Best(e_ck, epoch, [p.copy() for p in packed], cons.copy()))
        steps.append(ss)
        if callback is not None:
            callback(epoch, e_tr, e_ck, ss)
        if e_tr <= error_goal:
            stop_reason = "error_goal"
            break
        if epoch == epochs:
            break
        # gradient step on the premise parameters (and consequents for backprop)
        dEdy = et * -2.0  # dE/dyhat = -2 (y - yhat)
        if fp.any_dead:
            dEdy[fp.dead[:nt]] = 0.0
        np.matmul(cons, Zc[:, :nt], out=f)
        g_prem = kern.premise_gradient(fp, packed, dEdy, f, yhat[:nt])
        sq = sum(float(g.ravel() @ g.ravel()) for g in g_prem)
        g_cons = None
        if method == "backprop":
            g_cons = (fp.wbar[:, :nt] * dEdy) @ Xa
            if order == 0:
                g_cons[:, :-1] = 0.0
            sq += float(g_cons.ravel() @ g_cons.ravel())
        norm = math.sqrt(sq)
        if norm > 0 and math.isfinite(norm):
            for p, g in zip(packed, g_prem):
                p -= (ss / norm) * g
            if g_cons is not None:
                cons = cons - (ss / norm) * g_cons
            fix_params(kern.kinds, packed)
        ss, last_dec, last_inc, _ = update_step_size(
            train_rmse, ss, last_dec, last_inc, decrease_rate=decrease_rate,
            increase_rate=increase_rate, shared=shared_step_rule)
    for best in {id(b.consequents): b for b in (best_train, best_check)}.values():
        if best.consequents is not None:  # back to f_j = p_j . x + r_j
            best.consequents[:, n] -= best.consequents[:, :n] @ xc
    best_train.params = kern.unpack(best_train.params) if best_train.epoch else []
    if best_check.epoch:
        best_check.params = (best_train.params if best_check.epoch == best_train.epoch
                             else kern.unpack(best_check.params))
    return LoopResult(train_rmse, check_rmse, steps, best_train, best_check, stop_reason,
                      0 if solver is None else solver.refinements)
