"""Offline ANFIS training (stage 2 of the paper's TS-LA scheme): data in, a model file out.

:func:`train_from_dataset` draws the sets (:mod:`.draw`), checks that the data can
determine the model (:mod:`.excitation`), trains with MATLAB ``anfis`` semantics
(:func:`tsla_controllers.anfis.train_anfis`), writes the model with its training record
as metadata (:mod:`.records`) and the learning curve (:mod:`.plot`), and returns the
record. Data come from :mod:`.data` (bags or CSV).
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tsla_controllers.anfis import save_model, train_anfis
from tsla_controllers.anfis.threads import blas_threads
from tsla_controllers.anfis.training import METHODS
from tsla_tools.analysis.strict_json import jsonable
from tsla_tools.errors import TrainDataError
from tsla_tools.training.data import Dataset
from tsla_tools.training.draw import DRAW_DEFINITION, ERROR_DEFINITION, draw_sets, error_percent
from tsla_tools.training.excitation import check_excitation, measure_excitation
from tsla_tools.training.plot import plot_learning_curve, plot_path_for
from tsla_tools.training.records import TrainingSummary

EpochProgress = Callable[[int, float, float, float], None]
"""``progress(epoch, train_rmse, check_rmse, step_size)`` after every epoch."""


def train_from_dataset(data: Dataset, output: str | os.PathLike[str], *, epochs: int = 50,
                       n_mfs: int = 2, mf: str = "gbellmf", n_train: int = 500,
                       n_check: int = 91, seed: int | None = 0,
                       check_data: Dataset | None = None, method: str = "hybrid",
                       step_size: float = 0.01, decrease_rate: float = 0.9,
                       increase_rate: float = 1.1, error_tolerance_percent: float = 0.0,
                       teacher: str | None = None, force: bool = False, plot: bool = True,
                       progress: EpochProgress | None = None,
                       trained_by: str = "tsla train") -> TrainingSummary:
    """Draw the sets, check the excitation, train, write the model and the learning curve.

    ``error_tolerance_percent`` (Table 2's error tolerance) becomes MATLAB's error goal,
    an RMSE of that percentage of the target range (0: run every epoch).

    Raises
    ------
    TrainDataError
        Bad output name; fewer training samples than consequent parameters.
    ExcitationError
        The data cannot determine the consequents and ``force`` is false.
    """
    out = Path(output)
    if out.suffix.lower() not in (".json", ".fis"):
        raise TrainDataError(f"-o {str(out)!r}: the model file must end in .json (TS-LA model "
                             "with metadata) or .fis (MATLAB)")
    if method not in METHODS:
        raise TrainDataError(f"method={method!r} is invalid: use one of {list(METHODS)}")
    notes = list(data.notes)
    if check_data is not None:
        if check_data.X.shape[1] != data.X.shape[1]:
            raise TrainDataError(f"checking data {list(check_data.paths)} have "
                                 f"{check_data.X.shape[1]} inputs, the training data "
                                 f"{data.X.shape[1]}")
        tr, _, _ = draw_sets(data.n, min(n_train, data.n), 0, seed)
        Xc, yc = check_data.X, check_data.y
        if n_train > data.n:
            notes.append(f"only {data.n} training samples for the requested {n_train}: "
                         "using all of them")
    else:
        tr, ck, note = draw_sets(data.n, n_train, n_check, seed)
        Xc, yc = data.X[ck], data.y[ck]
        if note:
            notes.append(note)
    Xt, yt = data.X[tr], data.y[tr]
    n_in = data.X.shape[1]
    n_params = (n_mfs ** n_in) * (n_in + 1)
    if len(tr) < n_params:
        raise TrainDataError(
            f"{len(tr)} training samples are too few for {n_mfs}^{n_in} = {n_mfs ** n_in} rules "
            f"with {n_params} consequent parameters: record longer runs (more pairs), raise "
            "--train, or lower --mfs")
    with blas_threads():  # small matrices: one BLAS thread is the fast setting
        excitation = measure_excitation(Xt, yt, n_mfs=n_mfs, mf=mf,
                                        input_names=data.input_names,
                                        X_check=Xc if len(yc) else None)
    forced = check_excitation(excitation, force)
    if forced:
        notes.append(forced)
    y_all = np.concatenate([yt, yc])
    span = float(np.max(y_all) - np.min(y_all))
    error_goal = error_tolerance_percent / 100.0 * span
    result = train_anfis(Xt, yt, n_mfs=n_mfs, mf=mf, epochs=epochs, step_size=step_size,
                         decrease_rate=decrease_rate, increase_rate=increase_rate,
                         error_goal=error_goal, check=(Xc, yc) if len(yc) else None,
                         method=method, input_names=list(data.input_names),
                         output_name=data.output_name, seed=seed, callback=progress)
    basis = "checking" if result.check_rmse else "training"
    rmse = result.best_check_rmse if result.check_rmse else result.best_train_rmse
    plot_path = plot_path_for(out) if plot else None
    summary = TrainingSummary(
        model=str(out), learning_curve=None if plot_path is None else str(plot_path),
        trained_by=trained_by,
        date=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        source_kind=data.kind, sources=data.sources,
        check_sources=() if check_data is None else check_data.sources, teacher=teacher,
        input_names=data.input_names, output_name=data.output_name, mf=mf, n_mfs=n_mfs,
        rules=result.model.n_rules, method=method, order=result.model.order,
        step_size=step_size, decrease_rate=decrease_rate, increase_rate=increase_rate,
        error_goal=error_goal, error_tolerance_percent=error_tolerance_percent,
        epochs_requested=epochs, epochs_run=result.epochs_run, best_epoch=result.best_epoch,
        best_train_epoch=result.best_train_epoch, stop_reason=result.stop_reason,
        n_available=data.n, n_train=len(tr), n_check=len(yc), seed=seed,
        draw=DRAW_DEFINITION, train_rmse=tuple(result.train_rmse),
        check_rmse=tuple(result.check_rmse), step_sizes=tuple(result.step_sizes),
        best_train_rmse=result.best_train_rmse,
        best_check_rmse=result.best_check_rmse if result.check_rmse else None,
        error_percent=error_percent(rmse, y_all), error_basis=basis,
        error_definition=ERROR_DEFINITION,
        force_range=(float(np.min(y_all)), float(np.max(y_all))),
        training_seconds=result.seconds, excitation=excitation, forced=bool(forced),
        notes=tuple(notes))
    metadata = jsonable(summary.to_dict())
    assert isinstance(metadata, dict)
    try:
        save_model(result.model, out, metadata=metadata)
    except OSError as exc:
        raise TrainDataError(f"cannot write the model {str(out)!r}: {exc}") from None
    if plot_path is not None:
        plot_learning_curve(summary, plot_path)
    return summary
