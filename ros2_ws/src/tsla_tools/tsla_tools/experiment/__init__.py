"""The paper end to end (``tsla experiment``).

- :mod:`.scenario`: the scenario as typed records (its parts in :mod:`.scenario_parts`);
  :mod:`.scenario_schema` and :mod:`.schema`: its validation (every problem at once, with
  key paths);
- :mod:`.stages`: stage 1, training, tests, robustness; :mod:`.lockstep`: one recorded
  lockstep graph run; :mod:`.runner`: ``run_experiment`` and the digest of two runs.
"""
