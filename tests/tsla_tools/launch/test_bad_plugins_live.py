"""Bad plugins never take the loop down.

With broken plugins installed (one fails to import, one does not load to a record),
``tsla up`` and ``tsla status`` print one line for each, naming its distribution and entry
point, and go on. A law that raises, returns NaN or takes 100 ms a call, run as the
active controller (``tsla up --controllers lqr,BAD --controller BAD``), does not drop the
pendulum: in realtime the mux's stale fallback (lqr) takes over and keeps it up; in
lockstep a law that raises is fallen back from as well, and a slow one drives every sample,
however slowly.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from fake_dists import LAW_ENTRIES, LAWS, write_dist
from graph import Recorder
from plugins import plugin_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(sys.executable).with_name("tsla")
TILT = 0.1
TICK_S = 1.0 / 200.0
"""The graph's sample period [s] (the plant's default rate)."""
"""Start [rad] from upright (5.7 deg): the held start the fallback must catch."""
COUNTER = {"raises": "law_errors", "nan_law": "nonfinite_outputs", "slow": "slow_calls"}
"""The controller node's diagnostics counter of each bad law."""


@pytest.fixture
def plugins(tmp_path: Path) -> tuple[dict[str, str], list[str]]:
    """An environment with the bad laws and two broken plugins on PYTHONPATH, and the
    entry points the broken ones must be named by."""
    root = tmp_path / "site"
    tag = uuid.uuid4().hex[:8]
    write_dist(root, f"fake_laws_{tag}", LAW_ENTRIES, {"fake_laws": LAWS})
    write_dist(root, f"fake_boom_{tag}", {"boom": "fake_boom:RECORD"},
               {"fake_boom": 'raise RuntimeError("no such device")\n'})
    write_dist(root, f"fake_junk_{tag}", {"junk": "fake_junk:RECORD"},
               {"fake_junk": "RECORD = 42\n"})
    named = [f"entry point boom = fake_boom:RECORD of fake_boom_{tag} (group tsla.controllers)",
             f"entry point junk = fake_junk:RECORD of fake_junk_{tag} (group tsla.controllers)"]
    return plugin_env(root), named


