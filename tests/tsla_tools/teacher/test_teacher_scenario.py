"""The MPC-teacher scenario: the shipped file parses; mistakes are refused with the key path."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from teacher_data import write_scenario

from tsla_controllers.mpc_spec import MPC_SPEC, mpc_config
from tsla_tools.errors import ScenarioError
from tsla_tools.teacher.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]


def test_the_shipped_scenario_parses_and_configures_plant_and_mpc_alike() -> None:
    sc = load_scenario(ROOT / "scenarios" / "mpc_teacher.yaml")
    assert [t.v_max for t in sc.teachers] == [5.0, 10.0]
    for t in sc.teachers:
        cfg = mpc_config(MPC_SPEC.validate(sc.mpc_params(t)))
        assert cfg.actuator.v_max == t.v_max and cfg.actuator.kind.value == "dc_motor"
        assert cfg.track_limit == sc.track_limit == 0.5 and cfg.rate_hz == sc.rate_hz
        assert set(t.heldout) < {e.name for e in t.episodes}
        # the episodes reach into the saturating region: the largest phi and x starts
        assert max(abs(e.initial[2]) for e in t.episodes) > 0.25
        assert max(abs(e.initial[0]) for e in t.episodes) > 0.4
    ep = sc.teachers[0].episodes[0]
    assert ep.initial_state[2] == pytest.approx(math.pi + ep.initial[2])


@pytest.mark.parametrize("changes, match", [
    ({"bogus": 1}, "bogus: unknown key"),
    ({"teachers": []}, "non-empty"),
    ({"training": {"epochs": -1}}, "training.epochs"),
    ({"comparison": {"duration": 0}}, "comparison.duration"),
    ({"plant": {"actuator.v_max": 5.0}}, "per teacher"),
])
def test_mistakes_are_refused_with_the_key(tmp_path: Path, changes: dict, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        load_scenario(write_scenario(tmp_path / "s.yaml", **changes))


def test_heldout_must_name_episodes(tmp_path: Path) -> None:
    from teacher_data import SCENARIO

    teacher = {**SCENARIO["teachers"][0], "heldout": ["nope"]}  # type: ignore[index]
    with pytest.raises(ScenarioError, match="heldout"):
        load_scenario(write_scenario(tmp_path / "s.yaml", teachers=[teacher]))
