"""ANFIS training with MATLAB ``anfis`` semantics (Jang 1993 hybrid learning).

Each epoch ``e = 1, 2, ...``:

1. forward pass over the training data with the current premise (MF) parameters;
2. ``hybrid``: least squares for all consequent parameters at once (``numpy.linalg.lstsq``:
   rows ``wbar_j(x) * [x_1 ... x_n, 1]``); ``backprop``: consequents are kept;
3. training RMSE ``sqrt(mean((y - yhat)^2))`` and, with checking data, checking RMSE, both
   with the parameters of this epoch; the models at the minimum training error and at the
   minimum checking error are kept;
4. stop if the training RMSE ``<= error_goal``;
5. gradient of the squared error ``E = sum (y - yhat)^2`` with respect to the premise
   parameters (``backprop``: and the consequents), step of length ``ss`` along the
   normalised gradient: ``dp = -ss * g / ||g||``;
6. step-size update (:func:`update_step_size`).

The step taken after the last epoch is never evaluated (MATLAB returns the best-epoch FIS),
so it is skipped. The algorithm draws no random numbers: equal inputs give equal models.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tsla_controllers.anfis.errors import AnfisError, TrainingDataError
from tsla_controllers.anfis.membership import mf_deriv
from tsla_controllers.anfis.model import AnfisModel, Forward, forward, genfis_grid

FloatArray = NDArray[np.float64]
EpochCallback = Callable[[int, float, float, float], None]
"""``callback(epoch, train_rmse, check_rmse, step_size)``; ``check_rmse`` is NaN without
checking data; ``epoch`` counts from 1."""

METHODS = ("hybrid", "backprop")


# --------------------------------------------------------------------------- step size rule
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


# --------------------------------------------------------------------------- gradients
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


def least_squares_consequents(X: FloatArray, y: FloatArray, wbar: FloatArray,
                              order: int) -> FloatArray:
    """Consequents ``(R, n + 1)`` minimising ``sum (y - sum_j wbar_j f_j)^2`` (lstsq).

    First order: design matrix ``A[n, j (n+1) + l] = wbar_nj * [x_n, 1]_l``; zero order:
    ``A = wbar``. ``numpy.linalg.lstsq`` (SVD) gives the minimum-norm solution when the
    system is rank deficient.
    """
    N, n = X.shape
    R = wbar.shape[1]
    if order == 0:
        r, *_ = np.linalg.lstsq(wbar, y, rcond=None)
        out = np.zeros((R, n + 1))
        out[:, n] = r
        return out
    Xa = np.hstack([X, np.ones((N, 1))])
    A = (wbar[:, :, None] * Xa[:, None, :]).reshape(N, R * (n + 1))
    theta, *_ = np.linalg.lstsq(A, y, rcond=None)
    return np.asarray(theta.reshape(R, n + 1), dtype=float)


# --------------------------------------------------------------------------- training
@dataclass
class TrainResult:
    """Result of :func:`train_anfis`.

    Attributes
    ----------
    model : AnfisModel
        With checking data: the model at the minimum checking RMSE; otherwise the model at
        the minimum training RMSE (MATLAB ``chkFIS`` / ``fis``).
    train_model : AnfisModel
        The model at the minimum training RMSE.
    train_rmse, check_rmse : list of float
        Per-epoch RMSE (``check_rmse`` is empty without checking data).
    step_sizes : list of float
        Step size used in each epoch's gradient step (MATLAB's ``stepSize`` output).
    best_epoch : int
        1-based epoch of ``model``.
    best_train_epoch : int
        1-based epoch of ``train_model``.
    epochs_run : int
    stop_reason : str
        ``"epochs"`` or ``"error_goal"``.
    seconds : float
        Wall-clock training time.
    """

    model: AnfisModel
    train_model: AnfisModel
    train_rmse: list[float]
    check_rmse: list[float]
    step_sizes: list[float]
    best_epoch: int
    best_train_epoch: int
    epochs_run: int
    stop_reason: str
    seconds: float
    method: str = "hybrid"
    n_train: int = 0
    n_check: int = 0
    options: dict[str, object] = field(default_factory=dict)

    @property
    def best_train_rmse(self) -> float:
        """Minimum training RMSE."""
        return min(self.train_rmse)

    @property
    def best_check_rmse(self) -> float:
        """Minimum checking RMSE (NaN without checking data)."""
        return min(self.check_rmse) if self.check_rmse else math.nan


def _as_data(X: object, y: object, what: str, n_inputs: int | None = None
             ) -> tuple[FloatArray, FloatArray]:
    Xa = np.asarray(X, dtype=float)
    ya = np.asarray(y, dtype=float).ravel()
    if Xa.ndim != 2 or Xa.shape[0] < 1:
        raise TrainingDataError(f"{what} inputs must have shape (N, n_inputs), got {Xa.shape}")
    if n_inputs is not None and Xa.shape[1] != n_inputs:
        raise TrainingDataError(f"{what} inputs have {Xa.shape[1]} columns, the training data "
                                f"{n_inputs}")
    if ya.shape[0] != Xa.shape[0]:
        raise TrainingDataError(f"{what} has {Xa.shape[0]} input rows but {ya.shape[0]} targets")
    if not (np.all(np.isfinite(Xa)) and np.all(np.isfinite(ya))):
        raise TrainingDataError(f"{what} data contain NaN or infinite values; remove them")
    return Xa, ya


def _rmse(y: FloatArray, yhat: FloatArray) -> float:
    return float(np.sqrt(np.mean((y - yhat) ** 2)))


def _fix_params(types: Sequence[str], params: list[FloatArray]) -> None:
    """Keep MF parameters valid after a gradient step (in place)."""
    tiny = 1e-12
    for t, p in zip(types, params):
        if t in ("gbellmf", "gaussmf"):
            w = p[:, 0]
            small = np.abs(w) < tiny
            w[small] = np.where(w[small] < 0, -tiny, tiny)
        elif t == "trimf":
            p.sort(axis=1)


def train_anfis(X: FloatArray | Sequence[Sequence[float]], y: FloatArray | Sequence[float], *,
                n_mfs: int | Sequence[int] = 2, mf: str | Sequence[str] = "gbellmf",
                epochs: int = 50, step_size: float = 0.01, decrease_rate: float = 0.9,
                increase_rate: float = 1.1, error_goal: float = 0.0,
                check: tuple[FloatArray, FloatArray] | None = None, method: str = "hybrid",
                order: int = 1, input_names: Sequence[str] | None = None,
                output_name: str = "output", seed: int | None = None,
                callback: EpochCallback | None = None, initial: AnfisModel | None = None,
                shared_step_rule: bool = True) -> TrainResult:
    """Train an ANFIS on ``X (N, n) -> y (N,)`` like MATLAB ``anfis`` (module docstring).

    Parameters
    ----------
    X, y : training data
    n_mfs, mf : grid partition of the initial FIS (:func:`genfis_grid`), unless ``initial``
    epochs : int
        Maximum number of epochs (MATLAB default 10; the paper uses 50).
    step_size, decrease_rate, increase_rate : float
        Initial step size and its rates (MATLAB defaults 0.01, 0.9, 1.1).
    error_goal : float
        Stop when the training RMSE ``<= error_goal`` (0: run all epochs).
    check : (Xc, yc), optional
        Checking data; the returned ``model`` is the one at the minimum checking RMSE.
    method : ``"hybrid"`` or ``"backprop"``
        Hybrid least squares + gradient descent, or gradient descent on all parameters.
    order : int
        1: linear consequents; 0: constant consequents.
    input_names, output_name : names stored in the model
    seed : int, optional
        Recorded in ``options``; the algorithm itself is deterministic.
    callback : callable, optional
        ``callback(epoch, train_rmse, check_rmse, step_size)`` after each epoch.
    initial : AnfisModel, optional
        Start from this FIS instead of a grid partition (e.g. an imported ``.fis``).
    shared_step_rule : bool
        See :func:`update_step_size` (``False``: MATLAB's separate counters).
    """
    t0 = time.perf_counter()
    Xt, yt = _as_data(X, y, "training")
    if method not in METHODS:
        raise AnfisError(f"method={method!r} is invalid: use one of {list(METHODS)}")
    if not (isinstance(epochs, (int, np.integer)) and epochs >= 1):
        raise AnfisError(f"epochs={epochs!r} is invalid: use an integer >= 1")
    if not (step_size > 0 and decrease_rate > 0 and increase_rate > 0):
        raise AnfisError(f"step_size={step_size!r}, decrease_rate={decrease_rate!r} and "
                         f"increase_rate={increase_rate!r} must all be > 0")
    if not error_goal >= 0:
        raise AnfisError(f"error_goal={error_goal!r} must be >= 0")
    if initial is None:
        base = genfis_grid(Xt, n_mfs, mf, yt, order=order, input_names=input_names,
                           output_name=output_name)
    else:
        base = initial.copy()
        if base.n_inputs != Xt.shape[1]:
            raise TrainingDataError(f"initial model has {base.n_inputs} inputs, the data "
                                    f"{Xt.shape[1]} columns")
        order = base.order
    chk: tuple[FloatArray, FloatArray] | None = None
    if check is not None:
        chk = _as_data(check[0], check[1], "checking", Xt.shape[1])
    params = [p.copy() for p in base.mf_params]
    cons = base.consequents.copy()
    sizes = [p.size for p in params]
    dead_out = float(np.mean(base.output_range)) if base.output_range is not None else 0.0

    def snapshot() -> AnfisModel:
        m = base.copy()
        m.mf_params = [p.copy() for p in params]
        m.consequents = cons.copy()
        m.__post_init__()
        return m

    train_rmse: list[float] = []
    check_rmse: list[float] = []
    steps: list[float] = []
    best_train = (math.inf, 0, base)
    best_check = (math.inf, 0, base)
    ss, last_dec, last_inc = float(step_size), 0, 0
    stop_reason = "epochs"
    for epoch in range(1, int(epochs) + 1):
        fw = forward(Xt, base.mf_types, params, base.rules, base.rule_weights, cons, dead_out)
        if method == "hybrid":
            cons = least_squares_consequents(Xt, yt, fw.wbar, order)
            fw.f = Xt @ cons[:, :-1].T + cons[:, -1]
            fw.y = np.where(fw.dead, dead_out, np.einsum("nr,nr->n", fw.wbar, fw.f))
        e_tr = _rmse(yt, fw.y)
        train_rmse.append(e_tr)
        e_ck = math.nan
        if chk is not None:
            fc = forward(chk[0], base.mf_types, params, base.rules, base.rule_weights, cons,
                         dead_out)
            e_ck = _rmse(chk[1], fc.y)
            check_rmse.append(e_ck)
        if e_tr < best_train[0]:
            best_train = (e_tr, epoch, snapshot())
        if chk is not None and e_ck < best_check[0]:
            best_check = (e_ck, epoch, snapshot() if best_train[1] != epoch else best_train[2])
        steps.append(ss)
        if callback is not None:
            callback(epoch, e_tr, e_ck, ss)
        if e_tr <= error_goal:
            stop_reason = "error_goal"
            break
        if epoch == epochs:
            break
        # gradient step on the premise parameters (and consequents for backprop)
        g_prem = premise_gradient(Xt, yt, base, params, cons, fw)
        flat = [g.ravel() for g in g_prem]
        g_cons = consequent_gradient(Xt, yt, fw, order) if method == "backprop" else None
        if g_cons is not None:
            flat.append(g_cons.ravel())
        norm = float(np.sqrt(sum(float(v @ v) for v in flat)))
        if norm > 0 and math.isfinite(norm):
            for p, g, sz in zip(params, g_prem, sizes):
                assert g.size == sz
                p -= ss * g / norm
            if g_cons is not None:
                cons = cons - ss * g_cons / norm
            _fix_params(base.mf_types, params)
        ss, last_dec, last_inc, _ = update_step_size(
            train_rmse, ss, last_dec, last_inc, decrease_rate=decrease_rate,
            increase_rate=increase_rate, shared=shared_step_rule)
    final_best = best_check if chk is not None else best_train
    return TrainResult(
        model=final_best[2], train_model=best_train[2], train_rmse=train_rmse,
        check_rmse=check_rmse, step_sizes=steps, best_epoch=final_best[1],
        best_train_epoch=best_train[1], epochs_run=len(train_rmse), stop_reason=stop_reason,
        seconds=time.perf_counter() - t0, method=method, n_train=Xt.shape[0],
        n_check=0 if chk is None else chk[0].shape[0],
        options={"n_mfs": base.n_mfs, "mf": list(base.mf_types), "epochs": int(epochs),
                 "step_size": step_size, "decrease_rate": decrease_rate,
                 "increase_rate": increase_rate, "error_goal": error_goal, "method": method,
                 "order": order, "seed": seed, "shared_step_rule": shared_step_rule})
