"""The trained ANFIS as a control law (the TS-LA stage-2 controller)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from tsla_controllers.base import saturate
from tsla_msgs_py.types import FloatArray

if TYPE_CHECKING:
    from tsla_controllers.anfis.features import Features
    from tsla_controllers.anfis.model import AnfisModel


class AnfisController:
    """``u = ANFIS(x, xdot, phi, phidot)``, optionally clipped to ``±force_limit``.

    A model whose input names are those of an input map
    (:mod:`tsla_controllers.anfis.features`, e.g. ``x, xdot, sin_phi, cos_phi, phidot``)
    gets those features of the deviation state, computed as in its training, and is
    evaluated by :func:`tsla_controllers.anfis.grid_eval.grid_evaluator` where it applies
    (equal to ``evaluate_one`` to rounding, about twice as fast).

    Parameters
    ----------
    model : AnfisModel
        A trained model with 4 inputs (the deviation state, in that order), or the inputs
        of an input map.
    force_limit : float
        Output clip [N].
    """

    name = "anfis"

    def __init__(self, model: AnfisModel, force_limit: float = float("inf")) -> None:
        n = getattr(model, "n_inputs", 4)
        names = getattr(model, "input_names", None)
        self.input_map: str | None = None
        self._features: Features | None = None
        self._evaluate: Callable[[Sequence[float]], float] | None = None
        if n != 4 and names is not None and len(names) == n:
            from tsla_controllers.anfis.features import features_fn, map_of
            from tsla_controllers.anfis.grid_eval import grid_evaluator

            self.input_map = map_of(names)
            self._features = features_fn(self.input_map)
            self._evaluate = grid_evaluator(model) or model.evaluate_one
        elif n != 4:
            raise ValueError(f"the ANFIS model has {n} inputs; the controller needs 4 "
                             "(x, xdot, phi, phidot): train it on the deviation state")
        self.model = model
        self.force_limit = force_limit

    @classmethod
    def from_file(cls, path: str | Path, force_limit: float = float("inf")) -> AnfisController:
        """Load a model file (JSON, or MATLAB ``.fis``) and wrap it."""
        from tsla_controllers.anfis.io import read_model

        return cls(read_model(path).model, force_limit)

    def reset(self) -> None:
        """Memoryless."""

    def track(self, applied_force: float) -> None:
        """Memoryless."""

    def compute(self, t: float, state: FloatArray) -> float:
        if self._features is None or self._evaluate is None:
            return saturate(float(self.model.evaluate_one(state)), self.force_limit)
        return saturate(float(self._evaluate(self._features(state))), self.force_limit)
