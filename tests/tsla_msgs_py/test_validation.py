"""The validation kit: every problem with its key path, types, ranges, required and unknown
keys, the one "did you mean" with its one cutoff, and the one error format every reader's
error shares."""

from __future__ import annotations

import ast
import math
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tsla_msgs_py import validation as v
from tsla_msgs_py.errors import MsgsError, ValidationError

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"


def _one(check: Callable[..., object], value: object, *args: object,
         **kwargs: object) -> tuple[object, list[str]]:
    """``check(value, "k", problems, *args)`` on a fresh collector: its result and the
    problems it recorded, as ``path: message`` lines."""
    p = v.Problems()
    got = check(value, "k", p, *args, **kwargs)
    return got, [f"{path}: {message}" for path, message in p.items]


# -- the hint ---------------------------------------------------------------------------


def test_the_nearest_name_needs_the_one_cutoff() -> None:
    # SequenceMatcher's ratio is 2 M / T (M matched characters, T both lengths), by hand:
    # lqrr/lqr 2*3/7 = 0.86, nmcp/nmpc 2*3/8 = 0.75, abcde/abcxy 2*3/10 = 0.6 (the cutoff
    # itself), abcd/abxy 2*2/8 = 0.5
    assert v.CUTOFF == 0.6
    assert v.nearest("lqrr", ["pid", "lqr", "mpc"]) == "lqr"
    assert v.nearest("nmcp", ["nmpc", "lqr"]) == "nmpc"
    assert v.nearest("abcde", ["abcxy"]) == "abcxy"
    assert v.nearest("abcd", ["abxy"]) is None
    assert v.nearest("zzz", []) is None
    assert v.closest("rate_hx", ["rate_hz", "rate_hx2", "mode"], 2) == ["rate_hx2", "rate_hz"]


def test_the_hint_has_one_text() -> None:
    assert v.did_you_mean("trainig", ["training", "tests"]) == " (did you mean 'training'?)"
    assert v.did_you_mean("qqq", ["training"]) == ""
    p = v.Problems()
    p.add("a.b", "unknown key", hint="abc")
    p.add("a.c", "unknown key")
    assert p.items == [("a.b", "unknown key (did you mean 'abc'?)"), ("a.c", "unknown key")]


def test_every_did_you_mean_of_the_packages_comes_from_the_kit() -> None:
    """One matcher: ``difflib.get_close_matches`` is called by the kit only (the
    controllers' error, which may import no kit, is given the kit's nearest name)."""
    callers = sorted(str(path.relative_to(SRC)) for path in SRC.rglob("*.py")
                     if "get_close_matches" in path.read_text())
    assert callers == ["tsla_msgs_py/tsla_msgs_py/validation.py"], callers


# -- types and ranges -------------------------------------------------------------------


@pytest.mark.parametrize("value, problem", [
    (True, "k: True is not a number; use 0 <= value <= 10"),
    ("3", "k: '3' is not a number; use 0 <= value <= 10"),
    (None, "k: None is not a number; use 0 <= value <= 10"),
    (math.nan, "k: NaN is not allowed; use 0 <= value <= 10"),
    (math.inf, "k: inf is out of range; use 0 <= value <= 10"),
    (-0.5, "k: -0.5 is out of range; use 0 <= value <= 10"),
    (10.5, "k: 10.5 is out of range; use 0 <= value <= 10"),
])
def test_a_number_is_a_finite_int_or_float_in_its_range(value: object, problem: str) -> None:
    assert _one(v.number, value, 0, 10) == (None, [problem])


def test_number_ranges_open_and_closed_ends_ints_and_exponents() -> None:
    assert _one(v.number, 3, 0, 10) == (3.0, [])  # an int is a number
    assert _one(v.number, 0, 0, 10) == (0.0, [])
    assert _one(v.number, 0, 0, 10, lo_open=True)[1] == ["k: 0 is out of range; use 0 < value "
                                                         "<= 10"]
    assert _one(v.number, 10, 0, 10, hi_open=True, unit="s")[1] == [
        "k: 10 is out of range; use 0 <= value < 10 [s]"]
    # PyYAML reads an unquoted 1e3 (no dot) as a string: the kit reads it as the number
    assert _one(v.number, "1e3", 0, 1e4) == (1000.0, [])
    assert _one(v.number, "1e12", 0, 10)[1] == ["k: 1e12 is out of range; use 0 <= value <= 10"]
    # an infinite end of an open range, where the reader allows it (track_limit: .inf)
    assert _one(v.number, math.inf, 1e-6, math.inf, allow_inf=True) == (math.inf, [])
    assert _one(v.number, -math.inf, 1e-6, math.inf, allow_inf=True)[0] is None


def test_an_integer_is_not_a_bool_and_not_a_float_unless_asked() -> None:
    assert _one(v.integer, 5, 1, 10) == (5, [])
    assert _one(v.integer, 5.0, 1, 10) == (None, ["k: 5.0 is not an integer; use an integer "
                                                  "1 <= value <= 10"])
    assert _one(v.integer, 5.0, 1, 10, whole_floats=True) == (5, [])
    assert _one(v.integer, 5.5, 1, 10, whole_floats=True)[0] is None
    assert _one(v.integer, False, 0, 10)[1] == ["k: False is not an integer; use an integer "
                                                "0 <= value <= 10"]
    assert _one(v.integer, 11, 1, 10)[1] == ["k: 11 is out of range; use an integer 1 <= value "
                                             "<= 10"]
    assert _one(v.integer, -1, 0)[1] == ["k: -1 is out of range; use an integer 0 <= value"]


