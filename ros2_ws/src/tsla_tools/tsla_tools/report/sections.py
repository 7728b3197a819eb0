"""The report's sections beyond the paper: the tests on other hardware profiles,
the stability-region sweep, the animations, and their conclusions.

Every number is formatted (:mod:`.fmt`) from the :class:`~.metrics_file.ExperimentResult`
that is also written to ``metrics.json``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from tsla_tools.analysis.strict_json import Fields
from tsla_tools.experiment.scenario_parts import RESPONSE
from tsla_tools.report.extras import AnimationEntry, SweepRecord
from tsla_tools.report.figures import FigureSet, label
from tsla_tools.report.fmt import exact, fmt, pct, table
from tsla_tools.report.panels import NEAR_FRACTION
from tsla_tools.report.profiles import CHANGE_DEFINITION, ProfileComparison, ProfileResult
from tsla_tools.report.summary import INF, Aggregate, RunEntry, Summary, order, split_test

if TYPE_CHECKING:
    from tsla_tools.experiment.scenario import Scenario

PROFILE_WHAT = {
    "ip02": ("what a controller on a Quanser IP02 bench sees: the cart and pendulum "
             "encoders (positions in whole counts), velocities from a filtered "
             "differentiator of the counts, the DC motor behind an amplifier limit and a "
             "DAC, one sample of computational delay, and dry friction of the cart "
             "(assumed values, see `tsla_plant.hardware`)"),
}


RESPONSE_ROWS = (
    ("time_to_upright_s", "time to upright [s]"),
    ("peak_x_m", "peak cart excursion max |x| [m]"),
    ("peak_xdot_mps", "peak cart speed max |ẋ| [m/s]"),
    ("peak_u_N", "peak force max |u| [N]"),
    ("effort_u2", "control effort ∫u² dt [N² s]"),
    ("verdict", "verdict (the paper tests' rule: |φ| ≤ 90° throughout)"),
)
"""The rows of the response test's table."""


def _names(ctrls: Sequence[str]) -> str:
    names = [label(c) for c in ctrls]
    if not names:
        return "none"
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def state_sources(runs: Sequence[object]) -> str:
    """``joint_states (16 runs)`` or ``true_state (16 runs)``: where the states came from."""
    counts: dict[str, int] = {}
    for r in runs:
        m = getattr(r, "metrics", None)
        if m is not None:
            counts[m.state_source] = counts.get(m.state_source, 0) + 1
    return ", ".join(f"`{k}` ({v} runs)" for k, v in sorted(counts.items())) or "—"


def _family_table(fam: Mapping[str, Aggregate], rows: Sequence[tuple[str, str]],
                  ctrls: Sequence[str]) -> list[str]:
    header = ["metric"] + [label(c) for c in ctrls]
    body = [[name] + [fmt(fam[c].get(key) if c in fam else None) for c in ctrls]
            for key, name in rows]
    return table(header, body)


def _change_table(cmp: ProfileComparison, family: str, names: Mapping[str, str]) -> list[str]:
    ctrls = order(cmp.changes.get(family, {}))
    header = ["metric"] + [f"{label(c)}: ideal → {cmp.profile} (change)" for c in ctrls]
    keys = list(dict.fromkeys(k for c in ctrls for k in cmp.changes[family][c]))
    body = []
    for k in keys:
        row = [names.get(k, k)]
        for c in ctrls:
            ch = cmp.changes[family][c][k]
            row.append(f"{fmt(ch.ideal)} → {fmt(ch.profile)} ({pct(ch.change_percent)})")
        body.append(row)
    verdicts = cmp.verdicts.get(family, {})
    body.append(["verdict"] + [f"{fmt(verdicts[c][0])} → {fmt(verdicts[c][1])}"
                               for c in ctrls])
    return table(header, body)


def _checks(p: ProfileResult) -> list[str]:
    if not p.checks:
        return []
    lines = ["Offline core against the ROS graph (the same run re-run on the lockstep "
             "graph; true state from the bag's `true_state`):", ""]
    lines += table(["run", "samples", "max |graph − offline| of the true state",
                    "metrics identical", "graph wall time [s]"],
                   [[f"{c.test}/{label(c.controller)}", fmt(c.samples),
                     fmt(c.max_abs_state_difference), fmt(c.metrics_identical),
                     fmt(c.wall_s, 1)] for c in p.checks])
    return [*lines, ""]


