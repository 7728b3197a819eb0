"""ANFIS training beside the peers, and the CLI's start-up.

``run() -> dict`` measures, in one run:

- **ours** (``tsla_controllers.anfis.train_anfis``) on Jang's Mackey-Glass set
  (``peers/mackey_glass.py``: 4 inputs, 2 gbellmf each, 16 rules, 500 training / 500
  checking pairs, 100 epochs) and in the paper's configuration (4 inputs, 2 gbellmf,
  16 rules, 50 epochs, 500 training / 91 checking samples of LQR-like data), as it runs by
  default (the compiled loop, BLAS pinned to one thread), with BLAS unpinned
  (``blas_threads=None``, what every caller got before the pinning) and with the numpy
  loop (``kernel="numpy"``);
- **the peers**, each in ``benchmarks/.venv-peers`` (``make peers``) by its runner
  (``peers/run_*.py``), on the same Mackey-Glass data with the closest configuration it
  offers, with its default threading and with one thread; skipped, with a note, if that
  environment is missing;
- **where our time goes** (:mod:`anfis_profile`): the trainer's phases per epoch, and the
  floor of its two library calls, beside the time per epoch the 20x target allows;
- **the CLI**: ``tsla --help``, and ``tsla train`` on a paper-sized CSV (6001 samples of
  LQR-like data, 500 / 91 drawn), without and with the learning-curve plot.

Times are medians of ``repeats`` wall-clock runs with their CPU time beside them (the
machine may be shared: the load average is recorded). This machine's speed also varies
from process to process (the same training took 16 or 23 ms in consecutive processes, on
an idle machine), so ours run in ``PROCESSES`` processes and the fastest peer configuration
in as many, and each side's figure is its fastest process's median (the medians of the
others are kept beside it). Ratios are a peer's time (and CPU time) over ours as
``train_anfis`` runs by default, measured in the same run.
``markdown(results)`` formats the section; ``python benchmarks/bench_anfis.py`` prints it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import anfis_profile
import numpy as np
from records import Figure

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PEERS_DIR = HERE / "peers"
PEERS_PYTHON = HERE / ".venv-peers" / "bin" / "python"
PEERS = {"anfis-toolbox": "run_anfis_toolbox.py", "torchanfis": "run_torchanfis.py",
         "xanfis": "run_xanfis.py"}
"""Peer package -> its runner in ``peers/``."""
TARGET_FACTOR = 20.0
"""The target: ours at least this many times faster than the fastest peer."""
OURS_REPEATS = 11
"""Trainings of ours per figure and process (the median is taken)."""
PROCESSES = 3
"""Processes for ours and for the fastest peer (module docstring)."""
K_LQR = np.array([-34.641, -20.726, 67.034, 13.088])
"""An LQR gain of the paper's plant: the LQR-like targets of the paper configuration."""

sys.path.insert(0, str(PEERS_DIR))


def _timed(fn: Callable[[], Any], repeats: int) -> tuple[list[float], list[float], Any]:
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        cpus.append(time.process_time() - c)
        walls.append(time.perf_counter() - w)
    return walls, cpus, out


