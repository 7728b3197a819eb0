"""The regions study's outputs: ``roa.json`` (the record), ``roa.md`` (a markdown table) and
one figure per amplifier limit, ``roa_map_<v>V.png`` (the 2-D maps side by side)."""

from __future__ import annotations

import math
from pathlib import Path

from tsla_controllers import registry
from tsla_tools.analysis.roa.study import RoaRecord, RoaResult
from tsla_tools.analysis.strict_json import read_json, write_json
from tsla_tools.figure import new_figure, save_png

JSON_NAME = "roa.json"
TABLE_NAME = "roa.md"


def _deg(v: float | None) -> str:
    return "none" if v is None else f"{math.degrees(v):.2f}"


def _ms(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{1e3 * v:.3g}"


def _map_cells(r: RoaResult) -> str:
    if not r.map:
        return "-"
    n = sum(sum(row) for row in r.map)
    return f"{int(n)}/{len(r.map) * len(r.map[0])}"


def _order(r: RoaResult) -> tuple[float, tuple[float, str]]:
    return (r.v_max, registry.order_key(r.controller))


def table(record: RoaRecord) -> str:
    """The markdown table: one row per controller and ``v_max``."""
    c = record.criterion
    first = record.results[0].plant if record.results else None
    lines = [
        "# Regions of attraction (offline core)", "",
        f"Recovered: {c.describe()}.",
        "Plant: dc_motor (IP02 motor defaults), amplifier ±v_max, "
        + (f"track limit {first.track_limit:g} m (trip ends the trial), end stops at "
           f"±{first.track_end:g} m (the cart stops dead there; lost), {first.rate_hz:g} Hz, "
           f"RK4 x{first.substeps}, {first.sensing()}." if first else ""),
        f"Largest phi0 from rest: bisection, {record.steps} halvings of [0, phi_max] after "
        "phi_max and 0; the boundary lies within the resolution above the value when "
        "recovery is an interval along the ray.", "",
        "| controller | v_max [V] | largest phi0 from rest [deg] | resolution [deg] | "
        "phi_max [deg] | map recovered | decision p50 / p99 / max [ms] | wall [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(record.results, key=_order):
        b, t = r.from_rest, r.timing
        lines.append(f"| {registry.display(r.controller)} | {r.v_max:g} | {_deg(b.value)} | "
                     f"{math.degrees(b.resolution):.3g} | {math.degrees(b.phi_max):.4g} | "
                     f"{_map_cells(r)} | {_ms(t.p50)} / {_ms(t.p99)} / {_ms(t.max)} | "
                     f"{r.wall_s:.0f} |")
    return "\n".join(lines) + "\n"


def figures(record: RoaRecord, out: Path) -> list[Path]:
    """One png per ``v_max``: each controller's map (recovered green, lost grey) with its
    largest ``phi_0`` from rest marked; returns the paths written."""
    import numpy as np
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap(["#d0d0d0", "#2ca02c"])  # lost, recovered

    paths = []
    for v in sorted({r.v_max for r in record.results}):
        rows = [r for r in sorted(record.results, key=_order) if r.v_max == v and r.map]
        if not rows:
            continue
        fig = new_figure((max(5.0, 3.6 * len(rows)), 3.6))
        axes = fig.subplots(1, len(rows), squeeze=False, sharey=True)
        for ax, r in zip(axes[0], rows, strict=True):
            grid = np.asarray(r.map)
            phis, dots = np.degrees(r.phis), np.asarray(r.phidots)
            dp = (phis[1] - phis[0]) / 2 if len(phis) > 1 else 1.0
            dw = (dots[1] - dots[0]) / 2 if len(dots) > 1 else 0.5
            ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, vmin=0.0, vmax=1.0,
                      extent=(phis[0] - dp, phis[-1] + dp, dots[0] - dw, dots[-1] + dw))
            b = r.from_rest.value
            if b is not None:
                ax.plot([math.degrees(b)], [0.0], marker="D", ms=6, color="C3", ls="none",
                        label=f"largest from rest: {math.degrees(b):.1f} deg")
                ax.legend(loc="upper right", fontsize=7)
            ax.set_title(f"{registry.display(r.controller)} (±{v:g} V)", fontsize=9)
            ax.set_xlabel("phi0 [deg]")
        axes[0][0].set_ylabel("phidot0 [rad/s]")
        fig.suptitle(f"recovered (green) / lost (grey) from (phi0, phidot0), x0 = xdot0 = 0\n"
                     f"±{v:g} V, track limit {rows[0].plant.track_limit:g} m, end stops "
                     f"±{rows[0].plant.track_end:g} m", fontsize=9)
        paths.append(save_png(fig, out / f"roa_map_{v:g}V.png"))
    return paths


def write(record: RoaRecord, out: Path) -> list[Path]:
    """``roa.json``, ``roa.md`` and the figures into ``out``; the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [write_json(out / JSON_NAME, record.to_dict())]
    (out / TABLE_NAME).write_text(table(record), encoding="utf-8")
    paths.append(out / TABLE_NAME)
    return paths + figures(record, out)


def read(path: Path) -> RoaRecord:
    """The record of a ``roa.json`` (or of the folder holding one).

    Raises
    ------
    tsla_tools.errors.RecordError, ValueError
        Unreadable, or not a regions record.
    """
    p = path / JSON_NAME if path.is_dir() else path
    data = read_json(p, "regions record")
    if not isinstance(data, dict):
        raise ValueError(f"{p}: not a regions record (a JSON object)")
    return RoaRecord.from_dict(data, str(p))
