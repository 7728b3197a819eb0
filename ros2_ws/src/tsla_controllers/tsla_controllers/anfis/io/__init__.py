"""ANFIS model files: the project's versioned JSON (:mod:`.json_format`) and MATLAB ``.fis``
text (:mod:`.fis_format`), read and written with bounds (:mod:`.files`).

One public name per job: :func:`read_model` / :func:`save_model` pick the format by the
suffix (``.fis`` is MATLAB, anything else JSON); :func:`read_fis` / :func:`write_fis` are
MATLAB's ``readfis``/``writefis``. JSON models carry the training record as ``metadata``
(a ``.fis`` file has no place for it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

from tsla_controllers.anfis.errors import AnfisError
from tsla_controllers.anfis.io.checks import all_zero_problem, warn_cost, weight_problem
from tsla_controllers.anfis.io.files import MAX_FILE_BYTES, MAX_JSON_DEPTH, read_text, write_text
from tsla_controllers.anfis.io.fis_format import fis_text, parse_fis
from tsla_controllers.anfis.io.json_format import (
    FORMAT_NAME,
    FORMAT_VERSION,
    model_to_json,
    parse_json,
)
from tsla_controllers.anfis.model import AnfisModel


class ModelFile(NamedTuple):
    """A model read from a file and its metadata (empty for ``.fis``)."""

    model: AnfisModel
    metadata: dict[str, object]


def _is_fis(path: str | os.PathLike[str]) -> bool:
    return str(path).lower().endswith(".fis")


def read_model(path: str | os.PathLike[str]) -> ModelFile:
    """Read a model file: JSON (model and metadata), or MATLAB ``.fis`` by its suffix.

    Raises
    ------
    ModelFormatError
        The file is malformed, truncated, mistyped, too deeply nested or too big (the
        message names the file and where in it).
    ModelFileError
        The file cannot be read.

    A valid model of many rules that is slow to evaluate gets one warning line naming the
    file and its time per evaluation (:func:`.checks.cost_warning`).
    """
    if _is_fis(path):
        return ModelFile(read_fis(path), {})
    model, metadata = parse_json(read_text(path), str(path))
    warn_cost(model, str(path))
    return ModelFile(model, metadata)


def _check_writable(model: AnfisModel) -> None:
    """Refuse to write a model its reader would refuse (rule weights outside [0, 1])."""
    assert model.rule_weights is not None
    weights = [float(w) for w in model.rule_weights]
    for j, w in enumerate(weights):
        problem = weight_problem(w)
        if problem:
            raise AnfisError(f"rule {j + 1}: {problem}; a model file holds only those")
    problem = all_zero_problem(weights)
    if problem:
        raise AnfisError(problem)


def save_model(model: AnfisModel, path: str | os.PathLike[str],
               metadata: Mapping[str, object] | None = None) -> Path:
    """Write ``model`` as JSON with ``metadata`` (a JSON object: the training record's
    ``to_dict()``), or as MATLAB ``.fis`` by its suffix (no metadata). Atomic; returns the
    path."""
    _check_writable(model)
    if _is_fis(path):
        return write_fis(model, path)
    return write_text(path, model_to_json(model, metadata))


def read_fis(path: str | os.PathLike[str]) -> AnfisModel:
    """Read a MATLAB ``.fis`` file (see :func:`.fis_format.parse_fis`)."""
    model = parse_fis(read_text(path), str(path))
    warn_cost(model, str(path))
    return model


def write_fis(model: AnfisModel, path: str | os.PathLike[str]) -> Path:
    """Write ``model`` as a MATLAB ``.fis`` file (``readfis`` opens it). Returns the path."""
    _check_writable(model)
    return write_text(path, fis_text(model))


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MAX_FILE_BYTES",
    "MAX_JSON_DEPTH",
    "ModelFile",
    "read_fis",
    "read_model",
    "save_model",
    "write_fis",
]
