"""The sweep's outputs: the per-case table (Parquet or CSV), its chunks, and the summary.

Table columns (one row per case x controller, sorted by controller then case):
``case`` (the case number), ``controller``, one column per swept parameter (its value, SI;
``<name>:scale`` holds the factor of a ``scale`` axis), then the rating of
:mod:`tsla_tools.sweep.metrics`: ``verdict``, ``pole_verdict``, ``failure_time_s``,
``tripped_at_s``, ``settling_time_s``, ``peak_phi_deg``, ``peak_x_m``, ``effort_u2``,
``peak_u_N``, ``nonfinite_command`` (see :data:`DEFINITIONS`).

Chunks are written as ``.npz`` files (no pickles) under ``chunks/`` as they finish, each
atomically (a temporary name, then ``os.replace``), so an interrupted sweep keeps them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TypedDict

import numpy as np

from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.sweep.metrics import VERDICTS

SCHEMA = "tsla-sweep/1"
"""Version of ``summary.json``."""


class SweepFiles(TypedDict, total=False):
    """The files of a written sweep, relative to its directory (``summary.json``'s
    ``files``)."""

    cases: str
    figures: list[str]

DEFINITIONS: dict[str, str] = {
    "verdict": ("hardware-like, first failure wins: 'diverged' if |phi| > 90 deg (or the "
                "cart ran past the runaway limit, or a command was non-finite) before the "
                "cart left the track, 'tripped' if |x| > track_limit first, else 'stable'"),
    "pole_verdict": "the same run on an unlimited track: did the pole alone stay up?",
    "failure_time_s": "time of the failure that decided the verdict [s] (empty: none)",
    "tripped_at_s": "first sample with |x| > track_limit [s] (empty: never)",
    "settling_time_s": ("settling time of phi after the impulse onset t0 into a band of 2 % of "
                        "its peak, interpolated (MATLAB lsiminfo); inf if diverged"),
    "peak_phi_deg": "max |phi| from t0 to the failure (or the end) [deg]",
    "peak_x_m": "max |x| from t0 to the failure (or the end) [m]",
    "effort_u2": "control effort, the integral of u^2 from t0 (trapezoid) [N^2 s]",
    "peak_u_N": "max |u| from t0 [N]",
    "nonfinite_command": "a non-finite command was replaced by 0 N (counts as diverged)",
}
"""Meaning of each per-case column of the table."""


def save_chunk(path: Path, cols: Mapping[str, np.ndarray]) -> None:
    """Write one chunk's columns atomically (``.npz``, strings as unicode arrays)."""
    arrays = {k: (v.astype(str) if v.dtype == object else v) for k, v in cols.items()}
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, allow_pickle=False, **arrays)
    os.replace(tmp, path)


