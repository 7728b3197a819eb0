"""Refusals name the parameter and its range in the project's words: no ``np.float64(...)``,
no bare SciPy message, no rclpy "undeclared parameter(s): []". Each from the CLI as a user
types it: ``tsla model --params``, ``tsla up --set`` / ``--params`` (refused before any node
starts), ``tsla disturb`` and ``tsla switch`` aimed at the wrong node of a running graph,
and a live set-parameter request on the lqr node."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"
FOREIGN = ("np.float64", "undeclared parameter", "Traceback")


def tsla(*args: object, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TSLA), *[str(a) for a in args]], capture_output=True,
                          text=True, timeout=timeout)


def one_line(run: subprocess.CompletedProcess[str], *words: str, code: int = 2) -> str:
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert run.returncode == code, run.stdout + run.stderr
    assert len(lines) == 1, run.stderr
    for foreign in FOREIGN:
        assert foreign not in run.stderr, run.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def params_file(tmp_path: Path, node: str, body: str) -> Path:
    p = tmp_path / f"{node}.yaml"
    p.write_text(f"{node}:\n  ros__parameters:\n" + "".join(
        f"    {line}\n" for line in body.splitlines()))
    return p


MODEL_CASES = {
    "Q not positive semidefinite": (
        "lqr", "Q: [-1.0, 1.0, 1.0, 1.0]",
        ("lqr: Q=[-1.0, 1.0, 1.0, 1.0] is invalid: it must be symmetric positive "
         "semidefinite",)),
    "a full Q that is not symmetric": (
        "lqr", "Q: [" + ", ".join(f"{v:.1f}" for v in range(1, 17)) + "]",
        ("lqr: Q=[1.0, 2.0,", "it must be symmetric positive semidefinite")),
    "Q past the Riccati solver": (
        "lqr", "Q: [1.0e+300, 1.0, 1.0, 1.0]",
        ("lqr: Q=[1e+300, 1.0, 1.0, 1.0] is invalid: it must be at most 1e+12 * R",)),
    "R past the Riccati solver": (
        "lqr", "R: 1.0e+300",
        ("lqr: R=1e+300 is invalid: it must be at most 1e+12 times Q's largest entry",)),
    "a massless pendulum": (
        "plant", "model.pole_mass: 1.0e-300",
        ("plant: model.(pole_mass, pole_length, pole_inertia)=(1e-300, 0.3, 0.006) is "
         "invalid: it must be a pendulum the cart's force reaches",)),
}


@pytest.mark.parametrize("case", list(MODEL_CASES))
def test_tsla_model_names_the_file_the_section_and_the_range(tmp_path: Path, case: str) -> None:
    node, body, words = MODEL_CASES[case]
    path = params_file(tmp_path, node, body)
    line = one_line(tsla("model", "--params", path), f"parameter file {path}: ", *words)
    assert line.startswith("tsla model: error: ")


def test_an_exponent_without_a_dot_is_a_number_as_the_nodes_read_it(tmp_path: Path) -> None:
    # rcl reads R: 1e2 as 100.0 (C's strtod); PyYAML's YAML 1.1 alone would read a string.
    # K against python-control's lqr on the same linear model (independent of lqr_gain)
    import control

    from tsla_plant.linear import linear_model
    from tsla_plant.params import PendulumParams

    path = params_file(tmp_path, "lqr", "R: 1e2")
    run = tsla("model", "--params", path, "--json")
    assert run.returncode == 0, run.stderr
    import json

    rep = json.loads(run.stdout)
    assert rep["R"] == 100.0
    lm = linear_model(PendulumParams())
    K, _, _ = control.lqr(lm.A, lm.B, np.diag([1200.0, 0.0, 100.0, 0.0]), 100.0)
    np.testing.assert_allclose(rep["K"], np.asarray(K).ravel(), rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("how", ["set Q", "set R", "params R"])
def test_tsla_up_refuses_a_law_its_parameters_cannot_build_before_any_node_starts(
        tmp_path: Path, how: str) -> None:
    logs = tmp_path / "logs"
    if how == "set Q":
        args = ["--set", "lqr:Q=[-1.0,1.0,1.0,1.0]"]
        words = ("the lqr controller cannot run with its parameters (--set): Q=[-1.0, 1.0, "
                 "1.0, 1.0] is invalid: it must be symmetric positive semidefinite",)
    elif how == "set R":  # 1e300 as a user types it: a number (rcl's reading), not a string
        args = ["--set", "lqr:R=1e300"]
        words = ("(--set): R=1e+300 is invalid: it must be at most 1e+12 times",)
    else:
        args = ["--params", str(params_file(tmp_path, "lqr", "R: 1.0e+300"))]
        words = ("(--params): R=1e+300 is invalid",)
    run = tsla("up", "--controllers", "lqr", "--duration", "1", "--log-dir", str(logs), *args)
    one_line(run, *words)
    assert not logs.exists() or not any(logs.iterdir())


class Lines:
    """A process's stderr, read in the background; ``event`` once the graph is connected."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self.event = threading.Event()
        assert proc.stderr is not None
        threading.Thread(target=self._read, args=(proc.stderr,), daemon=True).start()

    def _read(self, stream: Any) -> None:
        for line in stream:
            self.lines.append(line)
            if "graph connected" in line:
                self.event.set()


@pytest.mark.ros
@pytest.mark.slow
def test_commands_aimed_at_the_wrong_node_and_live_refusals_name_what_to_do(
        ros_node: Any, tmp_path: Path) -> None:
    from tsla_msgs_py.params_client import get_parameters, set_parameters

    proc = subprocess.Popen([str(TSLA), "up", "--controllers", "lqr", "--log-dir",
                             str(tmp_path / "logs")], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    out = Lines(proc)
    try:
        assert out.event.wait(90), "".join(out.lines)
        one_line(tsla("disturb", "impulse", "--magnitude", "1", "--node", "plant"),
                 "/plant does not declare impulse.magnitude: it is not a disturbance node "
                 "(nothing was changed); give --node the disturbance node's name")
        one_line(tsla("disturb", "noise", "--power", "0.1", "--ts", "0.01", "--node", "mux"),
                 "/mux does not declare noise.power, noise.ts", "not a disturbance node")
        one_line(tsla("switch", "lqr", "--mux", "plant"),
                 "refused: plant has no parameter 'active': it is not a mux; give --mux",
                 code=1)
        before = get_parameters(ros_node, "lqr", ["Q", "R"], timeout=10.0)
        for values, words in (
                ({"Q": [-1.0, 1.0, 1.0, 1.0]},
                 "Q=[-1.0, 1.0, 1.0, 1.0] is invalid: it must be symmetric positive"),
                ({"R": 1e300}, "R=1e+300 is invalid: it must be at most 1e+12 times"),
                ({"model.pole_mass": 1e-300}, "model.(pole_mass, pole_length, pole_inertia)")):
            (result,) = set_parameters(ros_node, "lqr", values, timeout=10.0)
            assert not result.successful
            assert words in result.reason and "np.float64" not in result.reason, result.reason
        assert get_parameters(ros_node, "lqr", ["Q", "R"], timeout=10.0) == before
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