def paper_data(n: int = 591, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """LQR-like samples ``[x, xdot, phi, phidot] -> u = -K x + noise`` (as benchmarks/run.py)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 4)) * [0.05, 0.2, 0.05, 0.3]
    return X, -X @ K_LQR + 0.01 * rng.normal(size=n)


def bench_ours(repeats: int = 3) -> dict[str, Any]:
    """Our trainer: Mackey-Glass 100 epochs and the paper configuration, pinned / unpinned."""
    import mackey_glass

    from tsla_controllers.anfis import train_anfis

    Xt, yt, Xc, yc = mackey_glass.train_check()
    X, y = paper_data()
    cases = {"mg100": (Xt, yt, Xc, yc, 100), "paper50": (X[:500], y[:500], X[500:], y[500:], 50)}
    out: dict[str, Any] = {}
    for name, (A, b, Ac, bc, epochs) in cases.items():
        for label, threads, kernel in (("pinned", 1, "auto"), ("unpinned", None, "auto"),
                                       ("numpy", 1, "numpy")):
            train_anfis(A, b, epochs=2, check=(Ac, bc), blas_threads=threads,
                        kernel=kernel)  # warm-up

            def fit(A: Any = A, b: Any = b, Ac: Any = Ac, bc: Any = bc, epochs: int = epochs,
                    threads: int | None = threads, kernel: str = kernel) -> Any:
                return train_anfis(A, b, epochs=epochs, check=(Ac, bc), blas_threads=threads,
                                   kernel=kernel)

            walls, cpus, res = _timed(fit, repeats)
            out[f"{name}_{label}"] = {
                "times_s": walls, "median_s": statistics.median(walls),
                "cpu_s": statistics.median(cpus), "check_rmse": res.best_check_rmse,
                "train_rmse": res.best_train_rmse, "epochs": epochs,
                "best_epoch": res.best_epoch, "kernel": res.options["kernel"]}
    return out


def _fastest_process(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The record with the shortest median, with every process's median beside it."""
    best = dict(min(records, key=lambda r: r["median_s"]))
    best["process_medians_s"] = [r["median_s"] for r in records]
    return best


def bench_ours_processes(repeats: int, processes: int = PROCESSES) -> dict[str, Any]:
    """:func:`bench_ours` in ``processes`` fresh processes: per figure, the fastest one."""
    runs = []
    for _ in range(processes):
        proc = subprocess.run([sys.executable, str(Path(__file__)), "--ours-only",
                               "--repeats", str(repeats)], capture_output=True, text=True,
                              check=True, cwd=HERE)
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return {k: _fastest_process([r[k] for r in runs]) for k in runs[0]}


def bench_peer(peer: str, threads: str, repeats: int = 3, epochs: int = 100,
               timeout: float = 900.0) -> dict[str, Any]:
    """One peer's runner in the peers' environment: its JSON record, or an ``error``."""
    if not PEERS_PYTHON.exists():
        return {"peer": peer, "error": f"{PEERS_PYTHON.relative_to(ROOT)} is missing: run "
                                       "`make peers`"}
    cmd = [str(PEERS_PYTHON), str(PEERS_DIR / PEERS[peer]), "--epochs", str(epochs),
           "--repeats", str(repeats), "--threads", threads]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              cwd=PEERS_DIR)
    except subprocess.TimeoutExpired:
        return {"peer": peer, "threads": threads, "error": f"timed out after {timeout:g} s"}
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        return {"peer": peer, "threads": threads, "error": f"exit {proc.returncode}: {tail[0]}"}
    record: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return record


def _tsla(args: list[str], repeats: int) -> dict[str, Any]:
    tsla = ROOT / ".venv" / "bin" / "tsla"
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([str(tsla), *args], capture_output=True, check=True, cwd=ROOT)
        walls.append(time.perf_counter() - t)
    return {"times_s": walls, "median_s": statistics.median(walls)}


def bench_cli(help_repeats: int = 10, train_repeats: int = 3) -> dict[str, Any]:
    """``tsla --help`` and ``tsla train`` on a paper-sized CSV (with and without the plot)."""
    out: dict[str, Any] = {"help": _tsla(["--help"], help_repeats)}
    with tempfile.TemporaryDirectory() as tmp:
        X, y = paper_data(6001, seed=3)
        csv = Path(tmp) / "lqr.csv"
        rows = ["x,xdot,phi,phidot,force"] + [",".join(repr(float(v)) for v in (*x, u))
                                               for x, u in zip(X, y)]
        csv.write_text("\n".join(rows) + "\n")
        model = str(Path(tmp) / "m.json")
        base = ["train", "--csv", str(csv), "-o", model, "-q", "--overwrite"]
        out["train_no_plot"] = _tsla([*base, "--no-plot"], train_repeats)
        out["train_plot"] = _tsla(base, train_repeats)
        out["train_samples"] = len(y)
    return out


def _environment() -> dict[str, Any]:
    from threadpoolctl import threadpool_info

    blas = [{k: i.get(k) for k in ("internal_api", "version", "num_threads", "architecture")}
            for i in threadpool_info() if i.get("user_api") == "blas"]
    return {"cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0], "blas": blas,
            "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE")}


