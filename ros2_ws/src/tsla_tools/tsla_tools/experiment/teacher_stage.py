"""The MPC-teacher study as an extra stage of ``tsla experiment --teacher``.

It runs :func:`tsla_tools.teacher.study.run_study` into ``out/teacher/`` and returns the
study's report section, with its figure links made relative to the experiment's results
directory, so that ``report.md`` carries the table and the figures beside the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tsla_tools.report.extras import ExtraSection
from tsla_tools.types import Progress

FOLDER = "teacher"


@dataclass(frozen=True)
class TeacherStage:
    """:class:`~tsla_tools.experiment.runner.ExtraStage` for the MPC-teacher study.

    ``scenario``: the teacher scenario file (e.g. ``scenarios/mpc_teacher.yaml``), validated
    when the stage is built; ``stage1``: ``graph`` (lockstep graphs) or ``offline``.
    """

    scenario: Path
    stage1: str = "graph"
    name: str = FOLDER

    @classmethod
    def load(cls, scenario: str | Path, stage1: str = "graph") -> TeacherStage:
        """Validate the teacher scenario now, before the experiment starts anything."""
        from tsla_tools.teacher.scenario import load_scenario

        load_scenario(scenario)
        return cls(Path(scenario), stage1)

    def run(self, out: Path, model: Path, progress: Progress) -> ExtraSection:
        """Run the study in ``out/teacher`` (``model``, the paper's ANFIS, is not used: the
        study trains its own ANFIS on the MPC's bags)."""
        from tsla_tools.teacher import report
        from tsla_tools.teacher.scenario import load_scenario
        from tsla_tools.teacher.study import FIGURES, prepare_out, run_study

        folder = out / self.name
        prepare_out(folder, overwrite=True, reuse=False)
        rec = run_study(load_scenario(self.scenario), folder, stage1=self.stage1,
                        progress=lambda m: progress("    " + m))
        figures = {k: f"{self.name}/{v}" for k, v in FIGURES.items()}
        return ExtraSection(self.name, report.section(rec, figures), rec.to_dict())
