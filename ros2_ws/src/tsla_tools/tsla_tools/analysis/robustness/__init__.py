"""Robustness study: the paper claims TS-LA is "highly robust" but never varies the plant.

Every controller is designed or trained on the **nominal** plant (CTMS, errata-consistent,
``tsla_plant.params.PendulumParams()``); only the plant it runs on is perturbed. The
package is split by job:

- :mod:`.cases`: the perturbed plants and loops (:class:`Case`, :func:`default_cases`:
  model, actuator, delay, sensor and whole-``ip02`` cases) and the knock
  (:class:`ImpulseSpec`), with the modelling choices;
- :mod:`.controllers`: factories of fresh controllers designed on the nominal plant, of
  any registered controller (:func:`study_controllers`; the paper's set:
  :func:`default_controllers`);
- :mod:`.study`: running the grid on the offline core and classifying each run;
- :mod:`.results`: the frozen records (:class:`RunResult`, :class:`StudyResult`,
  :class:`RobustnessRecord`);
- :mod:`.ranking`: which cases to re-run on the ROS graph;
- :mod:`.table` and :mod:`.plot`: the Markdown table and the heat map.

The default impulse is a knock on the pole (a hinge torque) at t = 1 s; the test lasts
10 s at 200 Hz with 5 RK4 sub-steps.
"""

from __future__ import annotations

from tsla_tools.analysis.robustness.cases import (
    DEFAULT_CASES,
    DEFAULT_DURATION,
    DEFAULT_IMPULSE,
    DEFAULT_RATE_HZ,
    DEFAULT_SUBSTEPS,
    DEFAULT_TRACK_LIMIT,
    DIVERGE_DEG,
    LOOP_KINDS,
    RUNAWAY_LIMIT_M,
    Case,
    ImpulseSpec,
    dc_motor,
    default_cases,
    ip02_case,
    scaled_pendulum,
    sensor_cases,
)
from tsla_tools.analysis.robustness.controllers import (
    PAPER_CONTROLLERS,
    ControllerFactory,
    anfis_factory,
    check_names,
    default_controllers,
    design_factory,
    lqr_factory,
    pi_factory,
    pid_factory,
    study_controllers,
)
from tsla_tools.analysis.robustness.plot import VERDICT_COLOURS, plot_study
from tsla_tools.analysis.robustness.ranking import graph_cross_check_cases
from tsla_tools.analysis.robustness.results import (
    SCHEMA,
    GraphCheck,
    RobustnessRecord,
    RunResult,
    StudyResult,
)
from tsla_tools.analysis.robustness.study import run_case, run_study, simulate_case
from tsla_tools.analysis.robustness.table import STUDY_NOTES, cell_text, study_table_markdown
from tsla_tools.errors import StudyError

__all__ = [
    "DEFAULT_CASES",
    "DEFAULT_DURATION",
    "DEFAULT_IMPULSE",
    "DEFAULT_RATE_HZ",
    "DEFAULT_SUBSTEPS",
    "DEFAULT_TRACK_LIMIT",
    "DIVERGE_DEG",
    "LOOP_KINDS",
    "PAPER_CONTROLLERS",
    "RUNAWAY_LIMIT_M",
    "SCHEMA",
    "STUDY_NOTES",
    "VERDICT_COLOURS",
    "Case",
    "ControllerFactory",
    "GraphCheck",
    "ImpulseSpec",
    "RobustnessRecord",
    "RunResult",
    "StudyError",
    "StudyResult",
    "anfis_factory",
    "cell_text",
    "check_names",
    "dc_motor",
    "default_cases",
    "default_controllers",
    "design_factory",
    "graph_cross_check_cases",
    "ip02_case",
    "lqr_factory",
    "pi_factory",
    "pid_factory",
    "plot_study",
    "run_case",
    "run_study",
    "scaled_pendulum",
    "sensor_cases",
    "simulate_case",
    "study_controllers",
    "study_table_markdown",
]
