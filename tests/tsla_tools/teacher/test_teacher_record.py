"""Stage-1 bags: the offline writer pairs every command with its sample; a resumed run keeps
only the complete bags recorded with the same setup."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from teacher_data import SCENARIO, write_scenario

from tsla_controllers.mpc_spec import MPC_SPEC, mpc_config
from tsla_tools.teacher.record import complete, record_offline
from tsla_tools.teacher.scenario import load_scenario
from tsla_tools.training.data import load_bags

EPISODES = [{"name": "a", "duration": 0.5, "initial": [0.0, 0.0, 0.2, 0.0]},
            {"name": "b", "duration": 0.5, "initial": [0.1, 0.0, 0.0, 0.0]}]


def _setup(tmp_path: Path, episodes: list[dict], heldout: tuple[str, ...] = ("b",)) -> tuple:
    teacher = {**SCENARIO["teachers"][0], "episodes": episodes,  # type: ignore[index]
               "heldout": list(heldout)}
    sc = load_scenario(write_scenario(tmp_path / "s.yaml", teachers=[teacher]))
    t = sc.teachers[0]
    return sc, t, mpc_config(MPC_SPEC.validate(sc.mpc_params(t)))


def test_offline_bags_pair_each_command_with_its_sample(tmp_path: Path) -> None:
    sc, t, cfg = _setup(tmp_path, EPISODES)
    bags = record_offline(tmp_path, sc, t, cfg, lambda _m: None)
    data = load_bags([str(bags["a"])], teacher="mpc")
    assert data.n == 101  # 0.5 s at 200 Hz: samples 0 .. 100, as the graph records them
    from tsla_controllers.mpc import MpcController

    mpc = MpcController(cfg)  # the law, replayed on the recorded states, gives the commands
    np.testing.assert_allclose([mpc.compute(0.0, x) for x in data.X], data.y, atol=1e-12)
    assert complete(bags["a"], t.episodes[0], 200.0)


def test_a_resumed_run_keeps_only_matching_complete_bags(tmp_path: Path) -> None:
    sc, t, cfg = _setup(tmp_path, EPISODES)
    record_offline(tmp_path, sc, t, cfg, lambda _m: None)
    said: list[str] = []
    changed = [EPISODES[0], {**EPISODES[1], "initial": [0.2, 0.0, 0.0, 0.0]}]
    sc2, t2, cfg2 = _setup(tmp_path, changed)
    record_offline(tmp_path, sc2, t2, cfg2, said.append, reuse=True)
    assert any("a: kept" in m for m in said) and not any("b: kept" in m for m in said)
    x0 = load_bags([str(tmp_path / "stage1" / "v5" / "b")], teacher="mpc").X[0]
    assert x0[0] == 0.2  # b was recorded again with its new start


@pytest.mark.ros
def test_a_graph_episode_records_the_teachers_answer_to_every_sample_at_once(
        tmp_path: Path) -> None:
    """The lockstep graph's bag holds the teacher's command for every sample 0 .. N, the
    last one too (the graph stops only once the teacher has answered it), on the first
    attempt; the commands are the law's, replayed on the recorded states."""
    from tsla_controllers.mpc import MpcController
    from tsla_tools.teacher.record import record_graph

    sc, t, cfg = _setup(tmp_path, EPISODES[:1], heldout=())
    said: list[str] = []
    bags = record_graph(tmp_path, sc, t, said.append)
    assert complete(bags["a"], t.episodes[0], 200.0, controller="mpc")
    assert not any("recording it again" in m for m in said), said
    data = load_bags([str(bags["a"])], teacher="mpc")
    assert data.n == 101
    mpc = MpcController(cfg)
    np.testing.assert_allclose([mpc.compute(0.0, x) for x in data.X], data.y, atol=1e-9)
