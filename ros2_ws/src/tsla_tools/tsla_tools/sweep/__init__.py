"""Batched sweeps over the plant: stability regions of each controller (``tsla sweep``).

A sweep file (:mod:`.spec`) names the parameters to vary (grid or seeded Monte Carlo) and
the controllers, designed or trained on the nominal plant. :func:`run_sweep` simulates
every case on the batched offline core (:mod:`tsla_plant.batch`,
:mod:`tsla_controllers.batch`), in chunks, locally or on a Dask cluster, rates each run as
the robustness study does (:mod:`.metrics`) and writes a per-case table, a summary and the
region maps (:mod:`.results`, :mod:`.figures`). In a few lines::

    from tsla_tools.sweep import load_spec, run_sweep

    spec = load_spec("scenarios/sweep_mass_length.yaml")
    spec = spec.with_controllers([*spec.controllers, "anfis"])
    result = run_sweep(spec, "results/sweep", anfis="results/model/anfis.json")
    print(result.summary.markdown(), result.figures)
"""

from __future__ import annotations

from tsla_tools.errors import SweepRunError, SweepSpecError, SweepTooLargeError
from tsla_tools.sweep.cases import CaseTable, ChunkTask, case_table, make_controllers, run_chunk
from tsla_tools.sweep.metrics import BatchMetrics, classify
from tsla_tools.sweep.params import PARAMETERS
from tsla_tools.sweep.parser import load_spec, parse_spec
from tsla_tools.sweep.results import (
    DEFINITIONS,
    ControllerSummary,
    SweepSummary,
    read_table,
)
from tsla_tools.sweep.runner import (
    Progress,
    SweepResult,
    run_sweep,
    worker_env,
)
from tsla_tools.sweep.spec import SweepSpec

__all__ = [
    "DEFINITIONS",
    "PARAMETERS",
    "BatchMetrics",
    "CaseTable",
    "ChunkTask",
    "ControllerSummary",
    "Progress",
    "SweepResult",
    "SweepRunError",
    "SweepSpec",
    "SweepSpecError",
    "SweepSummary",
    "SweepTooLargeError",
    "case_table",
    "classify",
    "load_spec",
    "make_controllers",
    "parse_spec",
    "read_table",
    "run_chunk",
    "run_sweep",
    "worker_env",
]
