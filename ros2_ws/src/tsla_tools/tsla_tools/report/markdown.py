"""``report.md``: the paper's tables beside ours, the definitions, the errata, the stability
margins of the linear loops beside the loop's measured delay (:mod:`.loops`), the figures,
the robustness study, the sections beyond the paper (:mod:`.sections`: the tests on other
hardware profiles, the sweep, the animations; sections of other studies,
:class:`~.extras.ExtraSection`) and a conclusion written from the measured numbers.

Every number in the text is formatted (:mod:`.fmt`) from the :class:`ExperimentResult`
that is also written to ``metrics.json`` (``tests/tsla_tools/report`` traces each printed
number back to the file).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonValue
from tsla_tools.analysis.bag_metrics import Run
from tsla_tools.analysis.robustness.results import RobustnessRecord
from tsla_tools.analysis.robustness.table import study_table_markdown
from tsla_tools.analysis.strict_json import INF_ENCODING
from tsla_tools.report.figures import FigureSet, label, make_figures
from tsla_tools.report.fmt import exact, fmt, paper, pct, table
from tsla_tools.report.loops import margins_section
from tsla_tools.report.metrics_file import DEFINITIONS, ExperimentResult
from tsla_tools.report.paper import DERIVED_DEFINITIONS, PAPER, Table2
from tsla_tools.report.sections import (
    animation_section,
    figures_section,
    hardware_section,
    region_sentence,
    response_conclusions,
    response_section,
    state_sources,
    survivors_sentence,
    sweep_section,
)
from tsla_tools.report.summary import INF, Aggregate, order
from tsla_tools.training.records import TrainingSummary

IMPULSE_ROWS = (
    ("settling_time_s", "settling time Ts [s]"),
    ("peak_phi_deg", "peak deviation of θ, max |φ| [deg]"),
    ("rise_time_s", "rise time Tr [s]"),
    ("ss_error_phi_deg", "steady-state error θ [deg]"),
    ("ss_error_x_m", "steady-state error x [m]"),
    ("peak_xdot_mps", "peak cart speed max |ẋ| [m/s]"),
    ("peak_x_m", "peak cart excursion max |x| [m]"),
    ("effort_u2", "control effort ∫u² dt [N² s]"),
    ("cost_J", "quadratic cost J"),
    ("verdict", "verdict"),
)
PAPER_COLUMNS = tuple(dict.fromkeys([*PAPER.table4_impulse, *PAPER.table5_noise]))
"""The paper's controllers (the keys of its Tables 4 and 5): a column each in the comparison
tables, run or not (every controller a scenario runs gets a column too)."""
PAPER_FAMILIES = ("impulse", "noise")
"""The test families of the paper's tables."""
NOISE_ROWS = (
    ("peak_phi_deg", "max deviation of θ, max |φ| [deg]"),
    ("peak_xdot_mps", "max cart speed max |ẋ| [m/s]"),
    ("rms_phi_deg", "RMS of φ [deg]"),
    ("mean_abs_phi_deg", "mean |φ| [deg]"),
    ("peak_x_m", "peak cart excursion max |x| [m]"),
    ("ss_error_x_m", "steady-state error x [m]"),
    ("effort_u2", "control effort ∫u² dt [N² s]"),
    ("cost_J", "quadratic cost J"),
    ("verdict", "verdict"),
)


def flatten(value: JsonValue, prefix: str = "") -> list[tuple[str, JsonValue]]:
    """``{"a": {"b": 1}, "c": [{"d": 2}]}`` -> ``[("a.b", 1), ("c[0].d", 2)]``."""
    if isinstance(value, dict):
        out: list[tuple[str, JsonValue]] = []
        for k, v in value.items():
            out += flatten(v, f"{prefix}.{k}" if prefix else k)
        return out
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        return [kv for i, v in enumerate(value) for kv in flatten(v, f"{prefix}[{i}]")]
    return [(prefix, value)]


