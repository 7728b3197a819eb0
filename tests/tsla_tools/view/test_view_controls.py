"""The page's controls drive a running graph, seen in headless Chromium: switch
the controller (read back from the mux with GetParameters), refusals with their reasons,
a knock that shows in joint_states, noise on and off, reset, and "no data" when the plant
stops. Screenshots of each step go to the test's temporary folder.

The graph runs in lockstep: on a loaded machine a realtime loop misses deadlines, and the
test is about the controls, not about timing (the plant waits for each command, so the
loop is the same however slow the machine is).
"""

from __future__ import annotations

import math

import pytest
from graph import Recorder
from helpers import stop
from viewkit import browser, need_chromium, press, start_view, type_into, wait_attr

from tsla_msgs_py.params_client import get_parameters
from tsla_plant.dynamics import to_deviation
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _max_phi(rec: Recorder, start: int = 0) -> float:
    states = [s for _, s, _ in rec.samples[start:]]
    return max((abs(float(to_deviation(s)[2])) for s in states), default=0.0)


def test_controls_drive_the_graph(ros_node, tmp_path) -> None:
    need_chromium()
    view, url = start_view(tmp_path / "view.log")
    # spun in a thread: the test's main thread is busy driving the page
    rec = Recorder(ros_node, background=True)
    # joint_states subscribers: lqr, pid, mux, disturbance, this test's recorder, the view
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "pid"], active="lqr",
                     node_params={"plant": {"min_subscribers": 6}},
                     log_dir=str(tmp_path / "logs"))

    def shot(name: str) -> None:
        page.screenshot(path=str(tmp_path / name), timeout=180_000)

    try:
        with rec, Graph(spec) as graph, browser() as (page, outside):
            page.goto(url)
            wait_attr(page, "#tsla-view", "e.dataset.stale === '0'", timeout=90,
                      alive=graph.check_alive)
            # the loop panel: the plant's rate and latency, the mux's active controller
            wait_attr(page, "#tsla-loop", "Number(e.dataset.rateHz) > 0 && "
                      "Number(e.dataset.latencyMedianMs) > 0 && e.dataset.active === 'lqr'",
                      alive=graph.check_alive)
            shot("01_running.png")

            answer = press(page, "PID")
            assert answer["ok"] == "1", answer
            assert get_parameters(ros_node, "mux", ["active"]) == {"active": "pid"}
            wait_attr(page, "#tsla-loop", "e.dataset.active === 'pid'")

            answer = press(page, "ANFIS")  # not started: the mux refuses, with its reason
            assert answer["ok"] == "0" and "available" in answer["text"], answer
            assert "lqr" in answer["text"] and "pid" in answer["text"]
            assert get_parameters(ros_node, "mux", ["active"]) == {"active": "pid"}

            type_into(page, "magnitude", "-1", "magnitude")
            answer = press(page, "Knock")  # refused on the page
            assert answer["ok"] == "0" and ">= 0" in answer["text"], answer
            type_into(page, "magnitude", "0.5", "magnitude")
            type_into(page, "width [s]", "0", "width")
            answer = press(page, "Knock")  # refused by the disturbance node: its reason
            assert answer["ok"] == "0" and "impulse.width" in answer["text"], answer
            assert "/disturbance refused" in answer["text"]
            type_into(page, "width [s]", "0.1", "width")
            shot("02_refused.png")

            assert rec.spin_until(lambda: len(rec.samples) > 100, 60)
            assert _max_phi(rec) < 1e-9  # upright at rest, nothing has pushed it yet
            n0 = len(rec.samples)
            answer = press(page, "Knock")
            assert answer["ok"] == "1", answer
            assert rec.spin_until(lambda: _max_phi(rec, n0) > math.radians(0.3), 60)
            shot("03_knocked.png")

            answer = press(page, "Noise on")
            assert answer["ok"] == "1", answer
            assert get_parameters(ros_node, "disturbance", ["noise.enabled", "noise.power"]) \
                == {"noise.enabled": True, "noise.power": 1e-4}
            answer = press(page, "Noise off")
            assert answer["ok"] == "1", answer
            assert get_parameters(ros_node, "disturbance", ["noise.enabled"]) == {
                "noise.enabled": False}

            # the PID does not hold x: after the knock the cart drifts off; reset brings it
            # back to initial_state (x = 0)
            assert rec.spin_until(lambda: abs(rec.samples[-1][1][0]) > 0.05, 60)
            n1 = len(rec.samples)
            answer = press(page, "Reset plant")
            assert answer["ok"] == "1" and "initial_state" in answer["text"], answer
            assert rec.spin_until(lambda: any(abs(s[0]) < 1e-3 for _, s, _ in
                                              rec.samples[n1:]), 60)

            graph.kill("plant")  # joint_states stops: the page says so
            wait_attr(page, "#tsla-view", "e.dataset.stale === '1'")
            assert "no data" in page.locator("#tsla-view").inner_text()
            shot("04_no_data.png")
            assert outside == [], f"the page fetched from elsewhere: {outside}"
    finally:
        stop(view)
    for name in ("01_running.png", "02_refused.png", "03_knocked.png", "04_no_data.png"):
        assert (tmp_path / name).stat().st_size > 10_000
