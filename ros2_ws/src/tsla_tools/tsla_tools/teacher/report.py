"""The Markdown of the teacher study: tables and a section for the experiment report.

:func:`section` returns a self-contained section (heading level 2) that the lead embeds in
``results/report.md``; figure paths are given relative to the report. Every sentence
with a number is computed from the :class:`~tsla_tools.teacher.records.StudyRecord`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from tsla_controllers import registry
from tsla_tools.teacher.checks import STUDENT
from tsla_tools.teacher.records import ControllerResult, StudyRecord, TeacherResult
from tsla_tools.teacher.scenario import DEFAULT_TEACHER


def label(name: str, teacher: str) -> str:
    """A controller's name in the tables: its registry display name; the student's says
    what it was trained on."""
    return f"ANFIS ({registry.display(teacher)}-trained)" if name == STUDENT else \
        registry.display(name)


def baseline(t: TeacherResult) -> ControllerResult:
    """The first compared controller (neither the teacher nor the student), else the
    teacher."""
    return next((r for r in t.controllers if r.controller not in (t.teacher, STUDENT)),
                t.result(t.teacher))


def _words(n: int) -> str:
    return {2: "two", 3: "three", 4: "four", 5: "five"}.get(n, str(n))


def _and(listing: str) -> str:
    """``a, b, c`` as ``a, b and the c`` (the last one is the ANFIS student)."""
    head, _, last = listing.rpartition(", ")
    return f"{head} and the {last}" if head else f"the {last}"


def _description(name: str) -> str:
    return registry.get(name).description if registry.known(name) else name


def _num(v: float, fmt: str = ".3g") -> str:
    if math.isinf(v):
        return "∞ (not recovered)"
    if math.isnan(v):
        return "–"
    return format(v, fmt)


def _us(s: float) -> str:
    """A time for the table (µs column; ``ms`` spelled out above 1 ms)."""
    return f"{1e6 * s:.0f}" if s < 1e-3 else f"{1e3 * s:.2f} ms"


def _dur(s: float) -> str:
    """A time for prose, with its unit."""
    return f"{1e6 * s:.0f} µs" if s < 1e-3 else f"{1e3 * s:.2f} ms"


def comparison_table(record: StudyRecord) -> str:
    """One row per actuator limit and controller."""
    rows = ["| amplifier | controller | region φ₀ [deg] | region x₀ [m] | largest knock "
            "[N m] | J (φ₀ case) | J (knock case) | compute p50 / p99 [µs] | 1 kHz realtime |",
            "|---|---|---|---|---|---|---|---|---|"]
    for t in record.teachers:
        for r in t.controllers:
            c = r.compute
            rt = "yes" if r.realtime_at(1000.0) else "**no**"
            fb = f" ({r.fallbacks} LQR fallbacks)" if r.fallbacks else ""
            rows.append(
                f"| ±{t.v_max:g} V | {label(r.controller, t.teacher)}{fb} | "
                f"{math.degrees(r.roa_phi):.1f} | {r.roa_x:.3f} | {r.max_knock:.3f} | "
                f"{_num(r.cost_initial)} | {_num(r.cost_knock)} | "
                f"{_us(c.median_s)} / {_us(c.p99_s)} | {rt} |")
    return "\n".join(rows)


def student_table(record: StudyRecord) -> str:
    """The students: structure, errors, and the coverage of their data."""
    rows = ["| amplifier | rules | pairs (train / check / held-out) | RMSE train / check "
            "[N] | held-out RMSE / max [N] | force range [N] | φ range [deg] | x range [m] | "
            f"on the voltage limit | {_teacher_display(record)} ≠ saturated LQR |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for t in record.teachers:
        s, cov = t.student, t.coverage
        phi = next(r for r in cov.inputs if r.name == "phi")
        x = next(r for r in cov.inputs if r.name == "x")
        rows.append(
            f"| ±{t.v_max:g} V | {s.rules} ({s.n_mfs} MFs/input) | {s.n_train} / {s.n_check}"
            f" / {s.heldout_samples} | {s.train_rmse:.3f} / {s.check_rmse:.3f} | "
            f"{s.heldout_rmse:.3f} / {s.heldout_max:.2f} | [{s.force_range[0]:.1f}, "
            f"{s.force_range[1]:.1f}] | [{math.degrees(phi.min):.1f}, "
            f"{math.degrees(phi.max):.1f}] | [{x.min:.3f}, {x.max:.3f}] | "
            f"{100 * cov.saturated_fraction:.1f} % | {100 * cov.outside_lqr_fraction:.1f} % |")
    return "\n".join(rows)


def _teacher_display(record: StudyRecord) -> str:
    teachers = list(dict.fromkeys(t.teacher for t in record.teachers))
    return registry.display(teachers[0]) if len(teachers) == 1 else "teacher"


def _pct(a: float, b: float) -> str:
    return f"{100.0 * a / b:.0f} %" if b > 0 else "–"


def _why(t: TeacherResult, mpc: ControllerResult, ann: ControllerResult,
         short: list[str]) -> list[str]:
    """Reasons the student falls short on the ``short`` measures, from the numbers."""
    out = []
    T = registry.display(t.teacher)
    cov = t.coverage
    phi = next(r for r in cov.inputs if r.name == "phi")
    x = next(r for r in cov.inputs if r.name == "x")
    if "φ" in short and mpc.roa_phi > max(abs(phi.min), abs(phi.max)):
        out.append(f"coverage: {T}'s φ region ({math.degrees(mpc.roa_phi):.1f}°) extends "
                   f"beyond the largest |φ| in the training pairs "
                   f"({math.degrees(max(abs(phi.min), abs(phi.max))):.1f}°), where the "
                   "ANFIS extrapolates its outer rules linearly")
    if "x" in short and mpc.roa_x > max(abs(x.min), abs(x.max)):
        out.append(f"coverage: {T}'s x region ({mpc.roa_x:.3f} m) extends beyond the "
                   f"training data's |x| ({max(abs(x.min), abs(x.max)):.3f} m)")
    span = t.student.force_range[1] - t.student.force_range[0]
    out.append(f"approximation: on held-out episodes the ANFIS misses the {T} by "
               f"{t.student.heldout_rmse:.3f} N RMSE ({_pct(t.student.heldout_rmse, span)} "
               f"of the force range) and by up to {t.student.heldout_max:.2f} N; "
               f"{t.student.rules} smooth rules ({t.student.n_mfs} bell MFs per input on a "
               f"grid) round off the {T}'s kinks where constraints become active, and it "
               "is exactly there, on the saturated arcs near the boundary, that a small "
               "force error decides between recovery and a fall")
    return out


def findings(record: StudyRecord) -> list[str]:
    """Bullet points of the comparison, one per actuator limit (plus speed)."""
    out = []
    for t in record.teachers:
        lqr, mpc = baseline(t), t.result(t.teacher)
        T, B = registry.display(t.teacher), registry.display(lqr.controller)
        cov = t.coverage
        warn = (f" **Stage-1 episodes {', '.join(t.fallen)} fell or left the track; their "
                "pairs are in the training data.**" if t.fallen else "")
        check = (f" The graph-recorded bags equal the offline loop to "
                 f"{t.graph_check:.1e} (first episode, every state and command)."
                 if t.graph_check is not None else "")
        foresees = (": it is the saturated LQR except where it foresees a constraint"
                    if t.teacher == DEFAULT_TEACHER else "")
        text = (f"**±{t.v_max:g} V.**{warn}{check} On the stage-1 pairs the {T}'s command is "
                f"on the voltage limit {100 * cov.saturated_fraction:.1f} % of the time and "
                f"differs from the saturated discrete LQR's by more than 0.1 N on "
                f"{100 * cov.outside_lqr_fraction:.1f} %{foresees}. {T} recovers φ₀ up to "
                f"{math.degrees(mpc.roa_phi):.1f}° ({B} {math.degrees(lqr.roa_phi):.1f}°), "
                f"x₀ up to {mpc.roa_x:.3f} m ({B} {lqr.roa_x:.3f} m) and knocks up to "
                f"{mpc.max_knock:.3f} N m ({B} {lqr.max_knock:.3f} N m).")
        try:
            ann = t.result(STUDENT)
        except KeyError:
            out.append(text)
            continue
        text += (f" The ANFIS trained on it reaches {math.degrees(ann.roa_phi):.1f}° "
                 f"({_pct(ann.roa_phi, mpc.roa_phi)} of {T}'s), {ann.roa_x:.3f} m "
                 f"({_pct(ann.roa_x, mpc.roa_x)}) and {ann.max_knock:.3f} N m "
                 f"({_pct(ann.max_knock, mpc.max_knock)}).")
        bound = record.track_limit - record.track_margin
        if (t.teacher == DEFAULT_TEACHER and math.isfinite(bound)
                and abs(mpc.roa_x - bound) < 0.01 * bound):
            text += (f" Along x the {T}'s region is its own QP bound |x| ≤ {bound:g} m "
                     "(track limit minus margin): a start beyond it is infeasible at once")
            text += (", which the ANFIS, not knowing the bound, may exceed." if
                     ann.roa_x > mpc.roa_x else ".")
        short = [n for n, a, b in (("φ", ann.roa_phi, mpc.roa_phi), ("x", ann.roa_x, mpc.roa_x),
                                   ("knock", ann.max_knock, mpc.max_knock)) if a < 0.98 * b]
        if short:
            text += " Where it falls short (" + ", ".join(short) + "): " + "; ".join(
                _why(t, mpc, ann, short)) + "."
        out.append(text)
    t0 = record.teachers[0]
    mpc0 = t0.result(t0.teacher)
    T0 = registry.display(t0.teacher)
    ann0 = next((r for r in t0.controllers if r.controller == STUDENT), None)
    if t0.teacher == DEFAULT_TEACHER:
        speed = (f"**Speed.** An OSQP solve of the horizon-{record.horizon} MPC takes "
                 f"{_dur(mpc0.compute.median_s)} (median) and {_dur(mpc0.compute.p99_s)} "
                 f"(p99), max {_dur(mpc0.compute.max_s)}, on the ticks that need one (the "
                 "others are the discrete LQR in closed form)")
    else:
        speed = (f"**Speed.** The {T0} computes a command in {_dur(mpc0.compute.median_s)} "
                 f"(median) and {_dur(mpc0.compute.p99_s)} (p99), max "
                 f"{_dur(mpc0.compute.max_s)}")
    if ann0 is not None:
        speed += (f"; the ANFIS evaluates in {_dur(ann0.compute.median_s)} (median), "
                  f"{_dur(ann0.compute.p99_s)} (p99)")
    speed += (f". Against the 1 ms tick of a 1 kHz loop: {T0} "
              f"{'fits' if mpc0.realtime_at(1000.0) else 'does not fit'} at p99")
    if ann0 is not None:
        speed += f", the ANFIS {'fits' if ann0.realtime_at(1000.0) else 'does not fit'}"
    speed += (f" (1-minute load average {record.load[0]:.1f} at the start of the study, "
              f"{record.load[1]:.1f} at the end, on this shared 2-core machine).")
    if t0.khz is not None:
        preview = record.horizon / record.rate_hz
        speed += (f" Discretised at 1 kHz with the same {preview:g} s preview "
                  f"({round(preview * 1000)} ticks), its median solve on saturating recoveries "
                  f"is {_dur(t0.khz.median_s)} (p90 {_dur(t0.khz.p90_s)})")
        speed += (": more than the 1 ms tick, so the mpc node refuses that configuration in "
                  "realtime mode, and the ANFIS is the way to run this policy at 1 kHz."
                  if t0.khz.median_s > 1e-3 else ": within the 1 ms tick at the median.")
    out.append(speed)
    return out


def section(record: StudyRecord, figures: Mapping[str, str]) -> str:
    """The report section; ``figures`` maps ``comparison``, ``trajectories``, ``coverage``
    (and for the stages ``regions``, ``regions_map``, ``swingup``) to paths relative to the
    report."""
    d = record.definitions
    track = (f"±{record.track_limit:g} m" if math.isfinite(record.track_limit) else "none")
    teachers = list(dict.fromkeys(t.teacher for t in record.teachers))
    names = [r.controller for r in record.teachers[0].controllers]
    compared = ", ".join("ANFIS" if n == STUDENT else registry.display(n) for n in names)
    if teachers == [DEFAULT_TEACHER]:
        title = "## Beyond the paper: MPC as the teacher, ANFIS as its fast stand-in"
        teacher_text = (
            "Here the teacher is nonlinear: a constrained linear "
            "MPC (OSQP) that respects the IP02 amplifier's ±v_max through the back-EMF-"
            "compensated force-to-voltage conversion (|F + d ẋ| ≤ c_F v_max on the predicted "
            f"ẋ) and the track limit ({track}), with horizon {record.horizon} ticks at "
            f"{record.rate_hz:g} Hz ({record.horizon / record.rate_hz:g} s) and the discrete "
            "LQR's Riccati solution as terminal cost (so that without active constraints it "
            "is the discrete LQR exactly).")
    else:
        shown = " / ".join(registry.display(n) for n in teachers)
        title = f"## Beyond the paper: {shown} as the teacher, ANFIS as its fast stand-in"
        teacher_text = "Here the teacher is " + "; ".join(
            f"the registered controller `{n}` ({_description(n)})" for n in teachers) + (
            f", at {record.rate_hz:g} Hz with the track limit {track}.")
    lines = [
        title,
        "",
        "The paper's two stages reduce to an identity (a first-order Sugeno ANFIS represents "
        f"the LQR's linear law exactly). {teacher_text} Stage 1 records it over a designed "
        f"set of initial conditions and knocks ({record.stage1_source}); stage 2 trains an "
        f"ANFIS on those bags; then {_and(compared)} face the same trials under the "
        "`dc_motor` actuator.",
        "",
        comparison_table(record),
        "",
        student_table(record),
        "",
    ]
    lines += [f"- {f}" for f in findings(record)]
    lines += ["", "Definitions:", ""]
    lines += [f"- *{k}*: {v}." for k, v in d.items()]
    lines += [""]
    for key, caption in (("comparison", "Regions of attraction and largest knock"),
                         ("trajectories", "The same hard start under the "
                                          f"{_words(len(names))} controllers"),
                         ("coverage", "What the stage-1 bags cover")):
        if key in figures:
            lines += [f"![{caption}]({figures[key]})", ""]
    if record.stages is not None:
        from tsla_tools.teacher import stage_report

        lines += stage_report.section(record.stages, figures)
    phases = ", ".join(f"{k} {v:.0f} s" for k, v in record.phases.items())
    lines += [f"Wall time of the study: {phases}.", ""]
    return "\n".join(lines)
