"""The scenario's controllers are any registered ones: stage 1 and training belong to the
ANFIS only, a plugin that needs a model the experiment does not train is refused with its
key, and the response test (no disturbance) is part of the schema."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from tsla_controllers import registry
from tsla_tools.errors import SchemaError
from tsla_tools.experiment.scenario import Scenario, parse_scenario

TINY = Path(__file__).resolve().parents[2] / "scenarios" / "tiny.yaml"


def base() -> dict[str, object]:
    data = yaml.safe_load(TINY.read_text())
    assert isinstance(data, dict)
    return data


def problems(data: dict[str, object]) -> list[str]:
    with pytest.raises(SchemaError) as exc:
        parse_scenario(data, "test")
    return [f"{path}: {msg}" if path else msg for path, msg in exc.value.problems]


def test_without_the_anfis_stage1_and_training_may_be_left_out() -> None:
    data = base()
    data["controllers"] = ["lqr", "pid"]
    del data["stage1"], data["training"]
    s = parse_scenario(data, "test")
    assert not s.trains and s.stage1 == ()
    assert Scenario.from_dict(s.to_dict()) == s  # metrics.json's copy reads back


def test_the_anfis_without_stage1_names_the_key() -> None:
    data = base()
    del data["stage1"]
    (line,) = problems(data)
    assert line.startswith("stage1: missing: the anfis controller is trained from the "
                           "stage-1 LQR runs")


def test_stage1_without_the_anfis_is_refused_as_unused() -> None:
    data = base()
    data["controllers"] = ["lqr"]
    (line,) = problems(data)
    assert line.startswith("stage1: its runs only train the anfis controller, which is not "
                           "among the controllers")


def test_a_plugin_that_needs_a_model_other_than_the_anfis_is_refused(
        monkeypatch: pytest.MonkeyPatch) -> None:
    learned = dataclasses.replace(registry.get("lqr"), name="learned", needs_model=True)
    known = {r.name: r for r in registry.records()} | {"learned": learned}
    monkeypatch.setattr(registry, "names", lambda: tuple(known))
    monkeypatch.setattr(registry, "get", lambda name: known[name])
    data = base()
    data["controllers"] = ["lqr", "anfis", "learned"]
    (line,) = problems(data)
    assert line.startswith("controllers[2]: 'learned' needs a trained model file, and the "
                           "experiment trains only the anfis controller")


def test_the_response_test_runs_undisturbed_with_its_upright_band() -> None:
    data = base()
    data["controllers"] = ["lqr"]
    del data["stage1"]
    data["tests"] = {"response": {"duration": 4.0, "upright_band_deg": 10.0}}
    s = parse_scenario(data, "test")
    (plan,) = s.test_runs()
    assert (plan.name, plan.duration) == ("response", 4.0)
    assert plan.disturbance == {"noise.enabled": False, "impulse.times": [-1.0]}
    assert s.upright_bands() == {"response": 10.0}
    assert Scenario.from_dict(s.to_dict()) == s
    data["tests"] = {"response": {"duration": 4.0, "upright_band_deg": 0}}
    assert problems(data) == ["tests.response.upright_band_deg: 0 is out of range; use "
                              "0 < value <= 90 [deg]"]


def test_a_scenario_without_a_response_test_keeps_its_keys() -> None:
    s = parse_scenario(base(), "test")
    assert set(s.to_dict()["tests"]) == {"impulse", "noise"}  # type: ignore[arg-type]
