"""Offline analysis of runs (no ROS import).

- :mod:`.records`: the typed records of a measured run (``ResponseMetrics``,
  ``RunMetrics``, ``MetricOptions``) and their definitions;
- :mod:`.metrics`: ``compute_metrics`` on arrays; :mod:`.bag_metrics`: a bag as arrays;
- :mod:`.strict_json`: the JSON encoding every record uses (inf as ``"inf"``) and the
  typed reader behind each ``from_dict``;
- :mod:`.robustness`: the robustness study (cases, study, results, table, plot).
"""
