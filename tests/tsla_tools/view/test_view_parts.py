"""The view's parts without a graph: the drawing rule against hand-derived points, the
buffer, the status board, the controls' checks and requests, the markers, the binding."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from tsla_msgs_py.paramspec import ParamError
from tsla_plant.dynamics import accelerations
from tsla_plant.params import PendulumParams
from tsla_tools.errors import UsageError
from tsla_tools.view.buffer import Sample, StateBuffer
from tsla_tools.view.controls import (
    ControlResult,
    knock_params,
    knock_sign,
    noise_params,
    parse_number,
)
from tsla_tools.view.geometry import CartPoleGeometry, angle_from_points, pose
from tsla_tools.view.markers import marker_array
from tsla_tools.view.page import Frame, message_html, state_html
from tsla_tools.view.server import Binding, check_bind
from tsla_tools.view.spec import VIEW_SPEC
from tsla_tools.view.status import LoopStatus, StatusBoard

G = CartPoleGeometry(pole_length=0.3)


# ---------------------------------------------------------------------------- geometry
@pytest.mark.parametrize(("theta", "com", "tip"), [
    (math.pi, (0.1, 0.08 + 0.3), (0.1, 0.08 + 0.6)),  # upright
    (0.0, (0.1, 0.08 - 0.3), (0.1, 0.08 - 0.6)),  # hanging
    (math.pi / 2, (0.1 + 0.3, 0.08), (0.1 + 0.6, 0.08)),  # horizontal, towards +x
    (3 * math.pi / 2, (0.1 - 0.3, 0.08), (0.1 - 0.6, 0.08)),
])
def test_pose_by_hand(theta: float, com: tuple[float, float], tip: tuple[float, float]
                      ) -> None:
    p = pose(G, 0.1, theta)
    assert p.hinge == (0.1, 0.0, 0.08)
    assert p.com[0] == pytest.approx(com[0]) and p.com[2] == pytest.approx(com[1])
    assert p.tip[0] == pytest.approx(tip[0]) and p.tip[2] == pytest.approx(tip[1])
    # the quaternion turns +z onto hinge -> tip
    w, x, y, z = p.wxyz()
    axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    rod = np.subtract(p.tip, p.hinge) / G.rod_length
    np.testing.assert_allclose(axis, rod, atol=1e-12)


def test_positive_phi_leans_towards_minus_x_as_the_dynamics_say() -> None:
    """A hinge torque tau > 0 increases theta (the dynamics' sign); near upright that
    moves the centre of mass towards -x, which the drawing and the knock direction use."""
    p = PendulumParams()
    _, thetadd = accelerations(p, 0.0, math.pi, 0.0, force=0.0, torque=1.0)
    assert thetadd > 0
    tilted = pose(G, 0.0, math.pi + 0.1)
    assert tilted.com[0] < 0 and tilted.phi == pytest.approx(0.1)
    assert knock_sign("pole", "+x") == -1.0 and knock_sign("cart", "+x") == 1.0
    assert angle_from_points((tilted.hinge[0], tilted.hinge[2]),
                             (tilted.tip[0], tilted.tip[2])) == pytest.approx(0.1)


def test_geometry_checks_and_track() -> None:
    with pytest.raises(ValueError, match="pole_length"):
        CartPoleGeometry(pole_length=0.0)
    with pytest.raises(ValueError, match="track_limit"):
        CartPoleGeometry(track_limit=-1.0)
    stops = CartPoleGeometry(track_limit=0.5)
    assert stops.track_half == pytest.approx(0.6) and stops.track_centre(7.0) == 0.0
    free = CartPoleGeometry(track_length=1.0)
    assert [free.track_centre(x) for x in (0.4, 0.99, 1.01, -3.2)] == [0.0, 0.0, 2.0, -4.0]
    assert CartPoleGeometry.from_dict(stops.to_dict()) == stops


# ---------------------------------------------------------------------------- buffer
def _sample(k: int, phi: float = 0.0) -> Sample:
    return Sample(k * 1_000_000, 0.001 * k, 0.0, math.pi + phi, 0.0, float(k))


def test_buffer_keeps_the_window_and_thins() -> None:
    buf = StateBuffer(window=1.0, capacity=5000)
    assert buf.latest() is None and math.isinf(buf.age(0.0))
    for k in range(3000):  # 3 s at 1 kHz
        buf.push(_sample(k), received=10.0 + k * 1e-3)
    assert buf.latest() == _sample(2999) and buf.age(13.5) == pytest.approx(0.501)
    s = buf.series(max_points=100)
    assert len(s) <= 100 and s.t[-1] == pytest.approx(2.999)
    assert s.t[0] >= 2.999 - 1.0 and s.t[0] <= 2.999 - 1.0 + 0.011
    np.testing.assert_allclose(s.force, s.t * 1000.0)
    buf.push(_sample(10), received=20.0)  # time went back: a replay looped
    assert len(buf.series()) == 1 and buf.restarts == 1
    assert Sample.from_dict(_sample(3).to_dict()) == _sample(3)


# ---------------------------------------------------------------------------- status
def test_status_board_reads_the_plant_and_mux_keys() -> None:
    board = StatusBoard()
    board.on_status("tsla/plant", 0, "running", {
        "rate_hz_achieved": "199.8", "rate_hz_target": "200.0", "latency_ms_median": "0.41",
        "latency_ms_p99": "1.9", "mode": "realtime"})
    board.on_status("tsla/mux", 1, "lqr drives", {"active": "pid", "selected": "lqr",
                                                  "fallback_engaged": "True"})
    board.on_status("other", 0, "", {"active": "x"})
    s = board.snapshot()
    assert (s.rate_hz, s.latency_median_ms, s.latency_p99_ms) == (199.8, 0.41, 1.9)
    assert (s.active, s.selected, s.fallback_engaged, s.plant_level) == (
        "pid", "lqr", True, "OK")
    assert 'data-active="pid"' in s.html() and "fallback engaged" in s.html()
    board.on_active("pid")
    assert board.snapshot().selected == "pid"
    assert LoopStatus.from_dict(s.to_dict()) == s


# ---------------------------------------------------------------------------- controls
def test_controls_check_before_sending() -> None:
    assert knock_params("0.5", "0.1", "pole", "+x") == [
        ("impulse.magnitude", -0.5), ("impulse.width", 0.1), ("impulse.target", "pole")]
    assert knock_params("2", "0.2", "cart", "-x")[0] == ("impulse.magnitude", -2.0)
    for bad in ("-1", "abc", "nan", "inf", ""):
        with pytest.raises(UsageError, match="magnitude"):
            knock_params(bad, "0.1", "pole", "+x")
    # the width's rule is the disturbance node's: the page only needs a number
    assert knock_params("1", "0", "pole", "+x")[1] == ("impulse.width", 0.0)
    with pytest.raises(UsageError, match="target"):
        knock_params("1", "0.1", "hinge", "+x")
    on = dict(noise_params(True, "1e-4", "0.01", "pole"))
    assert on == {"noise.power": 1e-4, "noise.ts": 0.01, "noise.target": "pole",
                  "noise.stop": math.inf, "noise.start": -1.0, "noise.enabled": True}
    assert noise_params(False) == [("noise.enabled", False)]
    with pytest.raises(UsageError, match="Ts"):
        noise_params(True, "1e-4", "0", "pole")
    assert parse_number(" 3 ", "v") == 3.0
    r = ControlResult(False, "knock", "x <b>")
    assert ControlResult.from_dict(r.to_dict()) == r
    assert "x &lt;b&gt;" in message_html(r, 4) and 'data-seq="4"' in message_html(r, 4)


def test_state_html_says_no_data() -> None:
    assert 'data-stale="1"' in state_html(Frame(0, None, None, math.inf, True), G)
    s = _sample(5, phi=0.2)
    text = state_html(Frame(3, s, None, 2.0, True), G)
    assert "no data" in text and f'data-phi="{s.phi!r}"' in text
    assert "no data" not in state_html(Frame(3, s, None, 0.1, False), G)


# ---------------------------------------------------------------------------- markers
def test_markers_of_a_sample() -> None:
    s = Sample(1_500_000_000, 0.2, 0.0, math.pi + 0.3, 0.0, 10.0)
    geom = CartPoleGeometry(pole_length=0.3, track_limit=0.5)
    array = marker_array(geom, s, None, frame_id="map", force_scale=0.02)
    by = {(m.ns, m.id): m for m in array.markers}
    assert {m.header.frame_id for m in array.markers} == {"map"}
    assert {(m.header.stamp.sec, m.header.stamp.nanosec) for m in array.markers} == {
        (1, 500_000_000)}
    pole = by[("pole", 0)]
    assert pole.type == Marker.CYLINDER and pole.scale.z == pytest.approx(0.6)
    assert pole.pose.position.x == pytest.approx(0.2 + 0.3 * math.sin(math.pi + 0.3))
    arrow = by[("force", 0)]
    assert arrow.action == Marker.ADD
    assert arrow.points[1].x - arrow.points[0].x == pytest.approx(10.0 * 0.02)
    assert by[("stops", 1)].action == Marker.ADD
    assert by[("stops", 1)].pose.position.x == pytest.approx(0.5 + 0.1)
    assert by[("true_pole", 0)].action == Marker.DELETE
    ghost = marker_array(geom, s, Sample(s.stamp_ns, 0.25, 0.0, math.pi, 0.0, 0.0))
    assert {(m.ns, m.action) for m in ghost.markers} >= {("true_pole", Marker.ADD)}
    free = marker_array(CartPoleGeometry(), Sample(0, 0.0, 0.0, math.pi, 0.0, 0.0))
    by = {(m.ns, m.id): m for m in free.markers}
    assert by[("stops", 0)].action == Marker.DELETE and by[("force", 0)].action == \
        Marker.DELETE


# ---------------------------------------------------------------------------- binding, spec
def test_binding_and_spec() -> None:
    assert check_bind("127.0.0.1") is True
    assert check_bind("0.0.0.0") is False
    with pytest.raises(UsageError, match=r"bind='no such host\.invalid'"):
        check_bind("no such host.invalid")
    with pytest.raises(UsageError, match="cannot listen"):
        check_bind("192.0.2.1")  # TEST-NET-1: not an address of this machine
    text = Binding("127.0.0.1", 8081, 8080, True).describe()
    assert "http://127.0.0.1:8081/" in text and "port 8080 was taken" in text
    assert "this machine only" in text
    assert "no authentication" in Binding("0.0.0.0", 8080, 8080, False).describe()
    assert VIEW_SPEC.validate({})["bind"] == "127.0.0.1"
    with pytest.raises(ParamError, match="port"):
        VIEW_SPEC.validate({"port": 70000})


def test_cli_lists_view_and_animate_without_importing_them() -> None:
    code = ("import sys; from tsla_tools.cli.main import main; main(['--help'])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert "view" in proc.stdout and "animate" in proc.stdout
    code = ("import sys, tsla_tools.cli.view; "
            "bad = [m for m in ('rclpy', 'viser', 'matplotlib', 'numpy') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_page_and_the_drawing_import_no_ros() -> None:
    """Only the node, the markers and the service calls touch ROS (rule 1)."""
    code = ("import sys; import tsla_tools.view.geometry, tsla_tools.view.buffer, "
            "tsla_tools.view.controls, tsla_tools.view.status, tsla_tools.view.page, "
            "tsla_tools.view.server, tsla_tools.view.spec, tsla_tools.view.animate; "
            "bad = [m for m in sys.modules if m.startswith(('rclpy', 'sensor_msgs'))]; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
