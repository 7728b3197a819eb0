"""The sweep's controllers: any registered record, built from its own parameter spec.

A sweep file's ``controllers: {name: {options}}`` are the record's parameters
(:attr:`~tsla_controllers.registry.ControllerRecord.params`), converted and checked by
:mod:`tsla_msgs_py.paramspec`, and the law is the record's ``factory`` of the validated
values. Two parameters follow the sweep itself rather than the file: a law's
``model.*`` parameters (its design model) are the sweep's nominal plant, and a
``sample_time`` parameter is the sweep's control period ``1 / rate_hz`` unless the options
give it. A record with a ``batched`` form runs on the batched core; one without runs the
per-case law (:class:`PerCaseLaw`): one controller object per case, evaluated case by case
on the same plant, sensors, delays and disturbances.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from tsla_controllers import registry
from tsla_controllers.base import Controller
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.formats import ParamValues
from tsla_tools.errors import SweepSpecError

if TYPE_CHECKING:
    from tsla_controllers.anfis.model import AnfisModel
    from tsla_controllers.anfis_controller import AnfisController
    from tsla_tools.sweep.spec import SweepSpec

TrainedModel: TypeAlias = "str | Path | AnfisModel | AnfisController"
"""A trained model given to a sweep: its file, or for the ANFIS the model or controller."""

MODEL_PREFIX = "model."
"""Parameters with this prefix are the law's design model: the sweep's nominal plant."""
SAMPLE_TIME = "sample_time"
"""A parameter of this name defaults to the sweep's control period ``1 / rate_hz`` [s]."""
MODEL = "model"
"""The model-file parameter of a record that ``needs_model``."""
TSLA = "anfis"
"""The paper's trained ANFIS: the controller ``tsla sweep --anfis PATH`` gives a model."""


def options(name: str) -> tuple[str, ...]:
    """Options a sweep file may give controller ``name``: its record's parameters but the
    design model's (``model.*``, the sweep's nominal plant)."""
    if not registry.known(name):
        return ()
    return tuple(p.name for p in registry.get(name).params
                 if not p.name.startswith(MODEL_PREFIX))


def values(name: str, opts: Mapping[str, object], spec: SweepSpec) -> ParamValues:
    """The validated parameter values of controller ``name`` in ``spec``.

    Raises
    ------
    tsla_msgs_py.errors.ParamError
        For an unknown option or an invalid value (the message names it).
    """
    record = registry.get(name)
    pendulum = spec.nominal.pendulum.to_dict()
    given: dict[str, object] = {}
    for p in record.params:
        field = p.name[len(MODEL_PREFIX):]
        if p.name.startswith(MODEL_PREFIX) and field in pendulum:
            given[p.name] = pendulum[field]
        elif p.name == SAMPLE_TIME:
            given[p.name] = 1.0 / spec.rate_hz
    for key in opts:
        if str(key).startswith(MODEL_PREFIX):
            raise ParamError(f"{key!r}: the design model is the sweep's nominal plant; set it "
                             "with nominal:", str(key))
    given.update(opts)
    return record.spec().validate(given)


def build(name: str, opts: Mapping[str, object], spec: SweepSpec,
          model: TrainedModel | None, where: str) -> Controller:
    """Controller ``name`` of ``spec``, designed on the nominal plant.

    ``model``: the trained model of a record that ``needs_model`` (a path, or for the ANFIS
    an :class:`~tsla_controllers.anfis.model.AnfisModel` or
    :class:`~tsla_controllers.anfis_controller.AnfisController`); else its ``model``
    option.

    Raises
    ------
    SweepSpecError
        Naming ``where`` for an invalid option, a missing model or a factory's refusal.
    """
    record = registry.get(name)
    opts = dict(opts)
    if record.needs_model:
        if model is None and not opts.get(MODEL):
            raise SweepSpecError(f"{where}: the {name.upper()} needs a trained model: give "
                                 f"controllers.{name}.{MODEL}: PATH")
        if model is not None and not isinstance(model, (str, Path)):
            return _in_memory(model, opts, name, spec, where)
        if model is not None:
            opts[MODEL] = str(model)
    try:
        vals = values(name, opts, spec)
        return record.factory(vals)
    except ParamError as exc:
        raise SweepSpecError(f"{where}: {exc}") from exc
    except (ValueError, TypeError, OSError) as exc:
        raise SweepSpecError(f"{where}: {exc}") from exc


def _in_memory(model: object, opts: dict[str, object], name: str, spec: SweepSpec,
               where: str) -> Controller:
    """A trained ANFIS given as an object (a model or a controller) rather than a file."""
    from tsla_controllers.anfis.model import AnfisModel
    from tsla_controllers.anfis_controller import AnfisController

    try:
        limit = float(values(name, {**opts, MODEL: "<in memory>"}, spec)
                      .get("force_limit", float("inf")))
    except ParamError as exc:
        raise SweepSpecError(f"{where}: {exc}") from exc
    if isinstance(model, AnfisController):
        return AnfisController(model.model, limit)
    if isinstance(model, AnfisModel):
        return AnfisController(model, limit)
    raise SweepSpecError(f"{where}: a {type(model).__name__} is not a model: give the "
                         "model file's path")


class PerCaseLaw:
    """The law of a record without a batched form, over N cases: one copy of the
    controller per case, each fed its own case's deviation, one case at a time.

    Parameters
    ----------
    controller : Controller
        The law designed on the nominal plant (copied, never run itself).
    n : int
        Number of cases N.
    """

    def __init__(self, controller: Controller, n: int) -> None:
        self.n = int(n)
        self.controllers: Sequence[Controller] = [copy.deepcopy(controller)
                                                  for _ in range(self.n)]

    def reset(self) -> None:
        """Reset every case's controller."""
        for c in self.controllers:
            c.reset()

    def compute(self, t: float, dev: np.ndarray) -> np.ndarray:
        """Forces (N,) [N] for the deviation states ``dev`` (4, N) at time ``t`` [s]."""
        out = np.empty(self.n)
        for i, c in enumerate(self.controllers):
            out[i] = float(c.compute(t, dev[:, i].copy()))
        return out