def _comparison_table(fam: Mapping[str, Aggregate], table_: Mapping[str, Mapping[str, float]],
                      rows: Sequence[tuple[str, str]], ctrls: Sequence[str]) -> list[str]:
    header = ["metric"] + [label(c) for c in ctrls] + [f"paper {label(c)}" for c in table_]
    body = []
    for key, name in rows:
        cells = [name] + [fmt(fam[c].get(key) if c in fam else None) for c in ctrls]
        cells += [paper(table_[c][key]) if key in table_[c] else "—" for c in table_]
        body.append(cells)
    return table(header, body)


def training_section(tr: TrainingSummary | None, p: Table2) -> list[str]:
    """Paper Table 2 beside this run's training record."""
    rows: list[tuple[str, object, object]] = [
        ("No. of inputs", tr and tr.inputs, p.inputs),
        ("No. of outputs", tr and tr.outputs, p.outputs),
        ("Membership functions per input", tr and tr.n_mfs, p.mfs_per_input),
        ("MF type", tr and tr.mf, None),
        ("No. of fuzzy rules", tr and tr.rules, p.rules),
        ("No. of epochs (run)", tr and tr.epochs_run, p.epochs),
        ("best epoch (returned model)", tr and tr.best_epoch, None),
        ("training data points", tr and tr.n_train, p.n_train),
        ("checking data points", tr and tr.n_check, p.n_check),
        ("error tolerance (%)", tr and tr.error_tolerance_percent, p.error_tolerance_percent),
        ("error obtained (%)", tr and tr.error_percent, p.error_percent),
        ("training RMSE [N]", tr and tr.best_train_rmse, None),
        ("checking RMSE [N]", tr and tr.best_check_rmse, None),
        ("training time [s]", tr and tr.training_seconds, None),
    ]
    lines = ["## ANFIS training (paper Table 2)", ""]
    if tr is None:
        lines += ["No training record was passed in.", ""]
    lines += table(["parameter", "this run", "paper"],
                   [[n, fmt(o), paper(v)] for n, o, v in rows])
    if tr is not None:
        exc = tr.excitation
        lines += ["", f"Error obtained: {tr.error_definition}.", "",
                  f"Excitation of the training data: the least-squares problem for the "
                  f"{exc.parameters} consequent parameters has rank {exc.rank} (condition "
                  f"{fmt(exc.condition)}) on {exc.samples} training samples"
                  + (" (trained with --force)." if tr.forced else ".")]
    return [*lines, ""]


def robustness_section(rob: RobustnessRecord) -> list[str]:
    lines = ["## Robustness", "", study_table_markdown(rob.study).rstrip(), ""]
    if rob.graph_checks:
        lines += ["Graph re-runs (the same case on the ROS graph in lockstep, against the "
                  "offline core; the true state when the case's sensors are not exact; a "
                  "case whose pendulum falls is compared up to the fall, |φ| > 90°):", ""]
        lines += table(["case", "controller", "samples", "max |graph − offline| of the state"],
                       [[c.case, label(c.controller), fmt(c.samples),
                         fmt(c.max_abs_state_difference)] for c in rob.graph_checks])
        lines.append("")
    return lines


