"""xanfis 1.1.0 on Mackey-Glass (PyTorch, CPU): ``AnfisRegressor``, its classic hybrid ANFIS.

Closest to TS-LA: 16 rules with generalised-bell MFs (``mf_class="GBell"``; the package
gives every rule its own MF per input, initialised at random, seed 0, instead of a grid
partition), least squares (pseudo-inverse) for the consequents and an Adam step on the
premises each batch, one full batch per epoch, ``--epochs`` epochs, no early stopping
and no validation split (the checking set is the last 500 pairs, as for every trainer).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import version

import numpy as np
import torch
from peer_common import run
from xanfis import AnfisRegressor


def fit(X: np.ndarray, y: np.ndarray, epochs: int) -> Callable[[np.ndarray], np.ndarray]:
    model = AnfisRegressor(num_rules=16, mf_class="GBell", epochs=epochs, batch_size=len(X),
                           optim="Adam", early_stopping=False, valid_rate=None, seed=0,
                           reg_lambda=0.0, verbose=False)
    model.fit(X, y)
    return model.predict


if __name__ == "__main__":
    run("xanfis", version("xanfis"),
        {"mf": "GBell", "rules": 16, "rule_base": "one MF per rule and input (package's)",
         "training": "hybrid (pinv + Adam)", "optimizer": "Adam", "batch": "full",
         "torch": torch.__version__}, fit)
