"""Graph runs side by side, each worker process on a ROS domain of its own (:class:`RunPool`).

A lockstep run is deterministic whatever else the machine does (its samples depend on no
clock), so the experiment's test runs can overlap: while one graph starts (processes,
imports, discovery: about a third of a run) or stops, another steps. Two graphs on one
``ROS_DOMAIN_ID`` would drive each other's plants (:mod:`tsla_tools.launch.domain`), so
every worker has a domain of its own (:func:`worker_domains`) and starts its graphs there.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ParamSpec, TypeVar

from tsla_tools.analysis.bag_metrics import Run, load_run
from tsla_tools.errors import ToolError
from tsla_tools.experiment.lockstep import Runner, RunRecord
from tsla_tools.experiment.scenario_parts import NodeParams
from tsla_tools.types import PlantValue, Progress

if TYPE_CHECKING:
    from multiprocessing.queues import Queue

T = TypeVar("T")
P = ParamSpec("P")
DOMAINS_ENV = "TSLA_EXPERIMENT_DOMAINS"
"""Comma-separated ROS domain ids for the workers (default: the ones after ours)."""
DOMAIN_LIMIT = 102
"""Domain ids 0-101: the range ROS 2 recommends on Linux."""


@dataclass(frozen=True)
class RunJob:
    """One graph run, as :meth:`.lockstep.Runner.run` takes it."""

    label: str
    controller: str
    bag: Path
    duration: float
    disturbance: NodeParams
    anfis_model: Path | None = None
    plant: Mapping[str, PlantValue] | None = None
    plant_base: Mapping[str, PlantValue] | None = None
    external: bool = False

    def run_on(self, runner: Runner) -> RunRecord:
        return runner.run(self.label, self.controller, self.bag, self.duration,
                          self.disturbance, self.anfis_model, self.plant,
                          plant_base=self.plant_base, external=self.external)


def default_jobs(cpus: int | None = None) -> int:
    """Graph runs at a time by default: one more than the cores, at most 3.

    A run is CPU-bound while it steps and waits on process start-up, discovery and
    shutdown the rest of the time; on the 2-core machine of ``make bench`` the paper's 16
    test runs took 87 s two at a time and 82 s three at a time, against 163 s one at a
    time (the experiment 147 s and 142 s of wall time, 224-270 s one at a time).
    """
    n = os.cpu_count() if cpus is None else cpus
    return max(1, min(3, (n or 1) + 1))


def worker_domains(jobs: int, environ: Mapping[str, str] | None = None) -> list[int]:
    """The workers' domain ids: :data:`DOMAINS_ENV` if set, else the ``jobs`` ids after
    ``ROS_DOMAIN_ID`` (wrapping at :data:`DOMAIN_LIMIT`), never ours.

    Raises
    ------
    ToolError
        If :data:`DOMAINS_ENV` is malformed, repeats an id or gives fewer than ``jobs``.
    """
    env = os.environ if environ is None else environ
    own = int(env.get("ROS_DOMAIN_ID", "0") or 0)
    text = env.get(DOMAINS_ENV, "").strip()
    if not text:
        return [(own + 1 + i) % DOMAIN_LIMIT for i in range(jobs)]
    try:
        ids = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ToolError(f"{DOMAINS_ENV}={text!r}: give comma-separated domain ids, e.g. "
                        "30,31") from None
    bad = [i for i in ids if not 0 <= i < DOMAIN_LIMIT]
    if bad or len(set(ids)) != len(ids) or len(ids) < jobs:
        raise ToolError(f"{DOMAINS_ENV}={text!r}: give {jobs} different domain ids in "
                        f"0-{DOMAIN_LIMIT - 1} (one per worker), or use --jobs 1")
    return ids[:jobs]


_RUNNER: Runner | None = None
_BUSY: str | None = None
_JOB: list[str] = []
"""The label of the run a worker is recording (empty between runs)."""
_STOPPING: list[int] = []


def _on_signal(signum: int, _frame: object) -> None:
    """A worker's SIGINT or SIGTERM (Ctrl-C reaches the whole process group; the pool
    sends SIGINT on a stop): the run under way ends at once, its graph stopped in order by
    :meth:`.lockstep.Runner.run`; between runs, and once stopping, nothing (the pool's
    owner decides)."""
    if _JOB and not _STOPPING:
        _STOPPING.append(signum)
        raise KeyboardInterrupt


def _start_worker(out: Path, plant: dict[str, PlantValue], compose: bool,
                  domains: Queue[int]) -> None:
    """A worker's start: its own domain (before rclpy reads it), then its runner."""
    global _RUNNER, _BUSY
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    domain = domains.get()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    _RUNNER = Runner(out, plant, progress=lambda _msg: None, compose=compose)
    from tsla_tools.errors import DomainBusyError
    from tsla_tools.launch.domain import refuse_if_busy

    try:
        refuse_if_busy(_RUNNER.node, wait=0.5)
    except DomainBusyError as exc:
        _BUSY = (f"experiment worker on ROS_DOMAIN_ID={domain}: {exc}; give free ids in "
                 f"{DOMAINS_ENV} or use --jobs 1")


