"""The README's one-node-at-a-time recipe: the installed ``ros2 run``-style executables,
started plant first, then ``lqr`` once the plant holds, then ``mux`` once lqr answers, in
realtime mode with a tilted start. The held start (``hold_until_command``, the default) keeps the
pendulum where the hand holds it until the first command, so the loop closes and the
pendulum is upright, whatever the start order and however slow the controllers start.
"""

from __future__ import annotations

import itertools
import math
import os
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest
from graph import Recorder
from helpers import stop

from tsla_msgs_py.plant_time import HELD_GAP_NS, on_system_clock
from tsla_plant.dynamics import to_deviation

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[2]
TILT = [0.0, 0.0, math.pi + 0.08, 0.0]  # 4.6 degrees: it falls in about 1 s if let go
HELD_ALONE = 6
"""Samples (re-sends of sample 0) the plant alone sends before lqr starts: ~2.5 s held."""
HELD_WITH_LQR = 4
"""Re-sends of sample 0 after lqr answered it, before the mux starts: ~1.5 s more held."""


def _ros2_run(pkg: str, exe: str, *ros_args: str) -> subprocess.Popen[str]:
    """What ``ros2 run pkg exe --ros-args ...`` does after sourcing the workspace."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT", "COLCON"))}
    cmd = (f"source {ROOT}/ros2_ws/install/setup.bash && exec "
           f"{ROOT}/ros2_ws/install/{pkg}/lib/{pkg}/{exe} --ros-args "
           + " ".join(shlex.quote(a) for a in ros_args))
    return subprocess.Popen(["bash", "-c", cmd], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)


def test_plant_then_lqr_then_mux_ten_seconds_apart_balances(ros_node) -> None:
    rec = Recorder(ros_node)
    tilt = "[" + ", ".join(repr(v) for v in TILT) + "]"
    procs = [_ros2_run("tsla_plant", "plant", "-p", f"initial_state:={tilt}")]
    try:
        # the plant alone holds: it re-sends sample 0 (every ARMED_RESEND s) and no other
        assert rec.spin_until(lambda: len(rec.samples) >= HELD_ALONE, 60.0), \
            stop(procs[0])[-2000:]
        procs.append(_ros2_run("tsla_controllers", "lqr"))
        # lqr up and answering sample 0 (to the mux, which is not there yet): still held,
        # for HELD_WITH_LQR more re-sends
        assert rec.spin_until(lambda: bool(rec.per_controller["lqr"]), 60.0), \
            [stop(p)[-2000:] for p in procs]
        n = len(rec.samples)
        assert rec.spin_until(lambda: len(rec.samples) >= n + HELD_WITH_LQR, 30.0)
        held = list(rec.samples)
        procs.append(_ros2_run("tsla_controllers", "mux"))
        # the loop closes: plant time runs, and 5 s of it pass
        assert rec.spin_until(lambda: rec.sim_time() > 5.0, 60.0), \
            [stop(p)[-2000:] for p in procs]
        for p in procs:
            assert p.poll() is None, stop(p)
    finally:
        logs = [stop(p) for p in procs]
    # held: until the mux came, the plant re-sent sample 0, the tilted state, each re-send
    # stamped with the system time it was sent (a re-send interval apart)
    assert held, logs[0][-2000:]
    stamps = [s for s, _, _ in held]
    assert all(on_system_clock(s) for s in stamps)
    assert all(b - a >= HELD_GAP_NS[0] for a, b in itertools.pairwise(stamps))
    assert all(np.array_equal(x, TILT) for _, x, _ in held)
    assert rec.origin() >= stamps[-1]  # the clock started from a held sample 0, not before
    # then the LQR caught it: upright (|phi| < 1 degree) over the last second
    last = [x for t, x, _ in rec.samples if t > rec.samples[-1][0] - 1_000_000_000]
    phi = np.abs([to_deviation(x)[2] for x in last])
    assert phi.max() < math.radians(1.0), math.degrees(phi.max())
    first = [x for t, x, _ in rec.samples if t > rec.origin()][:20]
    assert math.degrees(max(abs(to_deviation(x)[2]) for x in first)) > 4.0  # from the tilt
