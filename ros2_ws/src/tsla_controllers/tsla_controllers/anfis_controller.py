"""The trained ANFIS as a control law (the TS-LA stage-2 controller)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tsla_controllers.base import FloatArray, saturate


class AnfisController:
    """``u = ANFIS(x, xdot, phi, phidot)``, optionally clipped to ``±force_limit``.

    Parameters
    ----------
    model : AnfisModel
        A trained model with 4 inputs (the deviation state, in that order).
    force_limit : float
        Output clip [N].
    """

    name = "anfis"

    def __init__(self, model: Any, force_limit: float = float("inf")) -> None:
        n = getattr(model, "n_inputs", 4)
        if n != 4:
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
        return saturate(float(self.model.evaluate_one(state)), self.force_limit)
