"""A certificate's outputs: ``certificate.json`` (the record), ``certificate.md`` (its
figures) and ``certificate.png`` (the samples over the region, recovered and lost)."""

from __future__ import annotations

import math
from pathlib import Path

from tsla_controllers import registry
from tsla_tools.analysis.roa.certify import Certificate
from tsla_tools.analysis.strict_json import read_json, write_json
from tsla_tools.figure import new_figure, save_png

JSON_NAME = "certificate.json"
TABLE_NAME = "certificate.md"
FIGURE_NAME = "certificate.png"


def table(cert: Certificate) -> str:
    """The markdown summary: the claim, the criterion, the plant and the figures."""
    r, p = cert.region, cert.plant
    margin = math.sqrt(math.log(1.0 / cert.delta) / (2.0 * cert.n))
    lines = [
        f"# Sampled certificate: {registry.display(cert.controller)}", "",
        f"Region: |phi0| <= {math.degrees(r.phi_max):.4g} deg, |phidot0| <= "
        f"{r.phidot_max:.4g} rad/s, x0 = xdot0 = 0; {cert.n} starts drawn uniformly "
        f"(seed {cert.seed}).",
        f"Recovered: {cert.criterion.describe()}.",
        f"Plant: dc_motor (IP02 motor defaults) at ±{p.v_max:g} V, track limit "
        f"{p.track_limit:g} m (trip ends the trial), end stops at ±{p.track_end:g} m, "
        f"{p.rate_hz:g} Hz, RK4 x{p.substeps}, {p.sensing()}.",
        "Bound: one-sided Hoeffding, p >= p_hat - sqrt(ln(1/delta) / (2 n)) (clipped at 0), "
        f"with probability >= {1 - cert.delta:.3g} over the draw.", "",
        "| controller | n | recovered | p_hat | delta | margin | lower bound | wall [s] |",
        "|---|---|---|---|---|---|---|---|",
        f"| {registry.display(cert.controller)} | {cert.n} | {cert.successes} | "
        f"{cert.fraction:.4f} | {cert.delta:g} | {margin:.4f} | {cert.lower_bound:.4f} | "
        f"{cert.wall_s:.0f} |", ""]
    if cert.lower_bound == 0.0:
        lines += ["The bound is 0: these samples certify no fraction of the region.", ""]
    return "\n".join(lines)


def figure(cert: Certificate, path: Path) -> Path:
    """The samples over the region: recovered (green dots) and lost (red crosses)."""
    import numpy as np

    s = np.array([(math.degrees(p), w, ok) for p, w, ok in cert.samples], dtype=float)
    good = s[:, 2] > 0.5
    fig = new_figure((5.6, 4.6))
    ax = fig.subplots()
    ax.plot(s[good, 0], s[good, 1], ".", ms=3, color="#2ca02c",
            label=f"recovered ({int(good.sum())})")
    ax.plot(s[~good, 0], s[~good, 1], "x", ms=5, color="C3",
            label=f"lost ({int((~good).sum())})")
    a, b = math.degrees(cert.region.phi_max), cert.region.phidot_max
    ax.plot([-a, a, a, -a, -a], [-b, -b, b, b, -b], "k--", lw=0.8, label="claimed region")
    ax.set_xlabel("phi0 [deg]")
    ax.set_ylabel("phidot0 [rad/s]")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=7)
    ax.set_title(f"{registry.display(cert.controller)} at ±{cert.plant.v_max:g} V: "
                 f"p_hat = {cert.fraction:.3f}, Hoeffding bound {cert.lower_bound:.3f} "
                 f"({100 * (1 - cert.delta):g} %)", fontsize=9)
    return save_png(fig, path)


def write(cert: Certificate, out: Path) -> list[Path]:
    """``certificate.json``, ``certificate.md`` and ``certificate.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [write_json(out / JSON_NAME, cert.to_dict())]
    (out / TABLE_NAME).write_text(table(cert), encoding="utf-8")
    paths.append(out / TABLE_NAME)
    return [*paths, figure(cert, out / FIGURE_NAME)]


def read(path: Path) -> Certificate:
    """The certificate of a ``certificate.json`` (or of the folder holding one).

    Raises
    ------
    tsla_tools.errors.RecordError, ValueError
        Unreadable, or not a certificate.
    """
    p = path / JSON_NAME if path.is_dir() else path
    data = read_json(p, "certificate")
    if not isinstance(data, dict):
        raise ValueError(f"{p}: not a certificate (a JSON object)")
    return Certificate.from_dict(data, str(p))
