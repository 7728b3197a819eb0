"""The scenario's ``external:`` key: controllers run by a node of the user's own need no
registry record, and every wrong use is refused with its key path (all at once)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tsla_tools.errors import SchemaError
from tsla_tools.experiment.scenario import Scenario, parse_scenario

TINY = Path(__file__).resolve().parents[2] / "scenarios" / "tiny.yaml"


def base(controllers: list[object], external: object = None) -> dict[str, object]:
    data = yaml.safe_load(TINY.read_text())
    assert isinstance(data, dict)
    del data["stage1"], data["training"]  # no anfis: no stage 1, no training
    data["controllers"] = controllers
    if external is not None:
        data["external"] = external
    return data


def problems(data: dict[str, object]) -> list[str]:
    with pytest.raises(SchemaError) as exc:
        parse_scenario(data, "test")
    return [f"{path}: {msg}" if path else msg for path, msg in exc.value.problems]


def test_an_unregistered_external_controller_is_accepted_and_reads_back() -> None:
    s = parse_scenario(base(["lqr", "mine"], ["mine"]), "test")
    assert s.controllers == ("lqr", "mine") and s.external == ("mine",)
    assert s.with_law() == ("lqr",)
    assert s.to_dict()["external"] == ["mine"]
    assert Scenario.from_dict(s.to_dict()) == s  # metrics.json's copy


def test_a_scenario_without_external_keeps_its_record() -> None:
    s = parse_scenario(base(["lqr", "pid"]), "test")
    assert s.external == () and "external" not in s.to_dict()
    assert s.with_law() == s.controllers


def test_an_unknown_controller_that_is_not_external_is_still_refused() -> None:
    (line,) = problems(base(["lqr", "lqrr"]))
    assert line.startswith("controllers[1]: 'lqrr' is not one of ")
    assert "did you mean 'lqr'?" in line and "list it under external" in line


def test_every_wrong_external_entry_is_named_with_its_key_path() -> None:
    got = problems(base(["lqr", "mine", "ghost"],
                        ["mine", "other", "mine", "anfis", "none", 7, "Bad-Name"]))
    want = ["external[1]: 'other' is not among the controllers",
            "external[2]: 'mine' is listed twice",
            "external[3]: 'anfis' is the controller the experiment trains",
            "external[4]: 'none' is not a controller name",
            "external[5]: 7 is not a string",
            "external[6]: 'Bad-Name' is not a controller name",
            "controllers[2]: 'ghost' is not one of "]  # not external: unknown
    assert len(got) == len(want), got
    for line, start in zip(got, want, strict=True):
        assert line.startswith(start), (line, start)


@pytest.mark.parametrize("value", ["mine", {"mine": True}, 3])
def test_external_must_be_a_list(value: object) -> None:
    got = problems(base(["lqr", "mine"], value))
    assert got[0].startswith("external: expected a list of controller names"), got
    # and then mine is an unknown controller, with its hint
    assert any(g.startswith("controllers[1]: 'mine' is not one of") for g in got), got


def test_a_hardware_graph_check_of_an_external_controller_is_refused() -> None:
    data = base(["lqr", "mine"], ["mine"])
    data["hardware_tests"] = {"profiles": ["ip02"], "graph_check": ["impulse_30/mine"]}
    (line,) = problems(data)
    assert line.startswith("hardware_tests.graph_check[0]: 'impulse_30/mine': mine is "
                           "external"), line