def test_strings_choices_booleans_and_lists() -> None:
    assert _one(v.string, "grid", ["grid", "monte_carlo"]) == ("grid", [])
    assert _one(v.string, "grd", ["grid", "monte_carlo"])[1] == [
        "k: 'grd' is not one of grid, monte_carlo (did you mean 'grid'?)"]
    assert _one(v.string, 3, ["grid"])[1] == ["k: 3 is not a string; use one of grid"]
    assert _one(v.boolean, 1) == (None, ["k: 1 is not true or false"])
    assert _one(v.boolean, False) == (False, [])
    got, problems = _one(v.number_list, [1, "x", 2, 20], 0, 10)
    assert got is None and problems == ["k[1]: 'x' is not a number; use 0 <= value <= 10",
                                        "k[3]: 20 is out of range; use 0 <= value <= 10"]
    assert _one(v.number_list, [1, 2.5], 0, 10) == ((1.0, 2.5), [])
    assert _one(v.number_list, [])[1] == ["k: needs at least 1 value"]


# -- keys and paths ----------------------------------------------------------------------


def test_required_and_unknown_keys_are_each_a_problem_at_their_path() -> None:
    p = v.Problems()
    doc = {"width": 1.0, "widht": 2.0, "qqqqqq": 3}
    got = v.mapping(doc, "tests[2]", p, ("width", "magnitude", "time"), ("magnitude", "width"))
    assert got == doc
    assert p.items == [("tests[2].widht", "unknown key (did you mean 'width'?)"),
                       ("tests[2].qqqqqq", "unknown key; known: width, magnitude, time"),
                       ("tests[2].magnitude", "missing")]
    assert v.mapping([1], "tests", p, ("a",)) is None
    assert p.items[-1] == ("tests", "expected a mapping of a, got a list")


def test_paths_join_keys_and_indices() -> None:
    assert v.join("", "sweep") == "sweep"
    assert v.join("sweep", "axes") == "sweep.axes"
    assert v.join(v.join("sweep.axes", 0), "max") == "sweep.axes[0].max"
    assert v.join("tests", "[2].magnitude") == "tests[2].magnitude"


def test_another_checks_problems_are_absorbed_under_a_path() -> None:
    inner = v.Problems()
    inner.add("rate_hz", "5000 is out of range")
    inner.add("", "the whole set is inconsistent")
    outer = v.Problems()
    with pytest.raises(ValidationError) as info:
        inner.raise_if_any("plant parameters")
    v.absorb(outer, "plant", info.value)
    v.absorb(outer, "nominal", ValueError("a plain refusal"))
    assert outer.items == [("plant.rate_hz", "5000 is out of range"),
                           ("plant", "the whole set is inconsistent"),
                           ("nominal", "a plain refusal")]


# -- the one error ---------------------------------------------------------------------


def test_every_problem_is_one_error_in_the_one_format() -> None:
    p = v.Problems()
    v.mapping({"magnitud": 1}, "tests", p, ("magnitude",), ())
    v.number(True, "tests.width", p, 0, 60, lo_open=True, unit="s")
    v.integer(0, "training.epochs", p, 1, 10000)
    assert len(p) == 3
    with pytest.raises(ValidationError) as info:
        p.raise_if_any("scenario bad.yaml")
    err = info.value
    assert isinstance(err, MsgsError) and isinstance(err, ValueError)
    assert err.source == "scenario bad.yaml" and len(err.problems) == 3
    assert str(err).splitlines() == [
        "scenario bad.yaml: 3 problems:",
        "  tests.magnitud: unknown key (did you mean 'magnitude'?)",
        "  tests.width: True is not a number; use 0 < value <= 60 [s]",
        "  training.epochs: 0 is out of range; use an integer 1 <= value <= 10000"]
    v.Problems().raise_if_any("nothing wrong")  # no problem: no error


def test_the_readers_errors_are_the_kits_and_their_packages() -> None:
    """Each reader's error is its package's old class (its ``except`` clauses still catch
    it) and the kit's, with the same lines for the same problems."""
    from tsla_plant.errors import ParameterError, PlantConfigError, PlantError
    from tsla_tools.errors import (
        ParamsFileError,
        ScenarioError,
        SchemaError,
        SweepSchemaError,
        SweepSpecError,
        TeacherSchemaError,
        ToolError,
        UsageError,
    )

    problems = [("a.b[0]", "is wrong (did you mean 'c'?)"), ("d", "missing")]
    lines = ["  a.b[0]: is wrong (did you mean 'c'?)", "  d: missing"]
    for cls, base in ((SchemaError, ScenarioError), (SweepSchemaError, SweepSpecError),
                      (TeacherSchemaError, ScenarioError), (ParamsFileError, UsageError),
                      (PlantConfigError, ParameterError)):
        err = cls("f.yaml", problems)
        assert isinstance(err, base) and isinstance(err, ValidationError), cls
        assert isinstance(err, ToolError if base is not ParameterError else PlantError)
        text = str(err).splitlines()
        assert re.fullmatch(r"f\.yaml: 2 problems( \(nothing was run\))?:", text[0]), text
        assert text[1:] == lines, cls
    plant = PlantConfigError("plant parameters", [("rate_hz", "5000 is out of range")])
    assert (plant.name, plant.requirement) == ("rate_hz", "5000 is out of range")


def test_the_kit_imports_no_ros() -> None:
    code = ("import sys, tsla_msgs_py.validation; "
            "print(sorted(m for m in sys.modules if m.startswith(('rclpy', 'tsla_'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert ast.literal_eval(out) == ["tsla_msgs_py", "tsla_msgs_py.errors",
                                     "tsla_msgs_py.validation"]