def run(repeats: int = 3, peers: tuple[str, ...] = tuple(PEERS),
        peer_threads: tuple[str, ...] = ("default", "1"), cli: bool = True) -> dict[str, Any]:
    """Every figure of the section (module docstring)."""
    env_before = _environment()
    # ours take tens of milliseconds: a median of 3 swung 52-83 ms on this shared machine,
    # so they get at least OURS_REPEATS (the peers, seconds each, keep ``repeats``)
    ours = bench_ours_processes(max(repeats, OURS_REPEATS))
    peer_runs = [bench_peer(p, t, repeats) for p in peers for t in peer_threads]
    fastest = fastest_peer({"peers": peer_runs})
    if fastest is not None:  # as many processes as ours, the fastest process's figure
        more = [bench_peer(fastest["peer"], "1" if fastest["threads"] == 1 else "default",
                           repeats) for _ in range(PROCESSES - 1)]
        i = peer_runs.index(fastest)
        peer_runs[i] = _fastest_process([fastest, *[r for r in more if "error" not in r]])
    ratios = []
    mine = ours["mg100_pinned"]  # what train_anfis does by default
    for r in peer_runs:
        if "error" in r:
            continue
        ratios.append({"peer": r["peer"], "threads": r["threads"],
                       "time_ratio": r["median_s"] / mine["median_s"],
                       "cpu_ratio": r["cpu_s"] / mine["cpu_s"],
                       "check_rmse_ratio": r["check_rmse"] / mine["check_rmse"]})
    return {"environment": env_before, "ours": ours, "peers": peer_runs, "ratios": ratios,
            "profile": anfis_profile.run(), "cli": bench_cli() if cli else None,
            "load_avg_1min_after": os.getloadavg()[0], "repeats": repeats}


def fastest_peer(results: dict[str, Any]) -> dict[str, Any] | None:
    """The peer run with the shortest median training time (None if none ran)."""
    ok = [r for r in results["peers"] if "error" not in r]
    return min(ok, key=lambda r: r["median_s"]) if ok else None


def threads_label(threads: object) -> str:
    """A peer run's ``threads`` (1 or "default") as the tables print it."""
    return "1 thread" if threads == 1 else "default threads"


def figures(results: dict[str, Any]) -> tuple[Figure, ...]:
    """The section's targets: ours against the fastest peer (time, checking RMSE) and the
    paper configuration."""
    mine, paper = results["ours"]["mg100_pinned"], results["ours"]["paper50_pinned"]
    figs = [Figure("paper configuration (50 epochs), ours", paper["median_s"], "s",
                   target=0.05, target_text="< 50 ms", lower_is_better=True)]
    peer = fastest_peer(results)
    if peer is not None:
        who = f"{peer['peer']} ({threads_label(peer['threads'])})"
        figs[:0] = [
            Figure("Mackey-Glass 100 epochs, ours (time / fastest peer's)", mine["median_s"],
                   "s", peer["median_s"], f"fastest peer, {who}",
                   target=1.0 / TARGET_FACTOR, target_text="<= 1/20 (20x faster)",
                   lower_is_better=True),
            Figure("Mackey-Glass checking RMSE, ours / that peer's", mine["check_rmse"], "",
                   peer["check_rmse"], who, target=1.0, target_text="<= 1 (equal or lower)",
                   lower_is_better=True)]
    return tuple(figs)


def _processes(results: dict[str, Any]) -> str:
    """Every process's median of ours and of the peer that ran in several."""
    runs = [("ours", results["ours"]["mg100_pinned"])]
    runs += [(f"{p['peer']} ({threads_label(p['threads'])})", p) for p in results["peers"]
             if "process_medians_s" in p]
    return "; ".join(f"{who}: " + ", ".join(_t(v) for v in r.get("process_medians_s", []))
                     for who, r in runs)


def _t(v: float) -> str:
    return f"{v * 1e3:.0f} ms" if v < 1.0 else f"{v:.2f} s"


