"""ANFIS (adaptive neuro-fuzzy inference system) with MATLAB ``genfis1``/``anfis`` semantics.

No ROS import: membership functions (:mod:`.membership`), the Sugeno model
(:mod:`.model`), hybrid / back-propagation training (:mod:`.training`: a numpy loop, and
the compiled loop of :mod:`.compiled` where it applies) and model files (:mod:`.io`, JSON
and MATLAB ``.fis``).
"""

from __future__ import annotations

from tsla_controllers.anfis.errors import (
    AnfisError,
    ModelFileError,
    ModelFormatError,
    TrainingDataError,
)
from tsla_controllers.anfis.io import (
    MAX_FILE_BYTES,
    MAX_JSON_DEPTH,
    ModelFile,
    read_fis,
    read_model,
    save_model,
    write_fis,
)
from tsla_controllers.anfis.model import AnfisModel, genfis_grid, grid_rules
from tsla_controllers.anfis.training import TrainResult, train_anfis, update_step_size

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_JSON_DEPTH",
    "AnfisError",
    "AnfisModel",
    "ModelFile",
    "ModelFileError",
    "ModelFormatError",
    "TrainResult",
    "TrainingDataError",
    "genfis_grid",
    "grid_rules",
    "read_fis",
    "read_model",
    "save_model",
    "train_anfis",
    "update_step_size",
    "write_fis",
]