def load_chunk(path: Path) -> dict[str, np.ndarray]:
    """Read a chunk written by :func:`save_chunk` (unicode arrays back to objects)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: (data[k].astype(object) if data[k].dtype.kind == "U" else data[k])
                for k in data.files}


def concat(chunks: Sequence[Mapping[str, np.ndarray]], controllers: Sequence[str]
           ) -> dict[str, np.ndarray]:
    """Join chunks into one table sorted by (controller order, case)."""
    if not chunks:
        return {}
    keys = list(chunks[0])
    cols = {k: np.concatenate([c[k] for c in chunks]) for k in keys}
    rank = {name: i for i, name in enumerate(controllers)}
    order = np.lexsort((cols["case"], np.array([rank[c] for c in cols["controller"]])))
    return {k: v[order] for k, v in cols.items()}


def write_table(cols: Mapping[str, np.ndarray], path: Path, fmt: str = "parquet") -> Path:
    """Write the table as Parquet (``cases.parquet``) or CSV (``cases.csv``)."""
    import pyarrow as pa

    table = pa.table({k: pa.array(v.tolist() if v.dtype == object else v)
                      for k, v in cols.items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "csv":
        import pyarrow.csv as pcsv

        pcsv.write_csv(table, path)
    else:
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    return path


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """Read a table written by :func:`write_table` (Parquet or CSV, by suffix)."""
    p = Path(path)
    if p.suffix == ".csv":
        import pyarrow.csv as pcsv

        table = pcsv.read_csv(p)
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(p)
    out: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name).to_numpy(zero_copy_only=False)
        out[name] = col.astype(object) if col.dtype.kind in "OU" else col
    return out


@dataclass(frozen=True)
class ControllerSummary:
    """Counts of one controller's runs.

    Attributes
    ----------
    name : str
    runs, stable, tripped, diverged, pole_stable : int
    stable_fraction, pole_stable_fraction : float
        ``stable / runs`` and ``pole_stable / runs``.
    """

    name: str
    runs: int
    stable: int
    tripped: int
    diverged: int
    pole_stable: int
    stable_fraction: float
    pole_stable_fraction: float

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: object, where: str = "controller", source: str = "sweep summary"
                  ) -> ControllerSummary:
        f = Fields(d, where, source)
        return cls(f.str_("name"), f.int_("runs"), f.int_("stable"), f.int_("tripped"),
                   f.int_("diverged"), f.int_("pole_stable"), f.float_("stable_fraction"),
                   f.float_("pole_stable_fraction"))


@dataclass(frozen=True)
class SweepSummary:
    """What ``summary.json`` holds (schema :data:`SCHEMA`).

    Attributes
    ----------
    name, source, digest : str
        The sweep's name, its file, and the SHA-256 of its normalised spec.
    spec : dict
        The normalised spec (:meth:`SweepSpec.to_dict`).
    n_cases, n_runs : int
    controllers : tuple of ControllerSummary
    elapsed_s, runs_per_s : float
        Wall time of the runs computed in this invocation, and their rate.
    scheduler : str
        ``local (N processes)``, ``in-process`` or ``dask tcp://...``.
    chunks, chunks_resumed : int
        Chunks in the sweep, and chunks taken from a previous, interrupted invocation.
    files : dict
        Relative paths: ``cases``, ``figures`` (list).
    per_case : tuple of str
        Controllers without a batched form, run on the per-case core.
    """

    name: str
    source: str
    digest: str
    spec: JsonObject
    n_cases: int
    n_runs: int
    controllers: tuple[ControllerSummary, ...]
    elapsed_s: float
    runs_per_s: float
    scheduler: str
    chunks: int
    chunks_resumed: int
    files: SweepFiles = field(default_factory=lambda: SweepFiles())
    schema: str = SCHEMA
    per_case: tuple[str, ...] = ()

    def controller(self, name: str) -> ControllerSummary:
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(f"no controller {name!r} in the sweep")

    def to_dict(self) -> JsonObject:
        out = asdict(self)
        out["controllers"] = [c.to_dict() for c in self.controllers]
        out["definitions"] = dict(DEFINITIONS)
        return out

    @classmethod
    def from_dict(cls, d: object, source: str = "sweep summary") -> SweepSummary:
        f = Fields(d, source=source)
        schema = f.raw("schema", None)
        if schema != SCHEMA:
            raise f.error("schema", f"summary schema {schema!r} is not {SCHEMA!r}")
        spec = f.raw("spec")
        if not isinstance(spec, dict):
            raise f.error("spec", "expected the normalised sweep spec (an object)")
        return cls(name=f.str_("name"), source=f.str_("source"), digest=f.str_("digest"),
                   spec=dict(spec), n_cases=f.int_("n_cases"), n_runs=f.int_("n_runs"),
                   controllers=tuple(ControllerSummary.from_dict(c.data, c.where, source)
                                     for c in f.objs("controllers")),
                   elapsed_s=f.float_("elapsed_s"), runs_per_s=f.float_("runs_per_s"),
                   scheduler=f.str_("scheduler"), chunks=f.int_("chunks"),
                   chunks_resumed=f.int_("chunks_resumed"),
                   files=_files(f.obj("files", {})), per_case=f.strs("per_case", []))

    def write(self, path: Path) -> Path:
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    @classmethod
    def read(cls, path: str | Path) -> SweepSummary:
        return cls.from_dict(json.loads(Path(path).read_text()), str(path))

    def markdown(self) -> str:
        """A short Markdown table of the stable fractions (for reports)."""
        lines = ["| controller | runs | stable | tripped | diverged | pole stayed up |",
                 "|---|---|---|---|---|---|"]
        for c in self.controllers:
            lines.append(f"| {c.name} | {c.runs} | {c.stable_fraction:.1%} | "
                         f"{c.tripped / c.runs:.1%} | {c.diverged / c.runs:.1%} | "
                         f"{c.pole_stable_fraction:.1%} |")
        if self.per_case:
            lines += ["", f"{', '.join(self.per_case)}: no batched form, run on the per-case "
                      "core (each case's own controller, one case at a time)."]
        return "\n".join(lines) + "\n"


def controller_summaries(cols: Mapping[str, np.ndarray], controllers: Sequence[str]
                         ) -> tuple[ControllerSummary, ...]:
    """Counts per controller from the table."""
    out = []
    for name in controllers:
        sel = cols["controller"] == name
        verdicts = cols["verdict"][sel]
        runs = int(sel.sum())
        counts = {v: int(np.sum(verdicts == v)) for v in VERDICTS}
        pole = int(np.sum(cols["pole_verdict"][sel] == "stable"))
        out.append(ControllerSummary(name, runs, counts["stable"], counts["tripped"],
                                     counts["diverged"], pole,
                                     counts["stable"] / runs if runs else 0.0,
                                     pole / runs if runs else 0.0))
    return tuple(out)


def _files(f: Fields) -> SweepFiles:
    out = SweepFiles()
    if "cases" in f.data:
        out["cases"] = f.str_("cases")
    if "figures" in f.data:
        out["figures"] = list(f.strs("figures"))
    return out