def hardware_section(p: ProfileResult, cmp: ProfileComparison, main_runs: int,
                     impulse_rows: Sequence[tuple[str, str]],
                     noise_rows: Sequence[tuple[str, str]],
                     check_figures: Mapping[str, str] | None = None) -> list[str]:
    """The paper's tests on one profile, beside the main (ideal) tables
    (``check_figures``: graph-check bag -> its figure)."""
    names = dict(impulse_rows) | dict(noise_rows) | dict(RESPONSE_ROWS)
    ctrls = order({c for f in p.summary.families.values() for c in f})
    where = ("on the ROS graph (lockstep; bags under `profiles/`)" if p.runner == "graph"
             else "on the offline core (`tsla_plant.integrate`, the code path of the "
             "lockstep graph: the plant's sensors, delay, actuator and friction, the "
             "controller nodes' own laws, the disturbance node's schedule; it reproduces "
             "the graph sample for sample, see the check below)")
    lines = [f"## The paper's tests on the `{p.profile}` hardware profile", "",
             f"The same tests ({len(p.runs)} runs; {main_runs} on ideal above), {where}, "
             "on the "
             f"`{p.profile}` profile of `tsla_plant.hardware`: "
             + PROFILE_WHAT.get(p.profile, "its settings below") + ". It sets:", ""]
    lines += table(["parameter", "value"], [[f"`{k}`", exact(v)] for k, v in
                                            p.settings.items()])
    lines += ["", f"The controllers are the same (designed / trained on the ideal nominal "
              f"plant). Metrics use the true state ({state_sources(p.runs)}): the "
              f"controllers saw the measurement, the metrics judge the pendulum. Wall time "
              f"of the {p.runner} runs: {fmt(p.elapsed_s, 1)} s.", ""]
    lines += _checks(p)
    figs = [(c, (check_figures or {})[c.bag]) for c in p.checks if c.bag in (check_figures or {})]
    if figs:
        lines += ["The graph runs' bags hold what the controller saw (`joint_states`: "
                  "encoder counts, filtered velocities; thin lines) beside the true state "
                  "(`true_state`), the command and the applied force, and the amplifier "
                  "voltage, recomputed from the command and the true cart velocity as the "
                  "plant computes it (±v_max dashed, saturated ticks shaded):", ""]
        lines += [line for c, png in figs
                  for line in (f"![{c.test} {c.controller} on {p.profile}, graph run]({png})",
                               "")]
    if any(True for _ in p.figures):
        lines += ["The overlays below draw the measurement (thin) under the true state of "
                  "each controller.", ""]
    for fam, rows, title in (("impulse", impulse_rows, "Impulse test"),
                             ("noise", noise_rows, "White-noise test"),
                             (RESPONSE, RESPONSE_ROWS, "Response test")):
        if fam not in p.summary.families:
            continue
        lines += [f"### {title} on `{p.profile}` (beside the ideal table above)", ""]
        lines += _family_table(p.summary.families[fam], rows, ctrls)
        if fam != RESPONSE:  # compared only between runs that stay up (not a swing-up's)
            lines += ["", f"Change from ideal ({CHANGE_DEFINITION}):", ""]
            lines += _change_table(cmp, fam, names)
        lines.append("")
        lines += [line for test, png in p.figures.items() if split_test(test)[0] == fam
                  for line in (f"![{test} on {p.profile}]({png})", "")]
    lines += [*band_note(p, cmp), survivors_sentence(cmp), ""]
    return lines


def band_note(p: ProfileResult, cmp: ProfileComparison) -> list[str]:
    """Why settling times can be ∞ on a profile with encoders: the band is below a count."""
    if cmp.pole_count_deg is None:
        return []
    bands = [r.metrics.response.phi_band_deg for r in p.runs
             if r.metrics is not None and r.metrics.response.verdict == "stable"
             and r.metrics.response.settling_time_s == INF]
    if not bands:
        return []
    return [f"Settling times of ∞ on `{p.profile}`: the 2 % band of those runs (b_φ "
            f"{fmt(min(bands))} to {fmt(max(bands))} deg) is narrower than one count of the "
            f"pendulum encoder ({fmt(cmp.pole_count_deg)} deg); the loop dithers by about a "
            "count around upright (quantisation, filtered velocities, dry friction), so φ "
            "does not stay inside the band. The pendulum stays up (verdict).", ""]


def survivors_sentence(cmp: ProfileComparison) -> str:
    """Which controllers survive the profile's loop (stable in every run)."""
    failed = order({c for v in cmp.verdicts.values() for c, (_, b) in v.items()
                    if b != "stable"})
    text = (f"On `{cmp.profile}`, {_names(cmp.survivors)} "
            f"{'survives' if len(cmp.survivors) == 1 else 'survive'} the realistic loop "
            "(stable in every test)")
    if failed:
        text += f"; {_names(failed)} {'does' if len(failed) == 1 else 'do'} not"
        text += (f" ({_names(cmp.lost)} only on this profile: stable on ideal)" if cmp.lost
                 else " (as on ideal)")
    return text + "."


