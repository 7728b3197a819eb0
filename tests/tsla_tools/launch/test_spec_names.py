"""A misspelt controller or node parameter is refused before any node starts, with the
validation kit's one nearest-name hint (``(did you mean 'x'?)``)."""

from __future__ import annotations

import pytest

from tsla_controllers.errors import UnknownControllerError
from tsla_tools.errors import UsageError
from tsla_tools.launch.overrides import parse_node_params
from tsla_tools.launch.spec import GraphSpec


def test_an_unknown_controller_names_the_nearest_one_and_the_external_option() -> None:
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "pidd"], active="lqr")
    with pytest.raises(UsageError) as got:
        spec.validate()
    message = str(got.value)
    assert message.startswith("controller 'pidd' is unknown (did you mean 'pid'?); known: ")
    assert message.endswith("(a node of your own that the launcher must not start: "
                            "--external pidd)")


def test_a_controller_nothing_resembles_gets_no_hint() -> None:
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "zzzzzz"], active="lqr")
    with pytest.raises(UsageError, match=r"^controller 'zzzzzz' is unknown; known: "):
        spec.validate()


def test_the_controller_error_shows_the_nearest_name_it_is_given() -> None:
    assert str(UnknownControllerError("lqx", ("lqr", "pid"), "lqr")) == (
        "controller 'lqx' is unknown (did you mean 'lqr'?); known: lqr, pid")
    assert str(UnknownControllerError("qqq", ("lqr", "pid"), None)) == (
        "controller 'qqq' is unknown; known: lqr, pid")


def test_a_misspelt_set_parameter_names_the_nearest_one_and_where_the_list_is() -> None:
    with pytest.raises(UsageError) as got:
        parse_node_params(["plant:rate_hx=50"])
    assert str(got.value) == (
        "--set plant:rate_hx=...: 'rate_hx' is not a parameter of plant (did you mean "
        "'rate_hz'?); every parameter of plant: see the README, section 'Node parameters'")
