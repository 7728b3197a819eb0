"""The report's figures: the panels each figure holds, the amplifier voltage against the
plant's own, the saturated spans, the nearly-coinciding pairs and the zoom window.

The runs are synthetic :class:`Run` arrays, and for the voltage the plant's simulator
(:class:`tsla_plant.simulator.PlantSim`, the code path of the plant node) run tick by tick.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_tools.analysis.bag_metrics import Disturbance, Run
from tsla_tools.analysis.metrics import measure
from tsla_tools.analysis.records import MetricOptions, ResponseMetrics
from tsla_tools.report import figures, panels, zoom

RATE = 200.0
N = 1000  # 5 s
T_ON = 1.0


def _run(scale: float = 1.0, *, measured: bool = False, cmd: bool = False,
         diverge: bool = False) -> Run:
    """A damped knock on φ after T_ON, a force law on it, a short impulse disturbance."""
    t = np.arange(N) / RATE
    tau = np.clip(t - T_ON, 0.0, None)
    phi = np.where(t >= T_ON, math.radians(2.0 * scale) * np.exp(-2.0 * tau)
                   * np.sin(8.0 * tau), 0.0)
    if diverge:
        phi = np.where(t >= T_ON, math.radians(1.0) * (np.exp(3.0 * tau) - 1.0), 0.0)
    x = 0.2 * phi
    states = np.column_stack([x, np.gradient(x, t), phi + math.pi, np.gradient(phi, t)])
    dev = states.copy()
    dev[:, 2] = np.mod(states[:, 2], 2 * math.pi) - math.pi
    u = 30.0 * phi
    effort = np.concatenate([[0.0], u[:-1]])
    dist = Disturbance(t.copy(), np.zeros(N), np.where((t >= T_ON) & (t < T_ON + 0.1),
                                                       0.01, 0.0))
    meas = None
    if measured:
        meas = states.copy()
        meas[:, 2] = math.pi + np.round(phi / (2 * math.pi / 4096)) * (2 * math.pi / 4096)
    return Run(path=Path("synthetic"), t=t, states=states, dev=dev, effort=effort,
               u_applied=np.append(effort[1:], effort[-1]), u_cmd=u.copy() if cmd else None,
               disturbance=dist, state_source="true_state" if measured else "joint_states",
               measured=meas)


def _metrics(run: Run) -> ResponseMetrics:
    return measure(MetricOptions(), run.t, run.dev, run.u_applied, T_ON)


def _ylabels(fig: object) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]  # type: ignore[attr-defined]


def test_overlay_has_state_force_and_difference_panels_when_lines_coincide(
        tmp_path: Path) -> None:
    runs = {"lqr": _run(1.0), "anfis": _run(1.01)}  # TS-LA 1 % above LQR
    fig = figures.draw_runs(runs, "t", T_ON)
    labels = _ylabels(fig)
    assert len(fig.axes) == 6
    assert labels[4] == "force on the cart u [N]"
    assert labels[5].startswith("Δφ = TS-LA − LQR")
    png = figures.plot_overlay(runs, tmp_path / "o.png", "t", T_ON)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_difference_panel_when_the_lines_are_apart() -> None:
    fig = figures.draw_runs({"lqr": _run(1.0), "anfis": _run(1.3)}, "t", T_ON)
    assert len(fig.axes) == 5


def test_dc_motor_adds_the_voltage_panel_with_its_limits() -> None:
    act = ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=0.5)
    fig = figures.draw_runs({"lqr": _run(3.0, cmd=True)}, "t", T_ON, actuator=act)
    assert len(fig.axes) == 6
    volt = fig.axes[5]
    assert volt.get_ylabel().startswith("amplifier V [V]")
    levels = sorted({float(line.get_ydata()[0]) for line in volt.get_lines()
                     if len(set(np.asarray(line.get_ydata(), dtype=float))) == 1})
    assert -0.5 in levels and 0.5 in levels  # ±v_max
    shaded = [p for p in volt.patches]
    assert shaded, "a saturated span is shaded"
    force = fig.axes[4]
    assert any("command" in str(line.get_label()) for line in force.get_lines())


def test_settling_band_and_time_are_drawn_on_the_phi_panel() -> None:
    run = _run()
    m = _metrics(run)
    fig = figures.draw_runs({"lqr": run}, "t", T_ON, bands={"lqr": m})
    phi_ax = fig.axes[2]
    assert phi_ax.collections, "the band is a filled area"
    band = phi_ax.collections[0].get_paths()[0].vertices[:, 1]
    assert max(band) == pytest.approx(m.phi_band_deg)
    xs = [float(line.get_xdata()[0]) for line in phi_ax.get_lines()
          if len(set(np.asarray(line.get_xdata(), dtype=float))) == 1]
    assert any(x == pytest.approx(T_ON + m.settling_time_s) for x in xs)


def test_a_diverged_run_gets_no_band() -> None:
    runs = {"lqr": _run(), "pi": _run(diverge=True)}
    bands = {c: _metrics(r) for c, r in runs.items()}
    fig = figures.draw_runs(runs, "t", T_ON, bands=bands)
    assert len(fig.axes[2].collections) == 1  # LQR's only


def test_measured_state_is_drawn_beside_the_true_state() -> None:
    fig = figures.draw_runs({"lqr": _run(measured=True)}, "t", T_ON)
    labels = [str(line.get_label()) for line in fig.axes[0].get_lines()]
    assert figures.MEASURED_LABEL in labels and "LQR" in labels
    assert len(fig.axes[2].get_lines()) >= 2


def test_zoom_window_spans_onset_to_settling_plus_margin() -> None:
    run = _run()
    m = _metrics(run)
    win = zoom.window({"lqr": run}, {"lqr": m})
    assert win is not None
    ts = m.settling_time_s
    end = T_ON + ts + max(zoom.MIN_MARGIN_S, zoom.MARGIN_FRACTION * ts)
    assert win == pytest.approx((T_ON - zoom.BEFORE_S, min(end, float(run.t[-1]))))
    fig = figures.draw_runs({"lqr": run}, "t", T_ON, window=win)
    assert fig.axes[-1].get_xlim() == pytest.approx(win)


def test_no_zoom_for_a_disturbance_that_lasts() -> None:
    run = _run()
    assert run.disturbance is not None
    run.disturbance.torque[:] = np.where(run.t >= T_ON, 0.01, 0.0)
    assert zoom.window({"lqr": run}, {"lqr": _metrics(run)}) is None


def test_saturated_spans_by_hand() -> None:
    t = np.arange(6) * 0.1
    v = np.array([0.0, 10.0, 10.0, 3.0, -10.0, 0.0])
    assert panels.saturated_spans(t, v, 10.0) == [(0.1, pytest.approx(0.3)),
                                                   (pytest.approx(0.4), 0.5)]


@pytest.mark.parametrize("delay", [0, 1])
def test_amplifier_voltage_equals_the_plants_own(delay: int) -> None:
    """The voltage recomputed from the bag's command and true cart velocity equals the
    voltage the plant's simulator held over each tick (``TickResult.voltage``), with the
    DAC, saturation and a command delay."""
    from tsla_plant.simulator import PlantSim

    act = ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=5.0, dac_bits=12)
    sim = PlantSim(actuator=act, rate_hz=RATE, initial_state=(0.0, 0.0, math.pi + 0.05, 0.0))
    rng = np.random.default_rng(3)
    cmds = 6.0 * rng.standard_normal(80)
    queue = [0.0] * delay
    states, volts, effort = [sim.state], [], [0.0]
    for c in cmds:
        queue.append(float(c))
        res = sim.tick(queue.pop(0))
        volts.append(res.voltage)
        effort.append(res.applied_force)
        states.append(sim.state)
    st = np.array(states)
    n = st.shape[0]
    u_cmd = np.append(cmds, cmds[-1])
    run = Run(path=Path("sim"), t=np.arange(n) / RATE, states=st, dev=st.copy(),
              effort=np.array(effort), u_applied=np.append(effort[1:], effort[-1]),
              u_cmd=u_cmd)
    got, how = panels.amplifier_voltage(run, act, delay)
    assert how == "command"
    assert np.array_equal(got[:-1], np.array(volts))
    assert np.any(np.abs(got) == act.v_max)  # some ticks saturate
    est, how = panels.amplifier_voltage(
        Run(path=Path("sim"), t=run.t, states=st, dev=st.copy(), effort=run.effort,
            u_applied=run.u_applied), act, delay)
    assert how == "applied force"
    # from the applied force: within a DAC step or two of the held voltage
    assert np.max(np.abs(est[:-1] - np.array(volts))) < 0.1
