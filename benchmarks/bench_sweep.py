"""Sweep benchmark: the batched offline core against the per-case core and python-control.

``run() -> dict`` measures, in one run:

- **throughput**: 10,000 ten-second runs (200 Hz, 5 RK4 sub-steps, LQR, the robustness
  study's knock on the pole) as a sweep (100 x 100 grid of pole mass x length, x0.5-x1.5),
  in process with one worker per core; runs per minute;
- **the same 100 cases** (seeded random pole mass, length and cart friction) on three
  paths: the batched core (one batch, one process), the per-case core
  (``tsla_plant.integrate.integrate`` with the same ``LqrController``), and python-control
  (``nlsys`` of the nonlinear plant, ``input_output_response`` over each 5 ms tick with the
  command held: the sampled loop one system at a time);
- **accuracy made equal**: every path is compared with a tight reference (``solve_ivp``
  DOP853, rtol = atol = 1e-13, over each tick with the same held inputs) on the first
  ``accuracy_cases`` cases; python-control's RK45 tolerance is the loosest of
  :data:`PC_RTOLS` whose error is no larger than the batched core's (max |error| of theta
  and x over the run);
- **Dask**: a small sweep on a ``LocalCluster`` (127.0.0.1, 2 worker processes) gives a
  table identical, value for value, to the in-process path.

``markdown(results)`` formats the section for ``benchmarks/results.md``;
``python benchmarks/bench_sweep.py`` prints both (about 3 minutes on 2 cores, most of it
python-control).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from typing import Any

import numpy as np

PC_RTOLS = (1e-3, 1e-4, 1e-6, 1e-8, 1e-10)
"""python-control (RK45) relative tolerances tried, loosest first (atol = rtol / 100)."""


def _spec(n_side: int, controllers: list[str], **extra: Any) -> Any:
    from tsla_tools.sweep import parse_spec

    data = {"name": f"bench_{n_side}x{n_side}", "mode": "grid",
            "parameters": {"model.pole_mass": {"scale": [0.5, 1.5], "count": n_side},
                           "model.pole_length": {"scale": [0.5, 1.5], "count": n_side}},
            "controllers": controllers, "duration": 10.0, "rate_hz": 200.0, "substeps": 5,
            "track_limit": 1.0, "confirm_above": 10**7, **extra}
    return parse_spec(data, "<bench>")


class CpuMeter:
    """CPU time of this process and of every descendant while the block runs [s].

    The sweep's pool workers are children of a forkserver that outlives them and reaps
    them, so neither this process's rusage of its reaped children nor a look at the end
    sees their CPU: a thread samples every descendant's CPU times every ``period`` s
    (a worker's last ``period`` s may be missed: the figure errs low by at most that).
    """

    def __init__(self, period: float = 0.1) -> None:
        self.period = period
        self.cpu_s = 0.0
        self._first: dict[int, float] = {}
        self._last: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _sample(self) -> None:
        import psutil

        for child in psutil.Process().children(recursive=True):
            try:
                t = child.cpu_times()
            except psutil.Error:
                continue
            self._first.setdefault(child.pid, t.user + t.system)
            self._last[child.pid] = t.user + t.system

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()

    def __enter__(self) -> CpuMeter:
        self._sample()
        self._started = set(self._first)
        self._own = time.process_time()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()
        kids = sum(last - (self._first[pid] if pid in self._started else 0.0)
                   for pid, last in self._last.items())
        self.cpu_s = time.process_time() - self._own + kids


def _load() -> float:
    return os.getloadavg()[0]


def bench_throughput(n_side: int = 100) -> dict[str, Any]:
    """Wall-clock runs per minute, and the CPU time they took (the machine may be shared:
    ``cpu_runs_per_min`` = runs per minute that ``workers`` idle cores would give)."""
    from tsla_tools.sweep import run_sweep

    spec = _spec(n_side, ["lqr"])
    workers = os.cpu_count() or 1
    load = _load()
    with CpuMeter() as meter:
        t = time.perf_counter()
        res = run_sweep(spec, None, progress=False)
        wall = time.perf_counter() - t
    cpu = meter.cpu_s
    return {"runs": spec.n_runs, "wall_s": wall, "cpu_s": cpu,
            "runs_per_min": spec.n_runs / wall * 60,
            "cpu_runs_per_min": spec.n_runs / (cpu / workers) * 60, "workers": workers,
            "load_before": load, "stable_fraction": res.stable_fraction("lqr")}


def _cases(n: int, seed: int = 7) -> list[Any]:
    from tsla_plant.params import PendulumParams

    rng = np.random.default_rng(seed)
    p0 = PendulumParams()
    out = []
    for _ in range(n):
        km, kl, kb = rng.uniform(0.7, 1.3), rng.uniform(0.7, 1.3), rng.uniform(0.5, 2.0)
        out.append(p0.replace(pole_mass=p0.pole_mass * km, pole_length=p0.pole_length * kl,
                              pole_inertia=p0.pole_inertia * (km * kl**2),
                              cart_friction=p0.cart_friction * kb))
    return out


def _sampled(p: Any, ctrl: Any, sched: Any, step: Any, ticks: int) -> np.ndarray:
    """The sampled loop with a per-tick integrator ``step(s, tk, u, tau) -> s``."""
    from tsla_plant.dynamics import to_deviation

    s = np.array([0.0, 0.0, math.pi, 0.0])
    out = [s]
    for k in range(ticks):
        tk = k / 200.0
        u = float(ctrl.compute(tk, to_deviation(s)))
        s = step(p, s, tk, u, sched.value(tk)[1])
        out.append(s)
    return np.array(out)


def _reference_step(p: Any, s: np.ndarray, tk: float, u: float, tau: float) -> np.ndarray:
    from scipy.integrate import solve_ivp

    from tsla_plant.dynamics import accelerations

    def rhs(t: float, y: np.ndarray) -> list[float]:
        xdd, tdd = accelerations(p, y[1], y[2], y[3], u, tau)
        return [y[1], xdd, y[3], tdd]

    r = solve_ivp(rhs, (tk, tk + 0.005), s, method="DOP853", rtol=1e-13, atol=1e-13)
    out: np.ndarray = r.y[:, -1]
    return out


def _pc_step(rtol: float) -> Any:
    import control

    from tsla_plant.dynamics import accelerations

    systems: dict[int, Any] = {}

    def step(p: Any, s: np.ndarray, tk: float, u: float, tau: float) -> np.ndarray:
        sys_ = systems.get(id(p))
        if sys_ is None:
            def upd(t: float, x: np.ndarray, uu: np.ndarray, params: Any) -> np.ndarray:
                xdd, tdd = accelerations(p, x[1], x[2], x[3], uu[0], uu[1])
                return np.array([x[1], xdd, x[3], tdd])

            sys_ = systems[id(p)] = control.nlsys(upd, None, inputs=["F", "tau"], states=4,
                                                  outputs=4, name=f"cartpole{len(systems)}")
        r = control.input_output_response(
            sys_, [tk, tk + 0.005], U=np.array([[u, u], [tau, tau]]), X0=s,
            solve_ivp_method="RK45", solve_ivp_kwargs={"rtol": rtol, "atol": rtol * 1e-2})
        out: np.ndarray = r.states[:, -1]
        return out

    return step


def _error(a: np.ndarray, ref: np.ndarray) -> float:
    """max |error| of theta [rad] and x [m] over the run."""
    return float(max(np.max(np.abs(a[:, 2] - ref[:, 2])), np.max(np.abs(a[:, 0] - ref[:, 0]))))


def bench_same_cases(n: int = 100, accuracy_cases: int = 3) -> dict[str, Any]:
    from tsla_controllers.batch import batch_law
    from tsla_controllers.lqr import LqrController
    from tsla_plant.batch import BatchPlant, simulate
    from tsla_plant.batch_inputs import BatchDisturbance
    from tsla_plant.disturbance import DisturbanceSchedule, Impulse
    from tsla_plant.integrate import integrate

    cases = _cases(n)
    sched = DisturbanceSchedule([Impulse(0.3, 0.1, "pole", time=1.0)])
    ticks = 2000
    ctrl = LqrController()  # designed on the nominal plant
    t, c = time.perf_counter(), time.process_time()
    bt = simulate(BatchPlant.from_params(cases), batch_law(ctrl, n), 10.0,
                  disturbance=BatchDisturbance.shared(sched, ticks, 200.0))
    t_batch, c_batch = time.perf_counter() - t, time.process_time() - c
    t, c = time.perf_counter(), time.process_time()
    per_case = [integrate(10.0, p, controller=ctrl, disturbance=sched.value).states
                for p in cases]
    t_case, c_case = time.perf_counter() - t, time.process_time() - c
    same = max(float(np.max(np.abs(bt.case(i).states - per_case[i]))) for i in range(n))
    refs = [_sampled(p, ctrl, sched, _reference_step, ticks) for p in cases[:accuracy_cases]]
    err_batch = max(_error(bt.case(i).states, refs[i]) for i in range(accuracy_cases))
    chosen, err_pc = PC_RTOLS[-1], math.inf
    for rtol in PC_RTOLS:
        step = _pc_step(rtol)
        err = max(_error(_sampled(p, ctrl, sched, step, ticks), r)
                  for p, r in zip(cases[:accuracy_cases], refs))
        if err <= err_batch:
            chosen, err_pc = rtol, err
            break
    step = _pc_step(chosen)
    t, c = time.perf_counter(), time.process_time()
    pcs = [_sampled(p, ctrl, sched, step, ticks) for p in cases]
    t_pc, c_pc = time.perf_counter() - t, time.process_time() - c
    if not math.isfinite(err_pc):
        err_pc = _error(pcs[0], refs[0])
    return {"cases": n, "batched_s": t_batch, "per_case_s": t_case, "python_control_s": t_pc,
            "batched_cpu_s": c_batch, "per_case_cpu_s": c_case, "python_control_cpu_s": c_pc,
            "speedup_vs_per_case": t_case / t_batch, "speedup_vs_python_control": t_pc / t_batch,
            "cpu_speedup_vs_per_case": c_case / c_batch,
            "cpu_speedup_vs_python_control": c_pc / c_batch,
            "batched_equals_per_case_max_abs": same, "accuracy_cases": accuracy_cases,
            "error_batched": err_batch, "error_python_control": err_pc,
            "python_control_rtol": chosen}


def bench_dask(n_side: int = 20) -> dict[str, Any]:
    from distributed import LocalCluster

    from tsla_tools.sweep import run_sweep, worker_env

    spec = _spec(n_side, ["lqr", "pid"])
    t = time.perf_counter()
    local = run_sweep(spec, None, progress=False)
    t_local = time.perf_counter() - t
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, env=worker_env()) as cluster:
        t = time.perf_counter()
        remote = run_sweep(spec, None, scheduler=cluster.scheduler_address, progress=False)
        t_dask = time.perf_counter() - t
    identical = set(local.table) == set(remote.table) and all(
        _equal(local.table[k], remote.table[k]) for k in local.table)
    return {"runs": spec.n_runs, "in_process_s": t_local, "dask_s": t_dask,
            "identical": identical}


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        return bool(np.array_equal(a, b, equal_nan=True))
    return bool(np.array_equal(a, b))


def run() -> dict[str, Any]:
    """Every sweep figure (see the module docstring)."""
    return {"throughput": bench_throughput(), "same_cases": bench_same_cases(),
            "dask": bench_dask()}


def markdown(results: dict[str, Any]) -> str:
    """The ``## Sweep`` section of ``benchmarks/results.md``."""
    th, sc, dk = results["throughput"], results["same_cases"], results["dask"]
    batch_ms = th["cpu_s"] / th["runs"] * 1e3
    case_ms = sc["per_case_cpu_s"] / sc["cases"] * 1e3
    lines = [
        "## Sweep (batched offline core, `tsla sweep`)", "",
        f"Load average before the throughput run: {th['load_before']:.1f} on "
        f"{th['workers']} cores; the CPU-time figures do not depend on other processes.", "",
        "| figure | wall clock | CPU time |", "|---|---|---|",
        f"| ten-second runs per minute (200 Hz, 5 sub-steps, LQR, knock; {th['runs']:,} "
        f"runs, {th['workers']} processes; CPU column: {th['workers']} idle cores) | "
        f"{th['runs_per_min']:,.0f} | {th['cpu_runs_per_min']:,.0f} |",
        f"| same {sc['cases']} cases: batched core, one process | {sc['batched_s']:.2f} s | "
        f"{sc['batched_cpu_s']:.2f} s |",
        f"| same {sc['cases']} cases: per-case core (`integrate`) | {sc['per_case_s']:.2f} s "
        f"({sc['speedup_vs_per_case']:.1f}x) | {sc['per_case_cpu_s']:.2f} s "
        f"({sc['cpu_speedup_vs_per_case']:.1f}x) |",
        f"| same {sc['cases']} cases: python-control `nlsys` + `input_output_response` per "
        f"tick (RK45, rtol {sc['python_control_rtol']:g}) | {sc['python_control_s']:.1f} s "
        f"({sc['speedup_vs_python_control']:.0f}x) | {sc['python_control_cpu_s']:.1f} s "
        f"({sc['cpu_speedup_vs_python_control']:.0f}x) |",
        f"| CPU per run: batched at {th['runs']:,} runs / per-case core | "
        f"{batch_ms:.2f} ms / {case_ms:.1f} ms | ({case_ms / batch_ms:.0f}x) |",
        f"| batched vs per-case trajectories, max abs difference | "
        f"{sc['batched_equals_per_case_max_abs']:.1e} | |",
        f"| error vs DOP853 reference (rtol 1e-13), max abs theta/x, {sc['accuracy_cases']} "
        f"cases: batched / python-control | {sc['error_batched']:.1e} / "
        f"{sc['error_python_control']:.1e} | |",
        f"| Dask LocalCluster (2 workers) vs in process, {dk['runs']} runs | "
        f"{'identical' if dk['identical'] else 'DIFFERENT'} per-case table "
        f"({dk['dask_s']:.1f} s vs {dk['in_process_s']:.1f} s) | |",
        "",
        "Speed-ups in brackets: time of that path / time of the batched core, same run.",
        "Accuracy made equal: each path is compared with a tight reference (solve_ivp DOP853, "
        "rtol = atol = 1e-13, over each 5 ms tick with the same held command and torque); "
        "python-control's tolerance is the loosest whose error is no larger than the batched "
        "core's 5-sub-step RK4. The per-case core is the same arithmetic as the batched one.",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    res = run()
    print(res, file=sys.stderr)
    print(markdown(res))
