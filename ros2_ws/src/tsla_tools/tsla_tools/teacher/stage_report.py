"""The Markdown of the stages after the comparison (:class:`~.stage_run.StagesRecord`):
the regions table, the time per decision, the student in the realtime graph, the swing-up
and where the student falls short. Every number is read from the record."""

from __future__ import annotations

import math
from collections.abc import Mapping

from tsla_tools.teacher.regions import RegionEntry, RegionsRecord
from tsla_tools.teacher.shortfall import map_counts, paragraphs
from tsla_tools.teacher.stage_run import StagesRecord
from tsla_tools.teacher.timing import DecisionTime

KHZ = 1000.0
"""The realtime loop the decision times are held against [Hz]."""


def _deg(v: float | None) -> str:
    return "none" if v is None else f"{math.degrees(v):.1f}"


def _us(s: float) -> str:
    if not math.isfinite(s):
        return "–"
    return f"{1e6 * s:.1f}" if s < 1e-3 else f"{1e3 * s:.2f} ms"


def regions_table(regions: RegionsRecord) -> str:
    """One row per controller; per amplifier limit its largest ``phi_0`` from rest and its
    map's recovered cells."""
    volts = sorted({e.member.v_max for e in regions.entries})
    labels = list(dict.fromkeys(e.member.label for e in regions.entries))
    cells: dict[tuple[str, float], RegionEntry] = {(e.member.label, e.member.v_max): e
                                                    for e in regions.entries}
    head = "| controller | " + " | ".join(
        f"±{v:g} V: φ₀ from rest [deg] | ±{v:g} V: map recovered" for v in volts) + " |"
    rows = [head, "|---|" + "---|---|" * len(volts)]
    for label in labels:
        row = [label]
        for v in volts:
            e = cells.get((label, v))
            if e is None:
                row += ["–", "–"]
                continue
            a, n = map_counts(e) if e.result.map else (0, 0)
            row += [_deg(e.from_rest), f"{a}/{n}" if n else "–"]
        rows.append("| " + " | ".join(row) + " |")
    return "\n".join(rows)


def timing_table(timing: tuple[DecisionTime, ...]) -> str:
    rows = ["| controller | amplifier | decisions | median [µs] | p99 [µs] | max [µs] | "
            "p99 within 1 ms (1 kHz) | load (1 min) |", "|---|---|---|---|---|---|---|---|"]
    for d in timing:
        t = d.timing
        rows.append(f"| {d.member.label} | ±{d.member.v_max:g} V | {t.n} | {_us(t.p50)} | "
                    f"{_us(t.p99)} | {_us(t.max)} | {'yes' if d.fits(KHZ) else '**no**'} | "
                    f"{'–' if math.isnan(d.load) else f'{d.load:.1f}'} |")
    return "\n".join(rows)


def _plant(regions: RegionsRecord) -> str:
    p = regions.entries[0].result.plant if regions.entries else None
    if p is None:
        return ""
    return (f"IP02 actuator (dc_motor at its defaults), track limit ±{p.track_limit:g} m (a trip "
            f"ends the trial), end stops at ±{p.track_end:g} m (the cart stops dead; lost), "
            f"{p.rate_hz:g} Hz, RK4 ×{p.substeps}, exact sensors")


def _dur(s: float) -> str:
    return "–" if not math.isfinite(s) else (
        f"{1e6 * s:.1f} µs" if s < 1e-3 else f"{1e3 * s:.1f} ms")


def _slow(timing: tuple[DecisionTime, ...], rate_hz: float) -> list[str]:
    """The controllers (not students) whose p99 does not fit the period, as prose."""
    return [f"the {d.member.label} at ±{d.member.v_max:g} V: p99 decision time "
            f"{_dur(d.timing.p99)} (median "
            f"{_dur(d.timing.p50)}, max {_dur(d.timing.max)}) against the "
            f"{1e3 / rate_hz:g} ms period" for d in timing
            if not d.fits(rate_hz) and d.member.role != "student"]


