"""The study's controllers: factories of fresh control laws, all designed on the nominal plant.

Any registered controller (:mod:`tsla_controllers.registry`) can be studied:
:func:`study_controllers` builds each one from its record's parameter spec through the
sweep's builder (:func:`tsla_tools.sweep.controllers.build`): its ``model.*`` parameters
(the design model) are the nominal plant, a ``sample_time`` parameter is the control period
``1 / rate_hz``, the rest take the record's defaults unless ``options`` give them, and a
record that needs a trained model gets ``anfis`` (a path, or an ANFIS model object).
:func:`default_controllers` is the paper's set, :data:`PAPER_CONTROLLERS`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, cast

from tsla_controllers import registry
from tsla_controllers.anfis.model import AnfisModel
from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.base import Controller
from tsla_controllers.lqr import PAPER_Q, PAPER_R, LqrController, lqr_gain
from tsla_controllers.node_specs import PAPER_STUDY
from tsla_controllers.pid import PAPER_PI, PAPER_PID, PidController
from tsla_msgs_py import validation
from tsla_plant.params import PendulumParams
from tsla_tools.analysis.robustness.cases import DEFAULT_RATE_HZ
from tsla_tools.errors import StudyError

if TYPE_CHECKING:
    from tsla_tools.sweep.spec import SweepSpec

ControllerFactory = Callable[[], Controller]
"""A no-argument callable that returns a fresh controller (state reset) for one run."""
Controllers = Mapping[str, ControllerFactory | Controller]
"""Controller name -> factory (or an instance, reset before each run)."""
PAPER_CONTROLLERS = PAPER_STUDY
"""The paper's robustness set (:data:`tsla_controllers.node_specs.PAPER_STUDY`), in the
order of its tables; a controller that needs a trained model (the ANFIS) joins only when
one is given."""
ModelSource = AnfisModel | AnfisController | str | Path
"""A trained model: a model or controller object, or a path to a JSON / ``.fis`` file."""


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


def check_names(names: Sequence[str], where: str = "controllers") -> tuple[str, ...]:
    """``names`` as a tuple, each a registered controller, none twice.

    Raises
    ------
    StudyError
        Naming the unknown value, the nearest known name and all known names; or the
        repeated name.
    """
    out = (names,) if isinstance(names, str) else tuple(names)
    if not out:
        raise StudyError(f"{where} is empty: give at least one controller name (known: "
                         f"{', '.join(registry.names())})")
    for name in out:
        if not isinstance(name, str) or not registry.known(name):
            hint = validation.did_you_mean(name, registry.names())
            raise StudyError(f"{where}: {name!r} is not a registered controller{hint}; known: "
                             f"{', '.join(registry.names())}")
    if len(set(out)) != len(out):
        raise StudyError(f"{where}: {list(out)} names a controller twice: give each once")
    return out


def _carrier(nominal: PendulumParams | None, rate_hz: float) -> SweepSpec:
    """A sweep definition that carries only what the sweep's builder reads: the nominal
    plant (the design model) and the control rate."""
    from tsla_tools.sweep.params import Nominal
    from tsla_tools.sweep.spec import SweepSpec

    return SweepSpec(name="robustness", mode="grid", axes=(), controllers=(),
                     nominal=Nominal(pendulum=nominal or PendulumParams()),
                     rate_hz=float(rate_hz))


def design_factory(name: str, nominal: PendulumParams | None = None, *,
                   rate_hz: float = DEFAULT_RATE_HZ, options: Mapping[str, object] | None = None,
                   model: ModelSource | None = None, where: str | None = None
                   ) -> ControllerFactory:
    """A factory of the registered controller ``name`` designed on ``nominal``.

    Parameters
    ----------
    name : str
        A registered controller.
    nominal : PendulumParams, optional
        The design model (default: the nominal plant ``PendulumParams()``).
    rate_hz : float
        Control rate [Hz]: a ``sample_time`` parameter defaults to ``1 / rate_hz`` [s].
    options : mapping, optional
        Values of the record's other parameters (not ``model.*``: that is ``nominal``).
    model : model object or path, optional
        The trained model of a record that ``needs_model``.
    where : str, optional
        Prefix of the error messages (default: ``controller '<name>'``).

    Raises
    ------
    StudyError
        An unknown name, an invalid option, a missing model, or a law its factory refuses;
        raised now, not in the first run.
    """
    from tsla_tools.errors import SweepSpecError
    from tsla_tools.sweep import controllers as sweep

    check_names([name])
    label = where or f"controller {name!r}"
    opts = dict(options or {})
    if registry.get(name).needs_model and model is None and not opts.get(sweep.MODEL):
        raise StudyError(f"{label}: the {registry.display(name)} needs a trained model: give "
                         "its model file (anfis=PATH)")
    if isinstance(model, (str, Path)) and name == sweep.TSLA:
        model = AnfisController.from_file(model).model  # read once, not once per run
    spec = _carrier(nominal, rate_hz)

    def make() -> Controller:
        try:
            return sweep.build(name, opts, spec, model, label)
        except SweepSpecError as exc:
            raise StudyError(str(exc)) from None

    prototype = make()  # refuse invalid values before the first run
    try:
        copy.deepcopy(prototype)
    except (TypeError, copy.Error):  # holds a solver handle (the MPC): design it per run
        return make
    return lambda: copy.deepcopy(prototype)  # never run itself: each copy is fresh


def study_controllers(names: Sequence[str], anfis: ModelSource | None = None,
                      nominal: PendulumParams | None = None, *,
                      rate_hz: float = DEFAULT_RATE_HZ,
                      options: Mapping[str, Mapping[str, object]] | None = None
                      ) -> dict[str, ControllerFactory]:
    """Factories of the registered controllers ``names``, all designed on ``nominal``.

    ``anfis`` is the trained model given to the records that need one (the ANFIS);
    ``options[name]`` sets that record's parameters (:func:`design_factory`). Each law is
    designed once; a factory returns a fresh copy of it (a law that cannot be copied, the
    MPC with its solver, is designed again for every run).

    Raises
    ------
    StudyError
        An unknown name (with the nearest known one), a name given twice, options of a
        controller not named, or any refusal of :func:`design_factory`.
    """
    chosen = check_names(names)
    extra = sorted(set(options or {}) - set(chosen))
    if extra:
        raise StudyError(f"options for {extra}: these controllers are not studied "
                         f"({list(chosen)}); name them or drop their options")
    return {n: design_factory(n, nominal, rate_hz=rate_hz, options=(options or {}).get(n),
                              model=anfis) for n in chosen}


def default_controllers(anfis: AnfisModel | str | Path | None = None,
                        nominal: PendulumParams | None = None
                        ) -> dict[str, ControllerFactory]:
    """The paper's set (:data:`PAPER_CONTROLLERS`: ``lqr``, ``pid``, ``pi`` and, with a
    model, ``anfis``) at the study's default rate, all on the nominal plant."""
    names = [n for n in PAPER_CONTROLLERS if anfis is not None or not registry.get(n).needs_model]
    return study_controllers(names, anfis, nominal)


def fresh(factory: ControllerFactory | Controller) -> Controller:
    """A controller for one run: ``factory()``, or the instance given, reset."""
    if hasattr(factory, "compute"):
        ctrl = cast(Controller, factory)
        ctrl.reset()  # an instance was given: at least clear its state between runs
        return ctrl
    return cast(ControllerFactory, factory)()
