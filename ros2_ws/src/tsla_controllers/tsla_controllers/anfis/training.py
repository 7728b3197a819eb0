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

Two loops run these epochs. Where it applies (:func:`.compiled.out_of_scope`: hybrid
learning of gbellmf / gaussmf premises without rule weights) and ``make setup`` has built
it, the compiled loop runs them in one C call (:mod:`.compiled`; ``kernel="auto"``, the
default); elsewhere, and with ``kernel="numpy"``, the numpy loop (:mod:`.numpy_loop`, its
docstring says how it is fast), whose results the compiled loop equals to rounding.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tsla_controllers.anfis import compiled as _compiled
from tsla_controllers.anfis import numpy_loop
from tsla_controllers.anfis import threads as _threads
from tsla_controllers.anfis.errors import AnfisError, TrainingDataError
from tsla_controllers.anfis.gradients import consequent_gradient, premise_gradient
from tsla_controllers.anfis.lsq import (
    consequent_regressor,
    least_squares_consequents,
)
from tsla_controllers.anfis.model import AnfisModel, genfis_grid
from tsla_controllers.anfis.numpy_loop import EpochCallback, update_step_size
from tsla_msgs_py.types import FloatArray

__all__ = ["METHODS", "TrainResult", "consequent_gradient", "consequent_regressor",
           "least_squares_consequents", "premise_gradient", "train_anfis", "update_step_size"]


METHODS = ("hybrid", "backprop")
KERNELS = ("auto", "compiled", "numpy")
"""Values of ``train_anfis(kernel=...)``."""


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


def _from_epoch(callback: EpochCallback | None, first: int) -> EpochCallback | None:
    """``callback`` for epochs ``>= first`` only (a restart does not report epochs twice)."""
    if callback is None:
        return None
    cb = callback

    def later(epoch: int, e_tr: float, e_ck: float, ss: float) -> None:
        if epoch >= first:
            cb(epoch, e_tr, e_ck, ss)
    return later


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
        out = None
        if ran == "compiled":
            out = _compiled.train(Xt, yt, chk, base, order, int(epochs), step_size,
                                  decrease_rate, increase_rate, error_goal, callback,
                                  shared_step_rule)
            if out is not None and out.fallback_epoch:
                ran = (f"numpy (epoch {out.fallback_epoch} needs the numpy loop: a row no "
                       "rule fires, or a least-squares problem for lstsq)")
                callback = _from_epoch(callback, out.fallback_epoch)
                out = None
        if out is None:
            out = numpy_loop.run(Xt, yt, chk, base, method, order, int(epochs), step_size,
                                 decrease_rate, increase_rate, error_goal, callback,
                                 shared_step_rule)
    best_train, best_check = out.best_train, out.best_check

    def build(best: numpy_loop.Best) -> AnfisModel:
        if not best.epoch:
            return base
        assert best.consequents is not None
        return dataclasses.replace(base, mf_params=best.params, consequents=best.consequents,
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
        model=model, train_model=train_model, train_rmse=out.train_rmse,
        check_rmse=out.check_rmse, step_sizes=out.steps, best_epoch=final_best.epoch,
        best_train_epoch=best_train.epoch, epochs_run=len(out.train_rmse),
        stop_reason=out.stop_reason,
        seconds=time.perf_counter() - t0, method=method, n_train=Xt.shape[0],
        n_check=0 if chk is None else chk[0].shape[0],
        options={"n_mfs": base.n_mfs, "mf": list(base.mf_types), "epochs": int(epochs),
                 "step_size": step_size, "decrease_rate": decrease_rate,
                 "increase_rate": increase_rate, "error_goal": error_goal, "method": method,
                 "order": order, "seed": seed, "shared_step_rule": shared_step_rule,
                 "kernel": ran})