def _up(env: dict[str, str], *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([str(TSLA), "up", "--initial-state", "0", "0",
                             repr(math.pi + TILT), "0", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _stop(up: subprocess.Popen[str]) -> None:
    """Ctrl-C ``tsla up`` (it stops its nodes), killed only if it does not end: a killed
    launcher would leave its nodes running on the test's domain."""
    if up.poll() is None:
        os.killpg(up.pid, signal.SIGINT)
        try:
            up.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()


def _once_each(text: str, named: list[str]) -> None:
    """Each broken plugin is named by exactly one line of ``text``, and nothing fails."""
    for where in named:
        said = [ln for ln in text.splitlines() if where in ln]
        assert len(said) == 1, text
        assert said[0].startswith("controller plugin skipped: "), said
    assert "Traceback" not in text, text


def _timeline(t: np.ndarray, phi: np.ndarray, effort: np.ndarray, tmp_path: Path) -> str:
    """What a failure needs: the lean, the first 1.5 s of (t, phi, applied force) every
    25 ms, and the plant's and the mux's log lines."""
    rows = [f"{a:7.3f} {b:7.2f} {c:8.3f}" for a, b, c in zip(t, phi, effort, strict=True)
            if -0.6 <= a <= 1.5][::5]
    logs = [f"{name}: {(tmp_path / 'logs' / name).read_text(errors='replace')[-1500:]}"
            for name in ("plant.log", "mux.log") if (tmp_path / "logs" / name).exists()]
    return "\n".join([f"max |phi| {np.max(np.abs(phi)):.1f} deg; t phi effort:", *rows, *logs])


def _phi_deg(states: np.ndarray) -> np.ndarray:
    """The pole's angle from upright [deg], in [-180, 180) (theta = pi upright)."""
    return np.degrees(np.remainder(states[:, 2], 2 * math.pi) - math.pi)


@pytest.mark.parametrize("law", ["raises", "nan_law", "slow"])
def test_a_bad_active_law_in_realtime_falls_back_to_lqr_and_the_pendulum_stays_up(
        ros_node, tmp_path: Path, plugins: tuple[dict[str, str], list[str]],
        law: str) -> None:
    env, named = plugins
    rec = Recorder(ros_node, lossy=True)
    up = _up(env, "--controllers", f"lqr,{law}", "--controller", law,
             "--log-dir", str(tmp_path / "logs"))
    try:
        assert up.stderr is not None
        head: list[str] = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any("graph connected" in ln for ln in head):
            line = up.stderr.readline()
            if not line:
                break
            head.append(line)
        assert any("graph connected" in ln for ln in head), "".join(head)
        _once_each("".join(head), named)

        def mux() -> dict[str, str]:
            return rec.diagnostics.get("tsla/mux", {})

        def own() -> dict[str, str]:
            return rec.diagnostics.get(f"tsla/controller/{law}", {})

        assert rec.spin_until(lambda: rec.sim_time() >= 3.0 and mux().get("active") == law
                              and mux().get("selected") == "lqr"
                              and int(own().get(COUNTER[law], "0")) > 0, 40.0), \
            (rec.sim_time(), mux(), own())
        assert mux()["fallback_engaged"] == "True" and int(mux()["fallbacks"]) >= 1, mux()
        t = rec.times()
        phi = _phi_deg(rec.states())
        # never dropped: from 5.7 deg the fallback catches it (a loaded machine has seen a
        # lean to 11.3 deg before it did), and it settles
        assert np.max(np.abs(phi)) < 20.0, _timeline(t, phi, rec.efforts(), tmp_path)
        assert np.max(np.abs(phi[t >= t[-1] - 1.0])) < 2.0  # and settling

        status = subprocess.run([str(TSLA), "status", "--timeout", "15"], env=env,
                                capture_output=True, text=True, timeout=60)
        assert status.returncode == 0, status.stderr
        assert f"active={law}" not in status.stdout and "active=lqr" in status.stdout
        assert f"FALLBACK ({law} stale, lqr drives)" in status.stdout, status.stdout
        _once_each(status.stderr, named)

        os.killpg(up.pid, signal.SIGINT)
        _, err = up.communicate(timeout=60)
        assert up.returncode == 0 and "stopped:" in err, err
        assert not [ln for ln in err.splitlines() if "plugin skipped" in ln], err
    finally:
        _stop(up)
    log = (tmp_path / "logs" / f"{law}.log").read_text()
    said = [ln for ln in log.splitlines() if f"controller {law!r} (entry point {law} = "
            f"{LAW_ENTRIES[law]} of fake_laws_" in ln]
    assert said, log  # the node's line names the law and its entry point


def _lockstep(env: dict[str, str], tmp_path: Path, law: str, duration: float,
              ros_node) -> Recorder:
    rec = Recorder(ros_node)
    up = _up(env, "--mode", "lockstep", "--controllers", f"lqr,{law}", "--controller", law,
             "--duration", str(duration), "--log-dir", str(tmp_path / "logs"))
    try:
        while up.poll() is None:
            rec.spin_until(lambda: up.poll() is not None, 0.1)
        _, err = up.communicate(timeout=60)
    finally:
        _stop(up)
    assert up.returncode == 0, err
    # rc 0: tsla up stopped the graph once its own reader saw plant time `duration`; the
    # samples the plant publishes as it is stopped may never reach this test's reader
    # (the writer's process is gone), so the reader may end up to two ticks short
    rec.spin_until(lambda: rec.sim_time() >= duration, 2.0)
    assert rec.sim_time() >= duration - 2 * TICK_S - 1e-9, (rec.sim_time(), err)
    return rec


def test_a_slow_law_in_lockstep_drives_every_sample(
        ros_node, tmp_path: Path, plugins: tuple[dict[str, str], list[str]]) -> None:
    env, _ = plugins
    rec = _lockstep(env, tmp_path, "slow", 0.25, ros_node)
    seen = sorted({stamp for stamp, _, _ in rec.samples})
    who = {stamp: src for stamp, src, _ in rec.command_meta}
    first = min(who)  # this test's subscription may match after the first commands
    answered = [s for s in seen[:-1] if s >= first]
    assert len(answered) >= 20, len(answered)
    assert {who.get(s) for s in answered} == {"slow"}, who  # no fallback, no gap
    # every sample answered by the 100 ms law and by no other: the plant waited for each


def test_a_raising_law_in_lockstep_falls_back_to_lqr_and_the_run_ends_on_time(
        ros_node, tmp_path: Path, plugins: tuple[dict[str, str], list[str]]) -> None:
    env, _ = plugins
    rec = _lockstep(env, tmp_path, "raises", 1.0, ros_node)
    assert {src for _, src, _ in rec.command_meta} == {"lqr"}
    assert np.max(np.abs(_phi_deg(rec.states()))) < 10.0