def markdown(results: dict[str, Any]) -> str:
    """The section's tables (Markdown)."""
    o, env = results["ours"], results["environment"]
    n = results["repeats"]
    lines = [
        f"Machine: {env['cpus']} cores, load average {env['load_avg_1min']:.1f} before and "
        f"{results['load_avg_1min_after']:.1f} after; BLAS "
        + ", ".join(f"{b['internal_api']} {b['version']} ({b['architecture']}, "
                    f"{b['num_threads']} threads)" for b in env["blas"]) + ".", "",
        f"Mackey-Glass (Jang 1993): 4 inputs, 2 MFs each, 16 rules, 500 training / 500 "
        f"checking pairs, 100 epochs; median of {max(n, OURS_REPEATS)} trainings of ours and "
        f"{n} of each peer, CPU time beside it; ours and the fastest peer configuration in "
        f"{PROCESSES} processes each, the fastest process's median ({_processes(results)}).",
        "",
        "| implementation | threads | training time | CPU | checking RMSE | time (CPU) / ours |",
        "|---|---|---|---|---|---|",
        f"| TS-LA `train_anfis` (gbellmf, grid, hybrid; {o['mg100_pinned']['kernel']} loop) | "
        f"1 (default) | {_t(o['mg100_pinned']['median_s'])} | {_t(o['mg100_pinned']['cpu_s'])}"
        f" | {o['mg100_pinned']['check_rmse']:.5f} | 1 |",
        f"| TS-LA `train_anfis(kernel=\"numpy\")` | 1 | {_t(o['mg100_numpy']['median_s'])} | "
        f"{_t(o['mg100_numpy']['cpu_s'])} | {o['mg100_numpy']['check_rmse']:.5f} | "
        f"{o['mg100_numpy']['median_s'] / o['mg100_pinned']['median_s']:.1f}x |",
        f"| TS-LA `train_anfis(blas_threads=None)` | BLAS default | "
        f"{_t(o['mg100_unpinned']['median_s'])} | {_t(o['mg100_unpinned']['cpu_s'])} | "
        f"{o['mg100_unpinned']['check_rmse']:.5f} | "
        f"{o['mg100_unpinned']['median_s'] / o['mg100_pinned']['median_s']:.1f}x |"]
    ratio = {(r["peer"], r["threads"]): r for r in results["ratios"]}
    notes = []
    for r in results["peers"]:
        if "error" in r:
            notes.append(f"{r['peer']}: not run ({r['error']})")
            continue
        threads = "1" if r["threads"] == 1 else "package default"
        q = ratio[(r["peer"], r["threads"])]
        cfg = r["config"]
        lines.append(f"| {r['peer']} {r['version']} ({cfg.get('mf')}, "
                     f"{cfg.get('optimizer', cfg.get('training'))}) | {threads} | "
                     f"{_t(r['median_s'])} | {_t(r['cpu_s'])} | {r['check_rmse']:.5f} | "
                     f"{q['time_ratio']:.0f}x ({q['cpu_ratio']:.0f}x) |")
    lines += ["", "Paper configuration (4 inputs, 2 gbellmf, 16 rules, 50 epochs, 500 / 91 "
              "samples of LQR-like data):", "",
              "| TS-LA `train_anfis` | training time | CPU | checking RMSE |", "|---|---|---|---|",
              f"| BLAS pinned to 1 thread (default) | {_t(o['paper50_pinned']['median_s'])} | "
              f"{_t(o['paper50_pinned']['cpu_s'])} | {o['paper50_pinned']['check_rmse']:.5f} |",
              f"| `blas_threads=None` | {_t(o['paper50_unpinned']['median_s'])} | "
              f"{_t(o['paper50_unpinned']['cpu_s'])} | "
              f"{o['paper50_unpinned']['check_rmse']:.5f} |",
              f"| `kernel=\"numpy\"` | {_t(o['paper50_numpy']['median_s'])} | "
              f"{_t(o['paper50_numpy']['cpu_s'])} | {o['paper50_numpy']['check_rmse']:.5f} |"]
    prof = results.get("profile")
    if prof and "error" in prof:
        lines += ["", f"Where our time goes: not profiled ({prof['error']})."]
    elif prof:
        peer = fastest_peer(results)
        budget = None if peer is None else peer["median_s"] / TARGET_FACTOR / prof["epochs"]
        lines += ["", "Where our time goes (Mackey-Glass, one BLAS thread):", "",
                  anfis_profile.markdown(prof, budget).rstrip()]
    cli = results.get("cli")
    if cli:
        lines += ["", "| CLI | wall time (median) |", "|---|---|",
                  f"| `tsla --help` ({len(cli['help']['times_s'])} runs) | "
                  f"{_t(cli['help']['median_s'])} |",
                  f"| `tsla train` on a {cli['train_samples']}-sample CSV, paper "
                  f"configuration, `--no-plot` | {_t(cli['train_no_plot']['median_s'])} |",
                  f"| the same with the learning-curve plot (matplotlib) | "
                  f"{_t(cli['train_plot']['median_s'])} |"]
    lines += ["", "Each peer trains on the same data in its own environment "
              "(`benchmarks/.venv-peers`, `make peers`) with the closest configuration it "
              "offers (`benchmarks/peers/run_*.py` say which); time / ours: the peer's median "
              "(CPU time) over ours as `train_anfis` runs by default, same run."]
    lines += [f"- {x}" for x in notes]
    return "\n".join(lines) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--peers", nargs="*", default=list(PEERS), choices=list(PEERS))
    p.add_argument("--peer-threads", nargs="*", default=["default", "1"],
                   choices=["default", "1"])
    p.add_argument("--no-cli", action="store_true")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--ours-only", action="store_true",
                   help="only time ours, in this process, and print the JSON")
    a = p.parse_args()
    if a.ours_only:
        print(json.dumps(bench_ours(a.repeats)))
        return 0
    res = run(a.repeats, tuple(a.peers), tuple(a.peer_threads), cli=not a.no_cli)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
