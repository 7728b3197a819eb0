"""ANFIS training with MATLAB ``anfis`` semantics (Jang 1993 hybrid learning).

Each epoch ``e = 1, 2, ...``:

1. forward pass over the training data with the current premise (MF) parameters;
2. ``hybrid``: least squares for all consequent parameters at once (rows
   ``wbar_j(x) * [x_1 ... x_n, 1]``; :mod:`.lsq`: the ``numpy.linalg.lstsq`` solution,
   computed from refined normal equations); ``backprop``: consequents are kept;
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

Speed: the loop runs on parameter arrays with the fused kernel of :mod:`.kernel`
(training and checking rows in one pass; :mod:`.gradients` and :func:`.model.forward`
are the readable references it is tested against) and the Kronecker-structured normal
equations of :class:`.lsq.ConsequentSolver`; it keeps the consequents in the solver's
centred form (``f_j = p_j . (x - xm) + r'_j``, converted back at the end) and evaluates
``yhat = sum_l zc_l (sum_j wbar_j cons_jl)`` with ``zc = [x - xm, 1]`` by one matrix
product; parameters are copied only when an error improves; the models are built once
at the end, and BLAS is pinned to one thread during training (:mod:`.threads`;
``blas_threads=None`` opts out).

Where it applies (:func:`.compiled.out_of_scope`: hybrid learning of gbellmf / gaussmf
premises without rule weights) and ``make setup`` has built it, the same loop runs
compiled, in one C call (:mod:`.compiled`; ``kernel="auto"``, the default). Its results
equal this loop's to rounding; ``kernel="numpy"`` runs this loop.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tsla_controllers.anfis import compiled as _compiled
from tsla_controllers.anfis import threads as _threads
from tsla_controllers.anfis.errors import AnfisError, TrainingDataError
from tsla_controllers.anfis.gradients import consequent_gradient, premise_gradient
from tsla_controllers.anfis.kernel import Kernel
from tsla_controllers.anfis.lsq import (
    ConsequentSolver,
    consequent_regressor,
    least_squares_consequents,
)
from tsla_controllers.anfis.model import AnfisModel, genfis_grid

__all__ = ["METHODS", "TrainResult", "consequent_gradient", "consequent_regressor",
           "least_squares_consequents", "premise_gradient", "train_anfis", "update_step_size"]

FloatArray = NDArray[np.float64]
EpochCallback = Callable[[int, float, float, float], None]
"""``callback(epoch, train_rmse, check_rmse, step_size)``; ``check_rmse`` is NaN without
checking data; ``epoch`` counts from 1."""

METHODS = ("hybrid", "backprop")
KERNELS = ("auto", "compiled", "numpy")
"""Values of ``train_anfis(kernel=...)``."""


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


def _fix_params(types: Sequence[str], params: list[FloatArray]) -> None:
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


def _from_epoch(callback: EpochCallback | None, first: int) -> EpochCallback | None:
    """``callback`` for epochs ``>= first`` only (a restart does not report epochs twice)."""
    if callback is None:
        return None
    cb = callback

    def later(epoch: int, e_tr: float, e_ck: float, ss: float) -> None:
        if epoch >= first:
            cb(epoch, e_tr, e_ck, ss)
    return later


@dataclass
class _Best:
    """The parameters at a minimum error: ``(error, 1-based epoch, packed MF params, cons)``."""

    error: float = math.inf
    epoch: int = 0
    packed: list[FloatArray] = field(default_factory=list)
    consequents: FloatArray | None = None


def _epochs(Xt: FloatArray, yt: FloatArray, chk: tuple[FloatArray, FloatArray] | None,
            base: AnfisModel, method: str, order: int, epochs: int, step_size: float,
            decrease_rate: float, increase_rate: float, error_goal: float,
            callback: EpochCallback | None, shared_step_rule: bool
            ) -> tuple[list[float], list[float], list[float], _Best, _Best, str]:
    """The training loop (module docstring) on packed parameter arrays."""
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
    best_train, best_check = _Best(), _Best()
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
            best_train = _Best(e_tr, epoch, [p.copy() for p in packed], cons.copy())
        if chk is not None and e_ck < best_check.error:
            best_check = (_Best(e_ck, epoch, best_train.packed, best_train.consequents)
                          if best_train.epoch == epoch else
                          _Best(e_ck, epoch, [p.copy() for p in packed], cons.copy()))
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
            _fix_params(kern.kinds, packed)
        ss, last_dec, last_inc, _ = update_step_size(
            train_rmse, ss, last_dec, last_inc, decrease_rate=decrease_rate,
            increase_rate=increase_rate, shared=shared_step_rule)
    for best in {id(b.consequents): b for b in (best_train, best_check)}.values():
        if best.consequents is not None:  # back to f_j = p_j . x + r_j
            best.consequents[:, n] -= best.consequents[:, :n] @ xc
    best_train.packed = kern.unpack(best_train.packed) if best_train.epoch else []
    if best_check.epoch:
        best_check.packed = (best_train.packed if best_check.epoch == best_train.epoch
                             else kern.unpack(best_check.packed))
    return train_rmse, check_rmse, steps, best_train, best_check, stop_reason


def train_anfis(X: FloatArray | Sequence[Sequence[float]], y: FloatArray | Sequence[float], *,
                n_mfs: int | Sequence[int] = 2, mf: str | Sequence[str] = "gbellmf",
                epochs: int = 50, step_size: float = 0.01, decrease_rate: float = 0.9,
                increase_rate: float = 1.1, error_goal: float = 0.0,
                check: tuple[FloatArray, FloatArray] | None = None, method: str = "hybrid",
                order: int = 1, input_names: Sequence[str] | None = None,
                output_name: str = "output", seed: int | None = None,
                callback: EpochCallback | None = None, initial: AnfisModel | None = None,
                shared_step_rule: bool = True,
                blas_threads: int | None = _threads.TRAINING_BLAS_THREADS,
                kernel: str = "auto") -> TrainResult:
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
    blas_threads : int or None
        BLAS threads during training (default 1, the fast setting for these small
        matrices, :mod:`.threads`); ``None`` keeps the process's setting.
    kernel : ``"auto"``, ``"compiled"`` or ``"numpy"``
        ``"auto"``: the compiled loop (:mod:`.compiled`) where it applies and is built,
        else the numpy loop; ``"compiled"``: the same, but an error if it does not apply
        or is not built; ``"numpy"``: the numpy loop. Where the compiled loop meets a case
        the numpy loop treats specially (a row no rule fires, a least-squares problem for
        ``lstsq``), training restarts with the numpy loop. ``options["kernel"]`` of the
        result says which loop ran.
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
    if kernel not in KERNELS:
        raise AnfisError(f"kernel={kernel!r} is invalid: use one of {list(KERNELS)}")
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
    ran = "numpy"
    if kernel != "numpy":
        why = ("it is not built (run `make setup`)" if not _compiled.available() else
               _compiled.out_of_scope(base, method))
        if why is not None and kernel == "compiled":
            raise AnfisError(f"kernel='compiled' cannot train this model: {why}; use "
                             "kernel='auto' or 'numpy'")
        ran = "compiled" if why is None else "numpy"
    with _threads.blas_threads(blas_threads):
        outcome = None
        if ran == "compiled":
            outcome = _compiled.train(Xt, yt, chk, base, order, int(epochs), step_size,
                                      decrease_rate, increase_rate, error_goal, callback,
                                      shared_step_rule)
            if outcome is not None and outcome.fallback_epoch:
                ran = (f"numpy (epoch {outcome.fallback_epoch} needs the numpy loop: a row no "
                       "rule fires, or a least-squares problem for lstsq)")
                callback = _from_epoch(callback, outcome.fallback_epoch)
                outcome = None
        if outcome is not None:
            train_rmse, check_rmse, steps = (outcome.train_rmse, outcome.check_rmse,
                                             outcome.steps)
            best_train, best_check = (_Best(b.error, b.epoch, b.params, b.consequents)
                                      for b in (outcome.best_train, outcome.best_check))
            stop_reason = outcome.stop_reason
        else:
            train_rmse, check_rmse, steps, best_train, best_check, stop_reason = _epochs(
                Xt, yt, chk, base, method, order, int(epochs), step_size, decrease_rate,
                increase_rate, error_goal, callback, shared_step_rule)

    def build(best: _Best) -> AnfisModel:
        if not best.epoch:
            return base
        assert best.consequents is not None
        return dataclasses.replace(base, mf_params=best.packed, consequents=best.consequents,
                                   input_names=list(base.input_names),
                                   input_ranges=base.input_ranges.copy(),
                                   mf_types=list(base.mf_types), rules=base.rules.copy(),
                                   rule_weights=None if base.rule_weights is None
                                   else base.rule_weights.copy(),
                                   output_range=None if base.output_range is None
                                   else base.output_range.copy(),
                                   mf_names=[list(m) for m in (base.mf_names or [])] or None)

    train_model = build(best_train)
    final_best = best_check if chk is not None else best_train
    model = train_model if final_best.epoch == best_train.epoch else build(final_best)
    return TrainResult(
        model=model, train_model=train_model, train_rmse=train_rmse,
        check_rmse=check_rmse, step_sizes=steps, best_epoch=final_best.epoch,
        best_train_epoch=best_train.epoch, epochs_run=len(train_rmse), stop_reason=stop_reason,
        seconds=time.perf_counter() - t0, method=method, n_train=Xt.shape[0],
        n_check=0 if chk is None else chk[0].shape[0],
        options={"n_mfs": base.n_mfs, "mf": list(base.mf_types), "epochs": int(epochs),
                 "step_size": step_size, "decrease_rate": decrease_rate,
                 "increase_rate": increase_rate, "error_goal": error_goal, "method": method,
                 "order": order, "seed": seed, "shared_step_rule": shared_step_rule,
                 "kernel": ran})
