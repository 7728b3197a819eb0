"""SpecNode: descriptors, start-up validation, live validate/apply split, run_node."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from tsla_msgs_py.errors import NodeConfigError
from tsla_msgs_py.node import INT64_MAX, coerce, descriptor, overrides
from tsla_plant.node_spec import PLANT_SPEC
from tsla_plant.params import PHYSICAL_MAX

pytestmark = pytest.mark.ros


def test_descriptors_carry_description_unit_range_and_read_only() -> None:
    mass = descriptor(PLANT_SPEC["model.pole_mass"])
    assert mass.type == ParameterType.PARAMETER_DOUBLE and mass.description.endswith("[kg]")
    (r,) = mass.floating_point_range
    assert (r.from_value, r.to_value, r.step) == (0.0, PHYSICAL_MAX, 0.0)
    assert not mass.read_only and not mass.dynamic_typing
    rate = descriptor(PLANT_SPEC["rate_hz"])
    assert rate.read_only and rate.floating_point_range[0].to_value == 1000.0
    assert "start-up only" in rate.additional_constraints
    (ir,) = descriptor(PLANT_SPEC["substeps"]).integer_range
    assert (ir.from_value, ir.to_value) == (1, INT64_MAX)
    kind = descriptor(PLANT_SPEC["actuator.kind"])
    assert "'dc_motor'" in kind.additional_constraints and not kind.floating_point_range
    assert not descriptor(PLANT_SPEC["watchdog_timeout"]).floating_point_range  # unbounded


def test_coerce_converts_only_what_loses_nothing() -> None:
    mass = PLANT_SPEC["model.pole_mass"]
    got = coerce(mass, Parameter("model.pole_mass", value=2))
    assert got.type_ == Parameter.Type.DOUBLE and got.value == 2.0
    state = PLANT_SPEC["initial_state"]
    got = coerce(state, Parameter("initial_state", value=[0, 0, 3, 0]))
    assert got.type_ == Parameter.Type.DOUBLE_ARRAY and got.value == [0.0, 0.0, 3.0, 0.0]
    assert coerce(state, Parameter("initial_state", value=[])).type_ == \
        Parameter.Type.DOUBLE_ARRAY
    text = Parameter("model.pole_mass", value="heavy")
    assert coerce(mass, text) is text  # left for the type check to refuse


@pytest.fixture
def made(rclpy_context: None) -> Iterator[list[Any]]:
    nodes: list[Any] = []
    yield nodes
    for n in nodes:
        n.close()
        n.destroy_node()


def test_invalid_start_up_value_raises_node_config_error(made) -> None:
    from tsla_tools.nodes.disturbance_node import DisturbanceNode

    with pytest.raises(NodeConfigError, match=r"noise\.ts=0\.0 is invalid: it must be"):
        DisturbanceNode(parameter_overrides=overrides({"noise.ts": 0.0}))
    with pytest.raises(NodeConfigError, match=r"noise\.stop"):  # across fields (the numerics)
        DisturbanceNode(parameter_overrides=overrides({"noise.start": 2.0, "noise.stop": 1.0}))


def test_live_changes_are_validated_then_applied(made) -> None:
    from tsla_tools.nodes.disturbance_node import DisturbanceNode

    # a name the node does not have, given explicitly, is refused with the nearest one
    # (one from a --params-file only warns: tests/tsla_tools/cli/test_bad_input.py)
    with pytest.raises(NodeConfigError, match=r"'noice\.power' \(did you mean 'noise\.power'"):
        DisturbanceNode(parameter_overrides=overrides({"noise.power": 3, "noice.power": 1.0}))
    node = DisturbanceNode(parameter_overrides=overrides({"noise.power": 3,
                                                          "impulse.times": [1, 2]}))
    made.append(node)
    assert node.values["noise.power"] == 3.0 and node.values["impulse.times"] == (1.0, 2.0)
    assert node.get_parameter("noise.power").type_ == Parameter.Type.DOUBLE  # stored typed

    (res,) = node.set_parameters([Parameter("noise.power", value=2)])
    assert res.successful and node._config.power == 2.0  # applied (post-set)
    assert node.get_parameter("noise.power").value == 2.0
    res = node.set_parameters_atomically([Parameter("noise.start", value=5.0),
                                          Parameter("noise.stop", value=2.0)])
    assert not res.successful and "noise.stop" in res.reason
    assert node.values["noise.start"] == 0.0 and node._config.start == 0.0  # unchanged
    (res,) = node.set_parameters([Parameter("impulse.target", value="Wall")])
    assert not res.successful and "impulse.target='Wall'" in res.reason
    (res,) = node.set_parameters([Parameter("noise.enabled", value="true")])
    assert not res.successful  # a string is not a bool
    (res,) = node.set_parameters([Parameter("impulse.times", value=[])])
    assert res.successful and node.values["impulse.times"] == ()


def test_read_only_and_a_live_value_that_would_crash_the_node_are_refused(made,
                                                                          tmp_path: Path) -> None:
    from tsla_controllers import registry
    from tsla_controllers.anfis import genfis_grid, save_model
    from tsla_controllers.nodes.controller_node import node_class
    from tsla_tools.nodes.recorder_node import Recorder

    rec = Recorder(parameter_overrides=overrides({"output": str(tmp_path / "bag")}))
    made.append(rec)
    (res,) = rec.set_parameters([Parameter("compression", value="none")])
    assert not res.successful and "read-only" in res.reason

    good = save_model(genfis_grid(np.array([[-1.0] * 4, [1.0] * 4]), 2), tmp_path / "a.json")
    node = node_class(registry.get("anfis"))(parameter_overrides=overrides({"model": str(good)}))
    made.append(node)
    law = node.law
    (res,) = node.set_parameters([Parameter("model", value=str(tmp_path / "missing.json"))])
    assert not res.successful and "missing.json" in res.reason  # loaded in validation
    assert node.law is law and node.values["model"] == str(good)
    other = save_model(genfis_grid(np.array([[-2.0] * 4, [2.0] * 4]), 2), tmp_path / "b.json")
    (res,) = node.set_parameters([Parameter("model", value=str(other))])
    assert res.successful and node.law is not law


RUN = """
import sys, threading
from tsla_msgs_py.node import SpecNode
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType
from tsla_msgs_py.runtime import run_node
SPEC = ParamSpec("probe", (Param("n", ParamType.INT, 1, "n"),))
class Probe(SpecNode):
    def __init__(self):
        super().__init__(SPEC)
    def close(self):
        print("closed", self.values["n"], flush=True)
def body(node, stop):
    print("body", isinstance(stop, threading.Event), flush=True)
sys.exit(run_node(Probe, body=body))
"""


@pytest.mark.parametrize("value,code,out", [("4", 0, "body True\nclosed 4\n"),
                                            ("4.5", 2, "")])
def test_run_node_with_a_body(value: str, code: int, out: str) -> None:
    proc = subprocess.run([sys.executable, "-c", RUN, "--ros-args", "-p", f"n:={value}"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == code, proc.stderr
    assert proc.stdout == out
    if code:
        assert proc.stderr.strip().splitlines() == [
            "[FATAL] refusing to start: n=4.5 is invalid: it must be an integer; "
            "e.g. -p n:=1 (the default)"]
