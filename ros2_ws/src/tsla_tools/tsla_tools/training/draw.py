"""The draw of the training and checking samples, and the "error obtained" of Table 2.

Draw (:func:`draw_sets`)
    With ``N`` samples and ``n_train + n_check <= N``: a random permutation of the samples
    from ``numpy.random.default_rng(seed)``; its first ``n_train`` samples train, the next
    ``n_check`` check: distinct samples, drawn without replacement. If ``N`` is smaller,
    every sample is used, split in the same proportion (``n_check = round(N * n_check /
    (n_train + n_check))``), and a note says so. With a separate checking file, all of its
    rows check and the draw only picks ``n_train`` training samples.

Error obtained (%) (:func:`error_percent`)
    ``100 * RMSE / (max(u) - min(u))``: the checking RMSE of the returned model (the
    training RMSE when there are no checking data) as a percentage of the range of the
    commanded force ``u`` over the training and checking samples.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from tsla_msgs_py.types import FloatArray
from tsla_tools.errors import TrainDataError

ERROR_DEFINITION = ("error obtained (%) = 100 * checking RMSE / (max - min of the commanded "
                    "force over the training and checking samples); the training RMSE is "
                    "used when there are no checking data")
DRAW_DEFINITION = ("seeded random draw without replacement: a permutation from "
                   "numpy.random.default_rng(seed); the first n_train samples train, the next "
                   "n_check check; with fewer samples, all are used in the same proportion")


def draw_sets(n: int, n_train: int, n_check: int, seed: int | None = 0
              ) -> tuple[NDArray[np.int64], NDArray[np.int64], str | None]:
    """Indices of the training and checking samples (see "Draw" in the module docstring).

    Returns
    -------
    (train_idx, check_idx, note)
        ``note`` says how the request was reduced, or is None.
    """
    if n_train < 1 or n_check < 0:
        raise TrainDataError(f"--train={n_train} must be >= 1 and --check={n_check} >= 0")
    perm = np.random.default_rng(seed).permutation(n)
    note = None
    if n_train + n_check > n:
        want = n_train + n_check
        n_check = round(n * n_check / want)
        n_train = n - n_check
        note = (f"only {n} samples for the requested {want}: using all of them, "
                f"{n_train} for training and {n_check} for checking")
    return perm[:n_train], perm[n_train:n_train + n_check], note


def error_percent(rmse: float, y: FloatArray) -> float:
    """``100 * rmse / (max(y) - min(y))`` (NaN if ``y`` is constant)."""
    span = float(np.max(y) - np.min(y)) if len(y) else 0.0
    return 100.0 * rmse / span if span > 0 else math.nan