def _warm() -> None:
    """Nothing: submitted once per worker so that the workers start (and import) early."""


def _run_job(job: RunJob) -> tuple[RunRecord, Run | None]:
    """Record the run, then read its bag (:func:`load_run`) while the worker has it at
    hand: the report needs every run's bag, and reading it here overlaps the other
    worker's graph. None if the bag cannot be read (the report then says why)."""
    if _BUSY is not None:
        raise ToolError(_BUSY)
    assert _RUNNER is not None
    if _STOPPING:
        raise ToolError(f"{job.label}: not started: the experiment is stopping")
    _JOB.append(job.label)
    try:
        record = job.run_on(_RUNNER)
    except KeyboardInterrupt:
        raise ToolError(f"{job.label}: stopped by a signal (its graph stopped in order, "
                        "its bag complete up to there)") from None
    finally:
        _JOB.clear()
    try:
        return record, load_run(job.bag)
    except (ToolError, ValueError, OSError):
        return record, None


class RunPool:
    """``jobs`` worker processes, each with a :class:`.lockstep.Runner` on its own domain.

    Workers are spawned (not forked: the caller's rclpy must not be copied) and live until
    :meth:`close`; :meth:`run_all` returns the records in the order of the jobs.
    """

    def __init__(self, out: Path, plant: Mapping[str, PlantValue], *, compose: bool,
                 jobs: int) -> None:
        if jobs < 2:
            raise ValueError(f"jobs={jobs}: a pool needs at least 2 workers (run a Runner)")
        ctx = multiprocessing.get_context("spawn")
        domains = ctx.Queue()
        for d in worker_domains(jobs):
            domains.put(d)
        self.jobs = jobs
        self.loaded: dict[Path, Run] = {}
        """The runs read by the workers right after recording them, by bag path."""
        self._running: dict[Future[tuple[RunRecord, Run | None]], str] = {}
        self._pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                                         initializer=_start_worker,
                                         initargs=(out, dict(plant), compose, domains))
        for _ in range(jobs):  # start every worker now: they import while stage 1 runs
            self._pool.submit(_warm)

    def submit(self, job: RunJob) -> Future[tuple[RunRecord, Run | None]]:
        """Start one run; its future gives the record and the run read from its bag."""
        future = self._pool.submit(_run_job, job)
        self._running[future] = job.label
        future.add_done_callback(lambda f: self._running.pop(f, None))
        return future

    def result(self, job: RunJob, future: Future[tuple[RunRecord, Run | None]]) -> RunRecord:
        """The record of a submitted job (its run kept in :attr:`loaded`)."""
        record, run = future.result()
        if run is not None:
            self.loaded[job.bag] = run
        return record

    def run_of(self, bag: Path) -> Run:
        """The run of a bag one of its workers recorded (read there), else read here."""
        run = self.loaded.get(bag)
        return load_run(bag) if run is None else run

    def call(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Run any picklable function on a worker (the animations, one GIF each)."""
        return self._pool.submit(fn, *args, **kwargs)

    def run_all(self, jobs: Sequence[RunJob],
                done: Callable[[int, RunRecord], None] | None = None) -> list[RunRecord]:
        """Run every job; ``done(index, record)`` as each ends (in the order they end).
        The first failure is raised once the runs already started have ended."""
        futures = {self.submit(j): i for i, j in enumerate(jobs)}
        records: dict[int, RunRecord] = {}
        failure: BaseException | None = None
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                records[i] = self.result(jobs[i], fut)
            except BaseException as exc:
                if failure is None:
                    failure = exc
                    for other in futures:
                        other.cancel()
                continue
            if done is not None:
                done(i, records[i])
        if failure is not None:
            raise failure
        return [records[i] for i in range(len(jobs))]

    def running(self) -> list[str]:
        """The labels of the runs under way."""
        return [label for f, label in list(self._running.items()) if f.running()]

    def stop_running(self, timeout: float = 60.0) -> None:
        """Stop the pool after an error or a signal: cancel the runs not started, send
        SIGINT to the workers (a run under way stops its graph in order, so its bag is
        complete), wait up to ``timeout`` seconds for them, then kill what is left."""
        import signal
        import time

        procs = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            if proc.is_alive() and proc.pid is not None:
                try:
                    os.kill(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout
        for proc in procs:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(5.0)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def run_jobs(jobs: Sequence[RunJob], runner: Runner, pool: RunPool | None,
             progress: Progress) -> list[RunRecord]:
    """The jobs on ``pool`` if there is one (their runs in ``pool.loaded``), else one
    after the other on ``runner``; prints a line as each ends."""
    ended = [0]

    def report(i: int, rec: RunRecord) -> None:
        ended[0] += 1
        progress(f"  run {ended[0]}/{len(jobs)}: {jobs[i].label}: {rec.sim_s:.1f} s simulated "
                 f"in {rec.wall_s:.1f} s")

    if pool is None:
        records = []
        for i, job in enumerate(jobs):
            progress(f"  starting {job.label}")
            records.append(job.run_on(runner))
            report(i, records[-1])
        return records
    progress(f"  {len(jobs)} runs, {pool.jobs} at a time (a ROS domain each)")
    return pool.run_all(jobs, report)
