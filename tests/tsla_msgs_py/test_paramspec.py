"""The declarative parameter specs: strict validation, messages, documentation."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range, documented, yaml_text

SPEC = ParamSpec("demo", (
    Param("flag", ParamType.BOOL, False, "a switch"),
    Param("count", ParamType.INT, 3, "how many", range=Range(1, 10)),
    Param("mass", ParamType.DOUBLE, 0.2, "a mass", "kg", range=Range(0.0, None, low_open=True)),
    Param("limit", ParamType.DOUBLE, math.inf, "a limit", "N",
          range=Range(0.0, None, low_open=True), allow_inf=True),
    Param("gain", ParamType.DOUBLE, math.nan, "nan = automatic", allow_nan=True),
    Param("mode", ParamType.STRING, "a", "a mode", choices=("a", "b"), startup_only=True),
    Param("path", ParamType.STRING, "", "a file", required=True, hint="give a path"),
    Param("state", ParamType.DOUBLE_ARRAY, (0.0, 0.0), "a pair", lengths=(2,)),
    Param("names", ParamType.STRING_ARRAY, (), "some names"),
))


def ok(**values: object) -> dict[str, object]:
    return SPEC.validate({"path": "f.json", **values})


def refused(**values: object) -> str:
    with pytest.raises(ParamError) as info:
        ok(**values)
    return str(info.value)


def test_defaults_and_conversions() -> None:
    v = ok()
    assert v["count"] == 3 and v["state"] == (0.0, 0.0) and v["names"] == ()
    assert ok(mass=2)["mass"] == 2.0 and isinstance(ok(mass=2)["mass"], float)  # int -> double
    assert ok(state=[1, 2])["state"] == (1.0, 2.0)  # an integer list for a double list
    assert ok(names=None)["names"] == ()  # "-p names:=[]" reaches the node unset
    assert ok(names=b"")["names"] == ()  # rclpy's type for an untyped empty list
    assert ok(limit=math.inf)["limit"] == math.inf
    assert math.isnan(ok(gain=math.nan)["gain"])
    assert ok(mode="b")["mode"] == "b"


@pytest.mark.parametrize("values,needles", [
    ({"flag": "false"}, ["flag='false'", "true or false"]),  # a quoted bool is a string
    ({"flag": 0}, ["flag=0"]),
    ({"count": 2.0}, ["count=2.0", "an integer"]),
    ({"count": True}, ["count=True"]),
    ({"count": 11}, ["count=11", "[1, 10]"]),
    ({"mass": 0.0}, ["mass=0.0", "> 0", "[kg]"]),  # open bound
    ({"mass": -1}, ["mass=-1", "> 0"]),
    ({"mass": math.nan}, ["mass=nan", "finite"]),
    ({"mass": math.inf}, ["mass=inf", "finite"]),
    ({"mass": "0.2"}, ["mass='0.2'"]),
    ({"limit": -math.inf}, ["limit=-inf"]),
    ({"mode": "c"}, ["mode='c'", "one of 'a', 'b'"]),
    ({"mode": 1}, ["mode=1"]),
    ({"state": [1.0]}, ["state=[1.0]", "a list of 2 values"]),
    ({"state": [1.0, math.nan]}, ["state=[1.0, nan]", "finite"]),
    ({"state": "1, 2"}, ["state='1, 2'"]),
    ({"names": [1]}, ["names=[1]", "string"]),
])
def test_refusals_name_the_parameter_the_value_and_the_requirement(values, needles) -> None:
    message = refused(**values)
    for needle in needles:
        assert needle in message, message
    assert "it must be" in message
    assert "-p " in message  # and what to do: the default as an example


def test_required_string_and_unknown_names() -> None:
    with pytest.raises(ParamError, match="path is required: give a path"):
        SPEC.validate({})
    with pytest.raises(ParamError, match="path is required"):
        SPEC.validate({"path": "  "})
    message = refused(mas=1.0)
    assert "'mas' is not a parameter of demo" in message and "did you mean 'mass'" in message
    assert SPEC.nearest("cont") == "count" and SPEC.nearest("zzz") is None


def test_a_spec_with_an_invalid_default_is_refused_when_written() -> None:
    with pytest.raises(ParamError):
        Param("x", ParamType.DOUBLE, -1.0, "x", range=Range(0.0, None))
    with pytest.raises(ValueError, match="duplicate"):
        ParamSpec("d", (Param("x", ParamType.BOOL, True, "x"),
                        Param("x", ParamType.BOOL, True, "x")))


def test_range_text_and_yaml() -> None:
    assert Range(0.0, 1000.0, low_open=True).text() == "(0, 1000]"
    assert Range(0.0, 60.0, high_open=True).text() == "[0, 60)"
    assert Range(1, None).text() == ">= 1" and Range(None, 2.5, high_open=True).text() == "< 2.5"
    assert [yaml_text(v) for v in (True, math.inf, -math.inf, 0.1, "x", "", [1.0, "a"])] == [
        "true", ".inf", "-.inf", "0.1", "x", '""', "[1.0, a]"]


def test_markdown_table_and_docstring_cover_every_parameter() -> None:
    table = SPEC.markdown_table().splitlines()
    assert len(table) == 2 + len(SPEC.params)
    for row, p in zip(table[2:], SPEC.params):
        assert row.startswith(f"| `{p.name}` | {p.type.value} |")
    assert "start-up" in table[2 + SPEC.names.index("mode")]
    assert "(required)" in table[2 + SPEC.names.index("path")]

    @documented(SPEC)
    class Demo:
        """A node."""

    doc = Demo.__doc__ or ""
    assert doc.startswith("A node.") and "ROS parameters" in doc
    assert all(f"``{n}``" in doc for n in SPEC.names)


def test_every_node_spec_is_ros_free_and_documented() -> None:
    """The launcher and the README generator import the specs without rclpy."""
    code = ("import sys; from tsla_msgs_py import paramdoc; import tsla_plant.loop; "
            "specs = paramdoc.all_specs(); "
            "bad = [m for m in sys.modules if m.startswith(('rclpy', 'rcl_interfaces'))]; "
            "print(' '.join(s.node for s in specs)); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert {"plant", "lqr", "pi", "pid", "anfis", "mpc", "mux", "disturbance", "recorder",
            "replay", "view"} <= set(proc.stdout.split())


def test_specs_match_the_registry_and_one_another() -> None:
    from tsla_controllers import registry
    from tsla_controllers.node_specs import BUILTINS, CONTROLLER_SPECS, LQR_SPEC, MUX_SPEC
    from tsla_plant.node_spec import MODEL_PARAMS, PLANT_SPEC

    assert list(CONTROLLER_SPECS) == [r.name for r in BUILTINS]
    assert {"lqr", "pi", "pid", "anfis", "mpc"} <= set(CONTROLLER_SPECS)
    assert set(CONTROLLER_SPECS) <= set(registry.NAMES)  # plugins add to the registry
    for r in BUILTINS:  # each built-in's record carries its node spec's parameters
        assert registry.get(r.name).params == CONTROLLER_SPECS[r.name].params
    assert MUX_SPEC["controllers"].default == tuple(CONTROLLER_SPECS)
    for p in MODEL_PARAMS:  # the LQR's design model has the plant's names, defaults, ranges
        assert LQR_SPEC[p.name].default == PLANT_SPEC[p.name].default
        assert LQR_SPEC[p.name].range == PLANT_SPEC[p.name].range