def conclusions(m: ExperimentResult) -> list[str]:
    """Bullet points generated from the measured numbers (no typed-in numbers)."""
    s = m.summary
    out: list[str] = []
    vs = m.comparisons.anfis_vs_lqr
    if vs.all_within is not None:
        ts, pk = vs.metrics["settling_time_s"], vs.metrics["peak_phi_deg"]
        verdict = "holds" if vs.all_within else "does not hold"
        out.append(
            f"TS-LA vs LQR (impulse, mean over magnitudes): settling time "
            f"{fmt(ts.anfis)} s vs {fmt(ts.lqr)} s ({pct(ts.rel_diff_percent)}), "
            f"peak deviation {fmt(pk.anfis)} deg vs {fmt(pk.lqr)} deg "
            f"({pct(pk.rel_diff_percent)}); the requirement of at most "
            f"{fmt(vs.tolerance_percent, 0)} % {verdict}"
            + (". A first-order Sugeno ANFIS can represent the linear law u = −Kx exactly "
               "(every rule's consequent equal to −K), so the second stage reproduces the "
               "first stage it learned from." if vs.all_within else
               ": the learned map departs from the LQR law; see the training table."))
    routh = m.errata.pi_routh
    pi = s.get("impulse", "pi")
    if pi is not None:
        v = pi.get("verdict")
        if v in ("diverged", "tripped"):
            out.append(
                f"PI with the paper's gains (Kp = {routh.kp}, Ki = {routh.ki}) "
                f"{v} in the impulse tests, as the errata predict: Routh on the closed loop "
                f"needs Ki < {fmt(routh.ki_max, 3)} at that Kp; its rightmost pole is "
                f"at {fmt(routh.max_real_pole, 3)} 1/s. The paper's PI column "
                "cannot be reproduced with its printed gains.")
        else:
            out.append(
                f"PI stayed up here (verdict {v}), which contradicts the linear Routh "
                f"argument (Ki < {fmt(routh.ki_max, 3)} needed); check how PI was "
                "implemented in this scenario before reading its column.")
    pid = s.get("impulse", "pid")
    if pid is not None:
        if pid.get("verdict") == "stable" and pid.get("ss_error_x_m") == INF:
            out.append(
                f"PID keeps the pendulum up (peak |φ| {fmt(pid.get('peak_phi_deg'))} deg) but "
                "the cart drifts (steady-state error of x = ∞), as the paper reports: a "
                "SISO loop on θ does not control x.")
        else:
            out.append(
                f"PID: verdict {pid.get('verdict')}, peak |φ| {fmt(pid.get('peak_phi_deg'))} "
                f"deg, steady-state error of x {fmt(pid.get('ss_error_x_m'))} m.")
    t = s.get("impulse", "anfis")
    if t is not None:
        ref = PAPER.table4_impulse["anfis"]
        out.append(
            f"TS-LA returns the cart as well (steady-state error of x "
            f"{fmt(t.get('ss_error_x_m'))} m, paper 0) with peak |φ| "
            f"{fmt(t.get('peak_phi_deg'))} deg and settling time "
            f"{fmt(t.get('settling_time_s'))} s (paper {paper(ref['peak_phi_deg'])} deg, "
            f"{paper(ref['settling_time_s'])} s); absolute values "
            "depend on the impulse the paper leaves open (see the scenario table).")
    for c in m.comparisons.paper_claims if _paper(m) else ():
        if c.ours_percent is None:
            status = "cannot be checked (a value is missing or undefined)"
        else:
            status = ("holds in direction" if c.holds else "does not hold")
            status += f": here {pct(c.ours_percent)}"
        out.append(f"Claim “{c.claim}”: {status} (paper's own tables give "
                   f"{pct(c.paper_table_percent)}).")
    noise = s.families.get("noise", {})
    if "anfis" in noise:
        up = [label(c) for c, v in noise.items() if v.get("verdict") == "stable"]
        out.append("White noise: " + (", ".join(up) if up else "no controller")
                   + " kept the pendulum up over the whole record.")
    out += response_conclusions(m.summary, m.scenario)
    out += beyond_conclusions(m)
    return out


def _has(m: ExperimentResult, family: str) -> bool:
    """Whether the report has a section of this paper test: it was run (or no scenario
    says which tests were)."""
    if family in m.summary.families or m.scenario is None:
        return True
    sc = m.scenario
    return (sc.tests_impulse if family == "impulse" else sc.tests_noise) is not None


def _paper(m: ExperimentResult) -> bool:
    """Whether the paper's tests (impulse or noise) are part of this report."""
    return any(_has(m, f) for f in PAPER_FAMILIES)