def realtime_text(rec: StagesRecord) -> str:
    rt = rec.realtime
    if rt is None:
        return ""
    if rt.skipped:
        return f"The student in the realtime graph was not run: {rt.skipped}."
    verdict = "recovered" if rt.recovered else "**not recovered**"
    fell = (" The track tripped." if rt.tripped else
            (" It swung through the bottom (past 90°) to the next upright." if rt.fallen
             and rt.recovered else " It fell." if rt.fallen else ""))
    text = (f"{rt.student} ran alone in the realtime graph (a process per node) at "
            f"{rt.rate_hz:g} Hz on the `{rt.profile}` profile at ±{rt.v_max:g} V, from "
            f"φ₀ = {math.degrees(rt.phi0):.1f}° with a held start, for {rt.seconds:g} s: "
            f"{rt.achieved_hz:.1f} Hz achieved, {rt.deadline_misses} deadline misses in "
            f"{rt.ticks} ticks ({100 * rt.miss_fraction:.3f} %), {rt.watchdog_trips} watchdog "
            f"trip(s) (no fresh command for its timeout), largest |φ| "
            f"{rt.max_phi_deg:.2f}° and largest |x| {rt.max_x:.3f} m over the run, |φ| ≤ "
            f"{rt.last_phi_deg:.2f}° in its last second: {verdict}.{fell}")
    slow = _slow(rec.timing, rt.rate_hz)
    if slow:
        text += (" The controllers that cannot keep up at that rate: " + "; ".join(slow)
                 + ".")
    return text


def swingup_text(rec: StagesRecord) -> str:
    sw = rec.swingup
    if sw is None:
        return ""
    up = (f"upright (within {math.degrees(sw.band):g}° of the nearest upright from then on) "
          f"at {sw.time_to_upright:.2f} s" if sw.upright else "**never upright**")
    verdict = "within the bound's figures" if sw.within_bound else "**outside the bound's figures**"
    opts = ", ".join(f"{k} = {v}" for k, v in sw.options.items())
    return (f"From hanging at rest (θ = 0), {sw.controller}"
            + (f" ({opts})" if opts else "") + f" at ±{sw.v_max:g} V on the offline core: {up}, "
            f"peak |x| {sw.peak_x:.3f} m; it ends at {sw.ended} (θ is not wrapped: π + 2πj is "
            f"upright). The bound (an optimal-control solution on an independent model): "
            f"upright within {sw.bound_time:g} s with |x| ≤ {sw.bound_peak_x:g} m; this run is "
            f"{verdict}. {sw.wall_s:.0f} s of wall time for {sw.duration:g} s.")


def section(rec: StagesRecord, figures: Mapping[str, str]) -> list[str]:
    """The lines of the stages' part of the report (heading level 3)."""
    lines: list[str] = []
    if rec.regions is not None:
        r = rec.regions
        lines += ["### Regions of attraction, every controller measured as `tsla roa` does", "",
                  f"On the offline core: {_plant(r)}. Recovered: {r.criterion.describe()}. "
                  f"Largest φ₀ from rest: bisection with {r.steps} halvings; a swing through "
                  "the bottom to the next upright counts.", "", regions_table(r), ""]
        lines += [f"- {s}" for s in r.skipped] + ([""] if r.skipped else [])
        maps = any(e.result.map for e in r.entries)
        for key, caption in (("regions", "Bisection from rest, every controller"),
                             ("regions_map", "Recovered (green) and lost starts over "
                                             "(φ₀, φ̇₀)")):
            if key in figures and r.entries and (maps or key == "regions"):
                lines += [f"![{caption}]({figures[key]})", ""]
    if rec.timing:
        lines += ["### Time per decision", "",
                  f"Each controller's `compute` timed on the states of its own run from rest "
                  f"at φ₀ = {math.degrees(rec.timing[0].phi0):.1f}° ({rec.timing[0].duration:g} "
                  "s on the offline core; the NMPC's is its IPOPT solve), on the wall clock: on "
                  "a loaded machine the p99 and max count the preemptions (the load column).",
                  "",
                  timing_table(rec.timing), ""]
    if rec.realtime is not None:
        lines += ["### The student at 1 kHz in the realtime graph", "", realtime_text(rec), ""]
    if rec.swingup is not None:
        lines += ["### Swing-up from hanging", "", swingup_text(rec), ""]
        if "swingup" in figures:
            lines += [f"![Swing-up from hanging]({figures['swingup']})", ""]
    short = paragraphs(rec.regions, rec.timing, rec.students, rec.certificates)
    if short:
        lines += ["### Where the student falls short of its teacher, and why", ""]
        lines += [f"{p}\n" for p in short]
    lines += [f"- {n}" for n in rec.notes] + ([""] if rec.notes else [])
    return lines
