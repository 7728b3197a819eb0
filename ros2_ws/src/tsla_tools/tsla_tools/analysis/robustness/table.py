"""The study as Markdown: one row per case, one column per controller, with the definitions."""

from __future__ import annotations

import math

from tsla_plant.actuator import ActuatorParams
from tsla_tools.analysis.records import DEFINITIONS
from tsla_tools.analysis.robustness.results import ERROR, RunResult, StudyResult
from tsla_tools.report.fmt import degrees, seconds

_IP02 = ActuatorParams()

STUDY_NOTES: tuple[str, ...] = (
    "Controllers are designed/trained on the NOMINAL plant; only the plant (or the loop: "
    "sensors, delay) is perturbed.",
    "Pendulum = uniform rod: I = m l^2 / 3 (0.006 kg m^2 nominal); a mass factor k_m and a "
    "length factor k_l scale I by k_m k_l^2 (cases built with rod_inertia=False keep I; "
    "each case's description says which).",
    "Friction cases scale the cart's viscous coefficient b only.",
    f"dc_motor = Quanser IP02 model (Rm {_IP02.motor_resistance:g} ohm, Kt = Km = "
    f"{_IP02.torque_constant:g}, Kg {_IP02.gear_ratio:g}, r_mp {_IP02.pinion_radius:g} m, "
    "back-EMF compensation on), force command -> voltage saturated at +-v_max.",
    "Delay cases: the command computed at t_k is applied d ticks later (5 ms per tick at "
    "200 Hz), the plant node's delay.command_ticks.",
    "Sensor cases: what the controller measures changes (encoder counts, position noise, "
    "filtered-differentiator velocities); the verdicts and metrics use the true state.",
    "ip02: the whole hardware profile of tsla_plant.hardware (sensors, DC motor behind a "
    "DAC, command delay, dry friction).",
    "verdict: first failure wins: 'diverged' if |phi| > 90 deg before any trip, "
    "'tripped' if the cart passed the track limit first, else 'stable'.",
    "pole verdict: the same run on an unlimited track (does the pole alone stay up?).",
)
"""The study's modelling choices, printed with every table."""


def cell_text(run: RunResult, markdown: bool = True) -> str:
    """Short description of one run: verdict + settling time / peak (or failure time)."""
    m, pm = run.metrics, run.pole_metrics
    sep = ", " if markdown else "\n"
    if run.verdict == ERROR or m is None:
        return "error" + (f" ({run.error})" if markdown and run.error else "")
    peak = degrees(m.peak_phi_deg)
    if run.verdict == "stable":
        return f"stable{sep}Ts {seconds(m.settling_time_s)}{sep}{peak}"
    if run.verdict == "tripped":
        pole = (f"pole ok, Ts {seconds(pm.settling_time_s)}"
                if run.pole_verdict == "stable" and pm is not None
                else f"pole {run.pole_verdict}")
        return f"tripped @ {seconds(run.failure_time_s)}, peak {peak}{sep}({pole})"
    return f"diverged @ {seconds(run.failure_time_s)}"


def impulse_text(result: StudyResult) -> str:
    """``0.3 N m × 0.1 s on the pole``."""
    imp = result.impulse
    return f"{imp.magnitude:g} {imp.unit} × {imp.width:g} s on the {imp.target}"


def track_text(result: StudyResult, none: str = "none") -> str:
    """``±1 m`` (or ``none``)."""
    return f"±{result.track_limit:g} m" if math.isfinite(result.track_limit) else none


def study_table_markdown(result: StudyResult) -> str:
    """Markdown table (rows = cases, columns = controllers) with the study's definitions."""
    res = result
    head = "| case | " + " | ".join(res.controllers) + " |"
    rule = "|---|" + "---|" * len(res.controllers)
    rows = []
    for case in res.cases:
        cells = []
        for ctrl in res.controllers:
            try:
                cells.append(cell_text(res.run(case.name, ctrl)))
            except KeyError:
                cells.append("–")
        rows.append(f"| {case.name} | " + " | ".join(cells) + " |")
    lines = [head, rule, *rows, "",
             f"Impulse: {impulse_text(res)} at t = {res.impulse.time:g} s; run "
             f"{res.duration:g} s at {res.rate_hz:g} Hz ({res.substeps} RK4 sub-steps) from "
             f"upright at rest; track limit {track_text(res)}; study wall time "
             f"{res.elapsed_s:.1f} s.", "",
             "Cases:", ""]
    lines += [f"- `{c.name}`: {c.description}" for c in res.cases]
    lines += ["", "Definitions:", ""]
    lines += [f"- {n}" for n in STUDY_NOTES]
    lines += [f"- Ts: {DEFINITIONS['settling_time_s']} (band: {DEFINITIONS['phi_band_deg']})",
              f"- peak: {DEFINITIONS['peak_phi_deg']}"]
    return "\n".join(lines) + "\n"