def beyond_conclusions(m: ExperimentResult) -> list[str]:
    """The hardware profiles' and the sweep's conclusions (numbers from the records)."""
    out = []
    for p, cmp in zip(m.profiles, m.profile_comparisons, strict=True):
        text = survivors_sentence(cmp)
        lqr = cmp.changes.get("noise", {}).get("lqr")
        verdict = cmp.verdicts.get("noise", {}).get("lqr")
        noise = m.scenario.tests_noise if m.scenario is not None else None
        if lqr is not None and verdict is not None and noise is not None:
            pk = lqr["peak_phi_deg"]
            text += (f" Under the paper's noise test LQR is {fmt(verdict[1])} on "
                     f"`{p.profile}` for the whole {exact(noise.duration)} s: max |φ| "
                     f"{fmt(pk.profile)} deg against {fmt(pk.ideal)} deg on ideal "
                     f"({pct(pk.change_percent)}).")
        out.append(text)
    if m.sweep is not None:
        out.append(f"Sweep `{m.sweep.summary.name}`: " + region_sentence(m.sweep))
    return out


def _impulse_section(m: ExperimentResult, ctrls: Sequence[str]) -> list[str]:
    imp = m.summary.families.get("impulse", {})
    L = ["## Impulse test (paper Table 4, impulse comparison)", "",
         "Means over the impulse magnitudes (as the paper's table reports means); the "
         "paper has no LQR column. Definitions below.", ""]
    L += [*_comparison_table(imp, PAPER.table4_impulse, IMPULSE_ROWS, ctrls), ""]
    per = [(lv, c, v) for c in ctrls if c in imp for lv, v in imp[c].per_magnitude.items()]
    if per:
        keys = ("settling_time_s", "peak_phi_deg", "rise_time_s", "ss_error_x_m",
                "peak_xdot_mps", "verdict")
        body = [[fmt(lv), label(c)] + [fmt(v.get(k)) for k in keys]
                for lv, c, v in sorted(per, key=lambda r: (float(r[0]),
                                                            registry.order_key(r[1])))]
        L += ["Per magnitude:", ""]
        L += table(["magnitude", "controller", "Ts [s]", "max |φ| [deg]", "Tr [s]",
                    "ss error x [m]", "max |ẋ| [m/s]", "verdict"], body)
        L.append("")
    vs = m.comparisons.anfis_vs_lqr
    if vs.metrics:
        rows = [["mean", k, fmt(d.anfis), fmt(d.lqr), pct(d.rel_diff_percent), fmt(d.within)]
                for k, d in vs.metrics.items()]
        rows += [[fmt(lv), k, fmt(d.anfis), fmt(d.lqr), pct(d.rel_diff_percent),
                  fmt(d.within)] for lv, ds in vs.per_magnitude.items() for k, d in ds.items()]
        L += ["TS-LA vs LQR (" + DERIVED_DEFINITIONS["rel_diff_percent"] + "):", ""]
        L += table(["magnitude", "metric", "TS-LA", "LQR", "difference",
                    f"within {fmt(vs.tolerance_percent, 0)} %"], rows)
        L.append("")
    return L


def _errata_section(m: ExperimentResult) -> list[str]:
    r = m.errata.pi_routh
    return ["## Errata that matter here", "",
            f"- PI cannot stabilise this plant with the paper's gains (Table 3: Kp = "
            f"{r.kp}, Ki = {r.ki}). With θ-loop PI the closed loop is "
            f"{r.polynomial}, with c = {fmt(r.c, 4)}, a2 = {fmt(r.a2, 4)}, a1 = "
            f"{fmt(r.a1, 3)}, a0 = {fmt(r.a0, 4)}. Routh needs a2 (a1 + c Kp) > a0 + c Ki, "
            f"i.e. Ki < {fmt(r.ki_max, 3)} at this Kp; the rightmost closed-loop pole is at "
            f"{fmt(r.max_real_pole, 3)} 1/s (" + ("stable" if r.stable else "unstable")
            + "). The PI results are reported as measured, not retuned.",
            f"- Pole inertia: I = {r.pole_inertia} kg m^2 is used.",
            *[f"- {n}." for n in m.errata.notes], ""]


