"""anfis-toolbox 0.2.2 on Mackey-Glass (numpy): ``ANFISRegressor``, Jang's hybrid trainer.

Closest to TS-LA: grid partition with 2 generalised-bell MFs per input (16 rules),
``optimizer="hybrid"`` (least squares for the consequents, a gradient step on the premises,
full batch) for ``--epochs`` epochs, the package's default learning rate (0.01).
"""

from __future__ import annotations

from collections.abc import Callable

import anfis_toolbox
import numpy as np
from anfis_toolbox import ANFISRegressor
from peer_common import run


def fit(X: np.ndarray, y: np.ndarray, epochs: int) -> Callable[[np.ndarray], np.ndarray]:
    model = ANFISRegressor(n_mfs=2, mf_type="bell", init="grid", optimizer="hybrid",
                           epochs=epochs, random_state=0, verbose=False)
    model.fit(X, y)
    return model.predict


if __name__ == "__main__":
    run("anfis-toolbox", anfis_toolbox.__version__,
        {"mf": "bell", "n_mfs": 2, "rules": 16, "init": "grid", "optimizer": "hybrid",
         "learning_rate": 0.01, "batch": "full"}, fit)
