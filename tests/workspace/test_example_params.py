"""The example parameter files are accepted by every node that declares their names."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tsla_controllers.nmpc_spec import NMPC_SPEC
from tsla_controllers.node_specs import LQR_SPEC
from tsla_plant.config import PlantConfig

FILES = sorted((Path(__file__).parents[2] / "examples" / "params").glob("*.yaml"))


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_an_example_parameter_file_configures_the_plant_and_the_nmpc(path: Path) -> None:
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    plant = PlantConfig.from_flat(values, source=str(path))
    assert plant.actuator.v_max == values["actuator.v_max"]
    for spec in (NMPC_SPEC, LQR_SPEC):
        declared = {p.name for p in spec}
        spec.validate({k: v for k, v in values.items() if k in declared})


def test_the_examples_folder_has_a_parameter_file() -> None:
    assert FILES