def external_line(m: ExperimentResult) -> list[str]:
    """One line on the scenario's external controllers (none: nothing): the tests ran them
    on the graph, and the stages that compute the laws themselves skipped them."""
    ext = () if m.scenario is None else m.scenario.external
    if not ext:
        return []
    names = ", ".join(registry.display(c) for c in ext)
    stages = ["the hardware profiles"] if any(p.runner == "offline" for p in m.profiles) else []
    stages += ["the robustness study"] if m.robustness is not None else []
    stages += ["the sweep"] if m.sweep is not None else []
    skipped = (f"skipped by {', '.join(stages)} because the law is outside the project"
               if stages else "no other stage of this run needed the law")
    return [f"External controllers (a node of the user's own, docs/external.md): {names}; "
            f"the tests ran them on the graph, {skipped}.", ""]


def write_report(results_dir: str | os.PathLike[str], m: ExperimentResult, *,
                 figures: bool = True, runs: Mapping[str, Run] | None = None) -> Path:
    """Write ``results_dir/report.md`` (and, with ``figures``, ``results_dir/figures/``)."""
    root = Path(results_dir)
    figs = make_figures(root, m, runs) if figures else FigureSet()
    ctrls = order(set(PAPER_COLUMNS) | {c for f in m.summary.families.values() for c in f})
    L: list[str] = ["# TS-LA reproduction: results", ""]
    L += [f"Produced by `{m.produced_by.command}` on {m.produced_by.date}; every number "
          "below is read from `metrics.json` beside this file (its encoding: "
          f"{INF_ENCODING}). Paper: `{PAPER.source}`; errata: `shared/design/errata.md`.", ""]
    L += ["## Scenario", "",
          "The choices the paper leaves open (impulse target, amplitude × width, magnitudes, "
          "onset; noise power and sample time; durations; seeds; actuator), as run:", ""]
    scen = [] if m.scenario is None else flatten(m.scenario.to_dict())
    L += table(["setting", "value"],
               [[f"`{k}`", exact(v)] for k, v in scen if k != "schema"] or [["—", "—"]])
    L.append("")
    L += external_line(m)
    if m.scenario is None or m.scenario.trains:
        L += training_section(m.training, PAPER.table2_anfis)
    if figs.learning:
        L += [f"![ANFIS learning curve]({figs.learning})", ""]
    L += [f"State source of the test metrics: {state_sources(m.runs)}.", ""]
    if _has(m, "impulse"):
        L += _impulse_section(m, ctrls)
    if _has(m, "noise"):
        L += ["## White-noise test (paper Table 5)", ""]
        L += _comparison_table(m.summary.families.get("noise", {}), PAPER.table5_noise,
                               NOISE_ROWS, ctrls)
        L += ["", "Paper notes: " + "; ".join(PAPER.notes) + ".", ""]
    L += response_section(m.summary, m.scenario)
    claims = m.comparisons.paper_claims if _paper(m) else ()
    if claims:
        L += ["## The paper's relative claims, recomputed", ""]
        L += table(["claim", "paper", "paper's tables", "here", "holds"],
                   [[c.claim, pct(c.paper_percent), pct(c.paper_table_percent),
                     pct(c.ours_percent), fmt(c.holds)] for c in claims])
        L.append("")
    L += ["## Metric definitions", ""]
    L += table(["key", "definition"], [[f"`{k}`", v] for k, v in DEFINITIONS.items()])
    L.append("")
    if _paper(m):
        L += _errata_section(m)
    if m.margins is not None:
        L += margins_section(m.margins, {c: label(c) for c in registry.names()})
    L += figures_section(m.runs, figs)
    if m.robustness is not None:
        L += robustness_section(m.robustness)
    for p, cmp in zip(m.profiles, m.profile_comparisons, strict=True):
        L += hardware_section(p, cmp, len(m.runs), IMPULSE_ROWS, NOISE_ROWS, figs.checks)
    if m.sweep is not None:
        L += sweep_section(m.sweep)
    L += animation_section(m.animations)
    for x in m.extra_sections:
        L += [x.markdown.rstrip(), ""]
    L += ["## Conclusion", ""]
    L += [f"- {c}" for c in conclusions(m)] + [""]
    out = root / "report.md"
    out.write_text("\n".join(L), encoding="utf-8")
    return out
