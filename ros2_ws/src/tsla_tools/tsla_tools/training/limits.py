"""The ranges of the training options, one source for ``tsla train`` and the scenario's
``training:`` section (inclusive bounds)."""

from __future__ import annotations

EPOCHS = (1, 10_000)
"""Training epochs."""
MFS = (2, 6)
"""Membership functions per input (grid partition: 2**4 .. 6**4 rules on four inputs)."""
TRAIN = (1, 10_000_000)
"""Training samples drawn."""
CHECK = (0, 10_000_000)
"""Checking samples drawn (0: none)."""
SEED = (0, 2**32 - 1)
"""Seed of the draw."""
