"""The teacher study: a registered controller (by default a constrained MPC) as the stage-1
teacher, an ANFIS trained on its decisions as the fast stand-in, compared with other
registered controllers (by default the LQR) under the IP02 actuator.

Library API for the experiment runner and the report:

- :func:`tsla_tools.teacher.scenario.load_scenario` -> :class:`~.scenario.TeacherScenario`;
- :func:`tsla_tools.teacher.study.run_study` -> :class:`~.records.StudyRecord` (also
  written as ``study.json``, with ``teacher.md`` and the figures);
- :func:`tsla_tools.teacher.report.section` (the Markdown section),
  :func:`~.report.comparison_table`, :func:`~.report.student_table`;
- :func:`tsla_tools.teacher.records.StudyRecord.from_dict` to read ``study.json`` back.
"""
