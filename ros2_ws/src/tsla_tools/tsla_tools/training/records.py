"""The training record (:class:`TrainingSummary`): what :func:`.trainer.train_from_dataset`
returns, what ``tsla train --json`` prints, the ``metadata`` of a JSON model file and the
``training`` entry of ``metrics.json``; one shape, :data:`SCHEMA`.

Epoch counts are never ambiguous: ``epochs_requested`` (the option), ``epochs_run``
(epochs actually run: fewer if the error goal was met), ``best_epoch`` (of the returned
model, 1-based) and ``best_train_epoch`` (of the minimum training error).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

from tsla_controllers.anfis.io import read_model
from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import RecordError
from tsla_tools.training.data import SourceStats
from tsla_tools.training.excitation import Excitation

SCHEMA = "tsla-training/1"
"""Version of :meth:`TrainingSummary.to_dict`."""


@dataclass(frozen=True)
class TrainingSummary:
    """One training run of the ANFIS (module docstring; units: RMSE in the target's unit).

    Attributes
    ----------
    model, learning_curve : str
        The model file and its learning-curve PNG (None: not drawn).
    trained_by, date : str
        The command and the UTC time (ISO 8601).
    source_kind : str
        ``"bag"`` or ``"csv"``.
    sources, check_sources : tuple of SourceStats
        Training data and the separate checking file (empty: drawn from ``sources``).
    teacher : str or None
        Controller whose commands were learned (bags).
    input_names, output_name
        The model's inputs and output.
    mf, n_mfs, rules, method, order
        Structure: MF type and count per input, rule count, ``hybrid``/``backprop``,
        Sugeno order.
    step_size, decrease_rate, increase_rate, error_goal
        MATLAB ``anfis`` options (``error_goal`` is an RMSE).
    error_tolerance_percent : float
        The error goal as a percentage of the target range (paper Table 2).
    epochs_requested, epochs_run, best_epoch, best_train_epoch, stop_reason
        See the module docstring; ``stop_reason`` is ``epochs`` or ``error_goal``.
    n_available, n_train, n_check, seed, draw
        Samples available and drawn, the seed and the draw's definition.
    train_rmse, check_rmse, step_sizes : tuple of float
        Per epoch (``check_rmse`` empty without checking data).
    best_train_rmse, best_check_rmse
        Minima (``best_check_rmse`` None without checking data).
    error_percent, error_basis, error_definition
        Table 2's "error obtained" (``checking`` or ``training`` RMSE basis).
    force_range : (float, float)
        Range of the targets over the training and checking samples.
    training_seconds : float
    excitation : Excitation
        Whether the data determine the consequents (rank, condition, input ranges).
    forced : bool
        Trained although ``excitation`` says the data cannot determine the model.
    notes : tuple of str
    """

    model: str
    learning_curve: str | None
    trained_by: str
    date: str
    source_kind: str
    sources: tuple[SourceStats, ...]
    check_sources: tuple[SourceStats, ...]
    teacher: str | None
    input_names: tuple[str, ...]
    output_name: str
    mf: str
    n_mfs: int
    rules: int
    method: str
    order: int
    step_size: float
    decrease_rate: float
    increase_rate: float
    error_goal: float
    error_tolerance_percent: float
    epochs_requested: int
    epochs_run: int
    best_epoch: int
    best_train_epoch: int
    stop_reason: str
    n_available: int
    n_train: int
    n_check: int
    seed: int | None
    draw: str
    train_rmse: tuple[float, ...]
    check_rmse: tuple[float, ...]
    step_sizes: tuple[float, ...]
    best_train_rmse: float
    best_check_rmse: float | None
    error_percent: float
    error_basis: str
    error_definition: str
    force_range: tuple[float, float]
    training_seconds: float
    excitation: Excitation
    forced: bool = False
    notes: tuple[str, ...] = ()

    @property
    def inputs(self) -> int:
        return len(self.input_names)

    @property
    def outputs(self) -> int:
        return 1

    def relative_to(self, root: str | os.PathLike[str]) -> TrainingSummary:
        """The same record with its paths relative to ``root`` (for a results tree)."""
        base = Path(root)

        def rel(p: str) -> str:
            path = Path(p)
            return path.relative_to(base).as_posix() if path.is_relative_to(base) else p

        return dataclasses.replace(
            self, model=rel(self.model),
            learning_curve=None if self.learning_curve is None else rel(self.learning_curve),
            sources=tuple(dataclasses.replace(s, path=rel(s.path)) for s in self.sources),
            check_sources=tuple(dataclasses.replace(s, path=rel(s.path))
                                for s in self.check_sources))

    def to_dict(self) -> JsonObject:
        out: JsonObject = {"schema": SCHEMA}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("sources", "check_sources"):
                out[f.name] = [s.to_dict() for s in v]
            elif f.name == "excitation":
                out[f.name] = v.to_dict()
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            else:
                out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: object, source: str = "<training>",
                  where: str = "training") -> TrainingSummary:
        f = Fields(data, where, source)
        f.schema(SCHEMA)
        lo, hi = f.floats("force_range")
        out = cls(
            model=f.str_("model"), learning_curve=f.opt_str("learning_curve"),
            trained_by=f.str_("trained_by"), date=f.str_("date"),
            source_kind=f.str_("source_kind"),
            sources=tuple(SourceStats.read(s) for s in f.objs("sources")),
            check_sources=tuple(SourceStats.read(s) for s in f.objs("check_sources")),
            teacher=f.opt_str("teacher"), input_names=f.strs("input_names"),
            output_name=f.str_("output_name"), mf=f.str_("mf"), n_mfs=f.int_("n_mfs"),
            rules=f.int_("rules"), method=f.str_("method"), order=f.int_("order"),
            step_size=f.float_("step_size"), decrease_rate=f.float_("decrease_rate"),
            increase_rate=f.float_("increase_rate"), error_goal=f.float_("error_goal"),
            error_tolerance_percent=f.float_("error_tolerance_percent"),
            epochs_requested=f.int_("epochs_requested"), epochs_run=f.int_("epochs_run"),
            best_epoch=f.int_("best_epoch"), best_train_epoch=f.int_("best_train_epoch"),
            stop_reason=f.str_("stop_reason"), n_available=f.int_("n_available"),
            n_train=f.int_("n_train"), n_check=f.int_("n_check"), seed=f.opt_int("seed"),
            draw=f.str_("draw"), train_rmse=f.floats("train_rmse"),
            check_rmse=f.floats("check_rmse"), step_sizes=f.floats("step_sizes"),
            best_train_rmse=f.float_("best_train_rmse"),
            best_check_rmse=f.opt_float("best_check_rmse"),
            error_percent=f.float_("error_percent"), error_basis=f.str_("error_basis"),
            error_definition=f.str_("error_definition"), force_range=(lo, hi),
            training_seconds=f.float_("training_seconds"),
            excitation=Excitation.read(f.obj("excitation")), forced=f.bool_("forced"),
            notes=f.strs("notes"))
        f.done()
        return out


def read_training(path: str | os.PathLike[str]) -> TrainingSummary:
    """The training record stored in a JSON model file's ``metadata``.

    Raises
    ------
    RecordError
        The file has no (or a malformed) training record (a ``.fis`` file has none).
    """
    meta = read_model(path).metadata
    if not meta:
        raise RecordError(f"{path}: the model file has no training record (MATLAB .fis "
                          "files cannot hold one; use the JSON model)")
    return TrainingSummary.from_dict(meta, str(path), "metadata")
