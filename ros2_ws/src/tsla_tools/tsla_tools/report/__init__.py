"""Results of an experiment.

- :mod:`.metrics_file`: ``metrics.json`` as a record (``ExperimentResult``);
- :mod:`.summary`: runs of a results tree, their means, the comparisons;
- :mod:`.paper`: the paper's values and claims, the errata notes;
- :mod:`.markdown`: ``report.md``; :mod:`.figures`: the PNGs; :mod:`.fmt`: how numbers
  are printed (the one formatting module of the report side).
"""
