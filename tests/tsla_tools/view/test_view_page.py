"""The live page in real headless Chromium draws what joint_states says.

A lockstep graph is paced by this test (it stands in for the disturbance node), so the
plant holds each frame as long as the test looks at it: the page's drawn values
(``#tsla-view``) are compared with the samples this test received itself, and the pole's
angle is measured on the screenshots (red pixels; the camera looks at the pendulum's
plane, so angles are not distorted).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from graph import Pacer, Recorder
from helpers import stop
from PIL import Image
from playwright.sync_api import TimeoutError as PageTimeout
from sensor_msgs.msg import JointState
from viewkit import (
    SCENE_CLIP,
    browser,
    need_chromium,
    pole_angle,
    settle,
    start_view,
    view_state,
    wait_attr,
)

from tsla_msgs_py.convert import state_to_joint_state
from tsla_msgs_py.qos import STATE_QOS
from tsla_plant.dynamics import to_deviation
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PHI0 = 0.3  # rad: the LQR swings it through about -9 deg at 0.25 s
TILT = [0.0, 0.0, math.pi + PHI0, 0.0]
TRUTH = (0.01, 0.0, math.pi + PHI0 - 0.1, 0.0)  # a ghost 0.1 rad off the measurement
ANGLE_TOL = math.radians(1.5)


def _frame(page, rec: Recorder, stamp: int, path) -> tuple[dict[str, str], float, float]:
    """Wait until the page draws the sample ``stamp``; screenshot it; return the DOM
    values, the received phi of that sample and the phi measured on the screenshot."""
    wait_attr(page, "#tsla-view", f"e.dataset.stampNs === '{stamp}'")
    settle(page)  # the scene has rendered that pose
    page.screenshot(path=str(path), clip=SCENE_CLIP, timeout=180_000)
    drawn = view_state(page)
    assert drawn["stampNs"] == str(stamp), "the page moved on while the plant was held"
    received = next(s for t, s, _ in rec.samples if t == stamp)
    assert float(drawn["theta"]) == received[2] and float(drawn["x"]) == received[0]
    return drawn, float(to_deviation(received)[2]), pole_angle(path)


def test_drawn_pole_follows_joint_states(ros_node, tmp_path) -> None:
    need_chromium()
    view, url = start_view(tmp_path / "view.log", {"stale_after": 600.0})
    rec, pacer = Recorder(ros_node), Pacer(ros_node)
    # joint_states subscribers: lqr, mux, this test's recorder and pacer, the view
    plant = {"initial_state": TILT, "min_subscribers": 5, "sync_disturbance": True,
             "lockstep_timeout": 600.0}
    spec = GraphSpec(mode="lockstep", controllers=["lqr"], active="lqr", disturbance=False,
                     node_params={"plant": plant}, log_dir=str(tmp_path / "logs"))
    try:
        with Graph(spec) as graph, browser() as (page, outside):
            page.goto(url)
            deadline = time.monotonic() + 90
            while not rec.samples and time.monotonic() < deadline:
                rec.spin_until(lambda: bool(rec.samples), 0.5)
                graph.check_alive()  # a node that died says why
            assert rec.samples, "no sample 0"
            stamp_a = rec.samples[0][0]  # held: nobody has answered its disturbance yet
            # the exact state of a hardware profile, as the plant would publish it: a ghost
            true_pub = ros_node.create_publisher(JointState, "true_state", STATE_QOS)
            assert rec.spin_until(lambda: true_pub.get_subscription_count() > 0, 30)
            # the publisher may see the view's subscription before the view has matched the
            # publisher (discovery is not symmetric), so a single message can be lost:
            # publish until it is drawn, as a plant would every tick
            deadline = time.monotonic() + 60
            while True:
                true_pub.publish(state_to_joint_state(TRUTH, stamp_a, 0.0))
                try:
                    wait_attr(page, "#tsla-view", "e.dataset.truePhi !== undefined", 1.0)
                    break
                except PageTimeout:
                    assert time.monotonic() < deadline, "the page never drew true_state"
            drawn_a, phi_a, seen_a = _frame(page, rec, stamp_a, tmp_path / "frame_a.png")
            assert float(drawn_a["truePhi"]) == pytest.approx(TRUTH[2] - math.pi, abs=1e-12)

            deadline = time.monotonic() + 120
            while rec.sim_time() < 0.25 and time.monotonic() < deadline:
                pacer.release()
                rec.spin_until(lambda: False, 0.01)
                graph.check_alive()
            assert rec.sim_time() >= 0.25
            rec.spin_until(lambda: False, 0.2)  # nothing else comes: the plant is held
            stamp_b = rec.samples[-1][0]
            drawn_b, phi_b, seen_b = _frame(page, rec, stamp_b, tmp_path / "frame_b.png")
            assert outside == [], f"the page fetched from elsewhere: {outside}"
    finally:
        stop(view)

    assert phi_a == pytest.approx(PHI0, abs=1e-9)
    assert phi_b < -math.radians(5)  # the LQR swung it past upright
    for drawn, phi, seen in ((drawn_a, phi_a, seen_a), (drawn_b, phi_b, seen_b)):
        assert float(drawn["phi"]) == pytest.approx(phi, abs=1e-12)
        assert seen == pytest.approx(phi, abs=ANGLE_TOL)  # what the screen shows
    a = np.asarray(Image.open(tmp_path / "frame_a.png").convert("L"), dtype=float)
    b = np.asarray(Image.open(tmp_path / "frame_b.png").convert("L"), dtype=float)
    assert np.mean(np.abs(a - b) > 30) > 0.001  # the two screenshots differ visibly
    assert (tmp_path / "frame_a.png").stat().st_size > 0
