"""The study's controllers: factories of fresh control laws, all designed on the nominal plant."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import cast

from tsla_controllers.anfis.model import AnfisModel
from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.base import Controller
from tsla_controllers.lqr import PAPER_Q, PAPER_R, LqrController, lqr_gain
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController
from tsla_plant.params import PendulumParams

ControllerFactory = Callable[[], Controller]
"""A no-argument callable that returns a fresh controller (state reset) for one run."""
Controllers = Mapping[str, ControllerFactory | Controller]
"""Controller name -> factory (or an instance, reset before each run)."""


def lqr_factory(nominal: PendulumParams | None = None, Q: Sequence[float] = PAPER_Q,
                R: float = PAPER_R) -> ControllerFactory:
    """LQR designed once on the nominal model (:func:`tsla_controllers.lqr.lqr_gain`); a
    fresh object per run."""
    K = lqr_gain(nominal or PendulumParams(), Q, R)
    gain = [float(v) for v in K]
    return lambda: LqrController(K=gain)


def pid_factory() -> ControllerFactory:
    """PID on phi with the paper's gains (Table 4 (PID gains))."""
    return lambda: PidController(**PAPER_PID, name="pid")


def pi_factory() -> ControllerFactory:
    """PI on phi with the paper's gains (Table 3; unstable on this plant, see errata)."""
    return lambda: PidController(**PAPER_PI, name="pi")


def anfis_factory(model: AnfisModel | str | Path) -> ControllerFactory:
    """TS-LA from a trained ANFIS: a model object, or a path to a JSON / ``.fis`` file."""
    loaded = (AnfisController.from_file(model).model if isinstance(model, (str, Path))
              else model)
    AnfisController(loaded)  # validates the input count now, not in the first run
    return lambda: AnfisController(loaded)


def default_controllers(anfis: AnfisModel | str | Path | None = None,
                        nominal: PendulumParams | None = None
                        ) -> dict[str, ControllerFactory]:
    """``{"lqr", "pid", "pi"[, "anfis"]}`` factories, all on the nominal plant."""
    out = {"lqr": lqr_factory(nominal), "pid": pid_factory(), "pi": pi_factory()}
    if anfis is not None:
        out["anfis"] = anfis_factory(anfis)
    return out


def fresh(factory: ControllerFactory | Controller) -> Controller:
    """A controller for one run: ``factory()``, or the instance given, reset."""
    if hasattr(factory, "compute"):
        ctrl = cast(Controller, factory)
        ctrl.reset()  # an instance was given: at least clear its state between runs
        return ctrl
    return cast(ControllerFactory, factory)()