def sweep_section(s: SweepRecord) -> list[str]:
    """The sweep's stable shares, the TS-LA comparison and the maps."""
    sm = s.summary
    spec = Fields(sm.spec, "spec", f"sweep summary {sm.name}")
    shares = s.shares()
    axes = " × ".join(f"`{a.raw('name')}` ({'×' if a.raw('scale', None) else ''}"
                      f"{exact(a.raw('low'))} to {'×' if a.raw('scale', None) else ''}"
                      f"{exact(a.raw('high'))}, {a.raw('count')} points)"
                      for a in spec.objs("axes", []))
    lines = [f"## Stability region over the sweep `{sm.name}`", "",
             f"The sweep file `{sm.source.rsplit('/', 1)[-1]}` run with the trained ANFIS: "
             f"{axes}, {fmt(sm.n_cases)} cases, pendulum inertia `{spec.raw('inertia', None)}` "
             f"(rod: I = m l²/3 follows m and l); every controller designed / trained on the "
             f"nominal plant; each case upright at rest, the robustness study's knock, "
             f"{exact(spec.raw('duration', None))} s at {exact(spec.raw('rate_hz', None))} Hz, "
             f"track limit ±{exact(spec.raw('track_limit', None))} m. "
             f"{fmt(sm.n_runs)} runs in {fmt(sm.elapsed_s, 1)} s ({sm.scheduler}). "
             "Verdicts as in the robustness study (stable / tripped / diverged, first "
             "failure wins; pole stayed up: the same run on an unlimited track).", ""]
    lines += table(["controller", "stable cases", "stable [%]", "tripped [%]",
                    "diverged [%]", "pole stayed up [%]"],
                   [[label(c.name), fmt(c.stable), fmt(shares[c.name]["stable"], 1),
                     fmt(shares[c.name]["tripped"], 1), fmt(shares[c.name]["diverged"], 1),
                     fmt(shares[c.name]["pole_up"], 1)] for c in sm.controllers])
    lines += ["", region_sentence(s), ""]
    for fig in s.figures:
        if "boundaries__" in fig or "region_anfis__" in fig or "stable_fraction" in fig:
            lines += [f"![sweep {fig.rsplit('/', 1)[-1]}]({fig})", ""]
    return lines


def region_sentence(s: SweepRecord) -> str:
    """TS-LA's stable region against each other controller's, with numbers."""
    vs = s.versus()
    if not vs:
        return "The sweep did not include TS-LA, so its region cannot be compared."
    parts = []
    for v in vs:
        rel = {"larger": "larger than", "equal": "equal to", "smaller": "smaller than"}
        diff = "" if v.relation == "equal" else f", {fmt(v.difference_points, 1)} points"
        same = (f"; the same verdict on {fmt(v.same_verdict)} of {fmt(v.cases)} cases"
                if v.same_verdict >= 0 else "")
        parts.append(f"{rel[v.relation]} {label(v.controller)}'s ({fmt(v.tsla_stable)} vs "
                     f"{fmt(v.other_stable)} stable cases of {fmt(v.cases)}, "
                     f"{fmt(v.tsla_percent, 1)} % vs {fmt(v.other_percent, 1)} %{diff}{same})")
    return "TS-LA's stable region is " + "; ".join(parts) + "."


def animation_section(entries: Sequence[AnimationEntry]) -> list[str]:
    """One GIF per test."""
    if not entries:
        return []
    first = entries[0]
    knocked = any(e.test != RESPONSE for e in entries)
    lines = ["## Animations", "",
             f"One short animation per test, of the {label(first.controller)} run (drawn "
             "from its bag with `tsla_tools.view.animate`: the cart-pole, the applied force "
             f"as an arrow, φ(t) below; {exact(first.seconds)} s of plant time from just "
             f"before the disturbance onset, {exact(first.fps)} frames per second, "
             f"{first.width} × {first.height} px)."
             + (" The knocks are small: the pendulum moves by about a degree (see the "
                "tables)." if knocked else " The response test has no disturbance: its "
                "animation starts at t = 0.")
             + " A run re-run on the graph with a hardware profile is drawn from its bag "
             "the same way.", ""]
    for e in entries:
        lines += [f"**{e.test}** ({e.label}; {e.frames} frames from t = {exact(e.start_s)} s, "
                  f"{e.bytes} bytes):", "", f"![{e.test} animation]({e.path})", ""]
    return lines


