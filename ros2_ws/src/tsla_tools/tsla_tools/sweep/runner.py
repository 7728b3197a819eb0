"""Running a sweep: chunks, executors (local processes or a Dask cluster), progress, resume.

:func:`run_sweep` splits the cases into chunks (cases ``[start, stop)`` x one controller),
runs them, and writes the outputs:

* **in process** (default): the batched core in chunks, one worker process per core
  (``multiprocessing`` with ``fork``: a spawned interpreter would re-execute itself through
  the ROS wheels' bootstrapper), BLAS pinned to one thread per worker;
* **Dask** (``scheduler="tcp://HOST:PORT"``): the same chunks on an existing
  ``dask.distributed`` cluster, whose workers must import ``tsla_*`` (same code and venv).
  Workers started from this venv need the ROS wheels' bootstrap variables in their
  environment from the start (:func:`worker_env`; e.g.
  ``LocalCluster(..., env=worker_env())``, or start ``dask worker`` from a shell where
  ``.venv/bin/python`` has already run, i.e. with ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1`` and
  ``LD_LIBRARY_PATH`` exported). Chunk size: ``chunk_size`` in the file (auto: enough
  chunks for the local workers, at most :data:`MAX_CHUNK` cases).

The per-case results do not depend on the executor or the chunking (each case is
simulated on its own lane of the batch with the same arithmetic). Each finished chunk is
saved under ``DIR/chunks/`` at once; an interrupted sweep keeps them and ``resume=True``
runs only the others (the spec's digest must match). At the end the chunks are merged into
``DIR/cases.parquet`` (or ``.csv``), ``DIR/summary.json`` and ``DIR/figures/*.png``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from tsla_controllers.base import Controller
from tsla_tools import outdir
from tsla_tools.errors import OutputDirError, SweepRunError, SweepTooLargeError
from tsla_tools.sweep.cases import (
    CaseTable,
    ChunkTask,
    batched_form,
    case_table,
    make_controllers,
    run_chunk,
)
from tsla_tools.sweep.cluster import check_scheduler, run_dask
from tsla_tools.sweep.figures import fraction_figure, region_maps
from tsla_tools.sweep.parser import load_spec
from tsla_tools.sweep.results import (
    SweepFiles,
    SweepSummary,
    concat,
    controller_summaries,
    load_chunk,
    save_chunk,
    write_table,
)
from tsla_tools.sweep.spec import SweepSpec

if TYPE_CHECKING:
    from tsla_tools.sweep.controllers import TrainedModel

MANIFEST = "sweep-manifest.json"
MAX_CHUNK = 1024
"""Largest chunk (cases per batch); memory ~ 0.25 GB per worker at 2000 ticks."""
BOOTSTRAP_ENV = ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")
"""Variables a worker interpreter needs from the start (the ROS wheels' re-exec guard)."""

ProgressFn = Callable[[int, int, float], None]
"""``progress(done_runs, total_runs, elapsed_s)``."""


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep: its summary, its table (columns) and, if written, its files."""

    summary: SweepSummary
    table: dict[str, np.ndarray]
    out: Path | None = None
    figures: tuple[Path, ...] = field(default_factory=tuple)

    def stable_fraction(self, controller: str) -> float:
        return self.summary.controller(controller).stable_fraction


def worker_env() -> dict[str, str]:
    """The bootstrap variables of this (already bootstrapped) interpreter, for workers."""
    return {k: os.environ[k] for k in BOOTSTRAP_ENV if k in os.environ}


def chunk_size(spec: SweepSpec, n_cases: int, n_controllers: int, workers: int) -> int:
    """The spec's ``chunk_size``, or (auto) enough chunks to keep ``workers`` busy, at most
    :data:`MAX_CHUNK` cases."""
    if spec.chunk_size > 0:
        return spec.chunk_size
    per_ctrl = max(1, math.ceil(2 * workers / max(1, n_controllers)))
    return min(MAX_CHUNK, max(64, math.ceil(n_cases / per_ctrl)))


def plan(spec: SweepSpec, table: CaseTable, controllers: dict[str, Controller], size: int
         ) -> list[ChunkTask]:
    """The chunks: per controller, contiguous case ranges of ``size`` cases."""
    n = table.n
    tasks = []
    for name, ctrl in controllers.items():
        batched = batched_form(name)
        for start in range(0, n, size):
            stop = min(n, start + size)
            values, factors = table.rows(start, stop)
            tasks.append(ChunkTask(spec, name, ctrl, start, stop, values, factors, batched))
    return tasks


def per_case_note(spec: SweepSpec, names: Sequence[str]) -> str | None:
    """The one line saying which controllers run the per-case law (no batched form)."""
    if not names:
        return None
    return (f"sweep {spec.name}: {', '.join(names)}: no batched form: the per-case core "
            "runs each case's own controller, one case at a time (slower)")


def _init_worker() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # Pool.terminate must end the worker


def run_local(tasks: Sequence[ChunkTask], workers: int
              ) -> Iterator[tuple[ChunkTask, dict[str, np.ndarray]]]:
    """Run chunks in this process (``workers <= 1``) or in ``workers`` worker processes.

    The workers come from a fork server, not from this process: a process that runs rclpy
    (a test, ``tsla experiment``) has DDS threads and signal handlers that a plain
    ``fork`` would copy half-alive into every worker (a worker then hangs at exit). The
    fork server starts as a fresh interpreter with this process's environment, so the ROS
    wheels' bootstrap variables are already set and it does not re-execute.
    """
    if workers <= 1 or len(tasks) <= 1:
        for task in tasks:
            yield task, run_chunk(task)
        return
    import multiprocessing as mp

    by_key = {t.key: t for t in tasks}
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["tsla_tools.sweep.runner"])
    pool = ctx.Pool(processes=min(workers, len(tasks)), initializer=_init_worker)
    try:
        for key, cols in pool.imap_unordered(_keyed_chunk, tasks, chunksize=1):
            yield by_key[key], cols
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def _keyed_chunk(task: ChunkTask) -> tuple[str, dict[str, np.ndarray]]:
    return task.key, run_chunk(task)


class Progress:
    """Progress of a sweep on a stream: one updating line on a terminal, else a line about
    every 10 % (and at the end)."""

    def __init__(self, name: str, stream: TextIO | None = None) -> None:
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1.0

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        frac = done / total if total else 1.0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.inf
        text = (f"sweep {self.name}: {done}/{total} runs ({frac:.0%}), {rate:,.0f} runs/s, "
                f"ETA {eta:.0f} s" if math.isfinite(eta) else
                f"sweep {self.name}: {done}/{total} runs ({frac:.0%})")
        if self.tty:
            self.stream.write("\r" + text + ("\n" if done >= total else ""))
        elif done >= total or frac - self._last >= 0.1 or self._last < 0:
            self.stream.write(text + "\n")
            self._last = frac
        self.stream.flush()


def _prepare_out(out: Path, spec: SweepSpec, digest: str, resume: bool, overwrite: bool,
                 size: int) -> tuple[int, set[str]]:
    """Create/check the output directory; return the chunk size (a resumed sweep keeps its
    own) and the keys of the chunks already done."""
    manifest = out / MANIFEST
    chunks = out / "chunks"
    if manifest.exists() and not resume and not overwrite:
        raise SweepRunError(f"{out} holds a sweep already: continue it with --resume, or "
                            "start again with --overwrite")
    if not resume:
        try:  # the manifest marks a sweep's directory: a foreign one is never written into
            outdir.claim(out, MANIFEST, "tsla sweep", overwrite)
        except OutputDirError as exc:
            raise SweepRunError(str(exc)) from None
    if resume and manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("digest") != digest:
            raise SweepRunError(f"{out} holds a different sweep ({old.get('name')!r}, another "
                                "spec or model): --resume needs the same sweep file; use "
                                "--overwrite to start again")
        size = int(old.get("chunk_size", size))
    elif resume and not manifest.exists():
        raise SweepRunError(f"--resume: {out} holds no sweep to continue")
    out.mkdir(parents=True, exist_ok=True)
    chunks.mkdir(exist_ok=True)
    manifest.write_text(json.dumps({"name": spec.name, "digest": digest, "status": "running",
                                    "source": spec.source, "chunk_size": size},
                                   indent=2) + "\n")
    return size, {p.name[:-4] for p in chunks.glob("*.npz") if not p.name.endswith(".tmp.npz")}


def run_sweep(spec: SweepSpec | str | Path, out: str | Path | None = None, *,
              anfis: TrainedModel | None = None, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, overwrite: bool = False,
              yes: bool = False, figures: bool = True,
              progress: ProgressFn | bool = True,
              scheduler_timeout: float = 30.0) -> SweepResult:
    """Run a sweep and (with ``out``) write its table, summary and figures.

    Parameters
    ----------
    spec : SweepSpec or path of a sweep file
    out : path, optional
        Output directory; ``None`` keeps everything in memory (no resume, no figures).
    anfis : AnfisModel, AnfisController or model path, optional
        The trained ANFIS, when the spec lists ``anfis``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler; default: local processes.
    workers : int, optional
        Local processes (default: one per core).
    resume : bool
        Continue an interrupted sweep in ``out`` from its finished chunks.
    overwrite : bool
        Replace a previous sweep in ``out``.
    yes : bool
        Run even if the sweep exceeds the spec's ``confirm_above`` runs.
    progress : callable or bool
        ``progress(done, total, elapsed)``; ``True``: a :class:`Progress` on stderr.
    scheduler_timeout : float
        Seconds to wait for the Dask scheduler.

    Raises
    ------
    SweepTooLargeError
        Without ``yes``, for a sweep of more than ``confirm_above`` runs.
    """
    if scheduler is not None:
        check_scheduler(scheduler)
    sp = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    if sp.n_runs > sp.confirm_above and not yes:
        raise SweepTooLargeError(f"{sp.source}: {sp.n_runs:,} runs ({sp.n_cases:,} cases x "
                            f"{len(sp.controllers)} controllers) exceed confirm_above="
                            f"{sp.confirm_above:,}: confirm with --yes")
    controllers = make_controllers(sp, anfis)
    n_workers = int(workers or os.cpu_count() or 1)
    table = case_table(sp)
    size = chunk_size(sp, table.n, len(controllers), 1 if scheduler else n_workers)
    digest = _digest(sp, controllers)
    out_dir = None if out is None else Path(out)
    done_keys: set[str] = set()
    if out_dir is not None:
        finished = _finished(out_dir, sp, digest) if resume else None
        if finished is not None:
            return finished
        size, done_keys = _prepare_out(out_dir, sp, digest, resume, overwrite, size)
    tasks = plan(sp, table, controllers, size)
    pending = [t for t in tasks if t.key not in done_keys]
    report: ProgressFn | None = (Progress(sp.name) if progress is True else
                                 None if progress is False else progress)
    per_case = tuple(n for n in controllers if batched_form(n) is None)
    note = per_case_note(sp, per_case)
    if note is not None and progress is not False:
        stream = report.stream if isinstance(report, Progress) else sys.stderr
        stream.write(note + "\n")
        stream.flush()
    total = sum(t.runs for t in tasks)
    done = total - sum(t.runs for t in pending)
    results: dict[str, dict[str, np.ndarray]] = {}
    started = time.perf_counter()
    if report is not None:
        report(done, total, 0.0)
    source = (run_dask(pending, scheduler, digest[:16], scheduler_timeout) if scheduler
              else run_local(pending, n_workers))
    for task, cols in source:
        if out_dir is not None:
            save_chunk(out_dir / "chunks" / f"{task.key}.npz", cols)
        else:
            results[task.key] = cols
        done += task.runs
        if report is not None:
            report(done, total, time.perf_counter() - started)
    elapsed = time.perf_counter() - started
    ran = total - sum(t.runs for t in tasks if t.key in done_keys)
    chunks = [results[t.key] if out_dir is None else
              load_chunk(out_dir / "chunks" / f"{t.key}.npz") for t in tasks]
    cols = concat(chunks, sp.controllers)
    sched = (f"dask {scheduler}" if scheduler else
             "in-process" if n_workers <= 1 or len(pending) <= 1 else
             f"local ({min(n_workers, len(pending))} processes)")
    summaries = controller_summaries(cols, sp.controllers)
    summary = SweepSummary(
        name=sp.name, source=sp.source, digest=digest, spec=sp.to_dict(), n_cases=table.n,
        n_runs=total, controllers=summaries, elapsed_s=elapsed,
        runs_per_s=ran / elapsed if elapsed > 0 else 0.0, scheduler=sched,
        chunks=len(tasks), chunks_resumed=len(tasks) - len(pending), per_case=per_case)
    if out_dir is None:
        return SweepResult(summary, cols)
    return _finish(out_dir, sp, summary, cols, figures)


def _finish(out: Path, spec: SweepSpec, summary: SweepSummary, cols: dict[str, np.ndarray],
            figures: bool) -> SweepResult:
    name = "cases.csv" if spec.format == "csv" else "cases.parquet"
    write_table(cols, out / name, spec.format)
    paths: list[Path] = []
    if figures:
        fig_dir = out / "figures"
        paths = region_maps(spec, cols, summary.controllers, fig_dir)
        paths.append(fraction_figure(spec, summary.controllers, fig_dir / "stable_fraction.png"))
    files = SweepFiles(cases=name, figures=[str(p.relative_to(out)) for p in paths])
    summary = SweepSummary(**{**summary.__dict__, "files": files})
    summary.write(out / "summary.json")
    shutil.rmtree(out / "chunks", ignore_errors=True)
    (out / MANIFEST).write_text(json.dumps({"name": spec.name, "digest": summary.digest,
                                            "status": "complete", "source": spec.source},
                                           indent=2) + "\n")
    return SweepResult(summary, cols, out, tuple(paths))


def _finished(out: Path, spec: SweepSpec, digest: str) -> SweepResult | None:
    """The result of a complete sweep in ``out`` with this digest (``--resume`` after the
    end: nothing to run), else None."""
    manifest = out / MANIFEST
    if not manifest.exists():
        return None
    data = json.loads(manifest.read_text())
    if data.get("status") != "complete" or data.get("digest") != digest:
        return None
    from tsla_tools.sweep.results import read_table

    summary = SweepSummary.read(out / "summary.json")
    figs = tuple(out / f for f in summary.files.get("figures", []))
    return SweepResult(summary, read_table(out / summary.files["cases"]), out, figs)


def _digest(spec: SweepSpec, controllers: dict[str, Controller]) -> str:
    """The spec's digest plus the ANFIS model's parameters (a resume must use the same)."""
    import hashlib

    h = hashlib.sha256(spec.digest().encode())
    for name, ctrl in controllers.items():
        fast = getattr(getattr(ctrl, "model", None), "_fast", None)  # a trained model's
        if fast is not None:
            h.update(name.encode())
            h.update(repr(fast).encode())
    return h.hexdigest()
