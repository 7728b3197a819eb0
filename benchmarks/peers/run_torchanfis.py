"""torchanfis 0.1.0 on Mackey-Glass (PyTorch, CPU): ``ANFISRegressor(training="hybrid")``.

Closest to TS-LA: 2 MFs per input and 16 rules, hybrid learning (pseudo-inverse least
squares for the consequents, then an Adam step on the premises, full batch) for
``--epochs`` epochs at the package's default learning rate (1e-2). The package offers
Gaussian and trapezoidal MFs only (Gaussian here); its rule layer draws each rule's MF
per input at random (seeded here), which on this set fits better than forcing the
16-rule grid partition (checking RMSE about 0.02 with the grid). Inputs and target are
standardised by the package; it computes in float32.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from peer_common import run
from torchanfis import ANFISRegressor


def fit(X: np.ndarray, y: np.ndarray, epochs: int) -> Callable[[np.ndarray], np.ndarray]:
    torch.manual_seed(0)
    model = ANFISRegressor(n_mfs=2, n_rules=16, mf_type="gaussian", training="hybrid",
                           epochs=epochs)
    model.fit(X, y)
    return model.predict


if __name__ == "__main__":
    from importlib.metadata import version

    run("torchanfis", version("torchanfis"),
        {"mf": "gaussian", "n_mfs": 2, "rules": 16, "rule_base": "package's (random, seed 0)",
         "training": "hybrid", "optimizer": "Adam", "lr": 1e-2, "batch": "full",
         "torch": torch.__version__}, fit)