def _setting(scenario: Scenario | None, key: str) -> str | None:
    v = None if scenario is None else scenario.plant.get(key)
    return None if v is None else exact(v)


def response_section(summary: Summary, scenario: Scenario | None) -> list[str]:
    """The undisturbed response test (``tests.response``, e.g. a swing-up): its table."""
    fam = summary.families.get(RESPONSE)
    if not fam:
        return []
    resp = None if scenario is None else scenario.tests_response
    band = "the band" if resp is None else f"{exact(resp.upright_band_deg)}°"
    start = _setting(scenario, "initial_state") or "the plant's default initial state"
    track = _setting(scenario, "track_limit")
    prof = _setting(scenario, "hardware.profile")
    L = ["## Response test (no disturbance)", "",
         f"Every controller from the initial state {start} ([x, ẋ, θ, θ̇]; θ = 0 hangs, "
         f"θ = π is upright)" + (f" on the `{prof}` hardware profile" if prof else "")
         + (f", track limit ±{track} m" if track else "")
         + (f", for {exact(resp.duration)} s" if resp is not None else "")
         + ", nothing disturbing the loop. Time to upright: the first time after which "
         f"|φ| stays below {band} to the end of the run (`time_to_upright_s` below); peak "
         "values over the whole run. A run that starts hanging has |φ| = 180° at t = 0, so "
         "the paper tests' verdict reads diverged even when it swings up; tripped means "
         "the plant's safety stop (the track limit) fired.", ""]
    L += _family_table(fam, RESPONSE_ROWS, order(fam))
    return [*L, ""]


def response_conclusions(summary: Summary, scenario: Scenario | None) -> list[str]:
    """One sentence per controller of the response test: up and held, or not."""
    fam = summary.families.get(RESPONSE, {})
    resp = None if scenario is None else scenario.tests_response
    band = "" if resp is None else f" (|φ| < {exact(resp.upright_band_deg)}°)"
    out = []
    for c in order(fam):
        agg = fam[c]
        ttu, px = agg.get("time_to_upright_s"), agg.get("peak_x_m")
        if isinstance(ttu, float) and math.isfinite(ttu):
            out.append(f"Response test: {label(c)} is upright from t = {fmt(ttu)} s to the end "
                       f"of the run{band}, with peak |x| {fmt(px)} m.")
        else:
            out.append(f"Response test: {label(c)} does not get upright and stay there "
                       f"(time to upright {fmt(ttu)}; verdict {fmt(agg.get('verdict'))}; "
                       f"peak |x| {fmt(px)} m).")
    return out


def figures_section(runs: Sequence[RunEntry], figs: FigureSet) -> list[str]:
    """The figures of the runs: per test the overlay, its zoom and each run's."""
    L = ["## Figures", "",
         "Four waveforms per run as in the paper's Figs. 13–18: cart position x, cart "
         "velocity ẋ, pendulum deviation φ = θ − π, pendulum rate θ̇; the dashed line "
         "marks the disturbance onset. Below them the force on the cart (the force the "
         "actuator applied, held over each tick; with a `dc_motor` actuator the command "
         "beside it and a panel of the amplifier voltage with ±v_max, the saturated ticks "
         "shaded). On the φ panel of a test whose disturbance ends (an impulse), each "
         "stable run's settling band (±b_φ, the band of the settling time in the tables: "
         "the scenario's settling fraction of the peak |φ| after the onset) and its "
         "settling time (dash-dotted). Where TS-LA and LQR nearly coincide "
         "(the largest |Δφ| below "
         f"{fmt(100 * NEAR_FRACTION, 0)} % of the range of LQR's φ), a last panel shows "
         "their difference, which the dashed line on the solid one hides. A test whose "
         "disturbance ends (an impulse) has a second figure zoomed on it: from half a "
         "second before the onset to the longest settling time of the runs plus a "
         "margin.", ""]
    for test, png in figs.overlays.items():
        L += [f"### {test}", "", f"![{test}: all controllers]({png})", ""]
        if test in figs.zooms:
            L += [f"![{test}: the disturbance, zoomed]({figs.zooms[test]})", ""]
        L += [line for r in runs if r.test == test and r.bag is not None
              and r.bag in figs.runs
              for line in (f"![{test} {r.controller}]({figs.runs[r.bag]})", "")]
    failed = [r for r in runs if r.metrics is None]
    trunc = [r for r in runs if r.metrics is not None and r.metrics.truncated]
    if failed or trunc:
        L += ["## Bags with problems", ""]
        L += [f"- `{r.bag}`: {fmt(r.error)}" for r in failed]
        L += [f"- `{r.bag}`: truncated; measured on what was read" for r in trunc]
        L += [""]
    return L
