"""What every peer runner shares: options, thread limits, timing and the JSON it prints.

A runner trains one peer package on Jang's Mackey-Glass set (:mod:`mackey_glass`) with
the closest configuration the package offers to TS-LA's (4 inputs, 2 MFs each, 16 rules,
hybrid learning, full batch, ``--epochs`` epochs), ``--repeats`` times, and prints one JSON
object on stdout::

    {"peer": ..., "version": ..., "config": {...}, "threads": "default" | 1,
     "times_s": [...], "median_s": ..., "cpu_s": ..., "check_rmse": ..., "train_rmse": ...}

``times_s`` are wall-clock training times (``fit`` only, data already in memory, after
one untimed 1-epoch warm-up fit); ``cpu_s`` the median CPU time of the process (all its
threads) over the same fits. The RMSEs
are those of the model the last repeat returned (the runners seed everything, so every
repeat trains the same model). Runs in ``benchmarks/.venv-peers`` (numpy, threadpoolctl and
the peers), never in the project's environment.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mackey_glass


def options(description: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", default="default", choices=["default", "1"],
                   help="BLAS / torch threads: the package's default, or one")
    return p.parse_args()


def thread_limit(threads: str) -> AbstractContextManager[Any]:
    """One thread for every BLAS (and torch, if loaded), or leave the defaults."""
    if threads == "default":
        return nullcontext()
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1)


def rmse(y: np.ndarray, yhat: np.ndarray) -> float:
    e = np.asarray(y, dtype=float).ravel() - np.asarray(yhat, dtype=float).ravel()
    return math.sqrt(float(np.mean(e * e)))


def run(peer: str, version: str, config: dict[str, Any],
        fit: Callable[[np.ndarray, np.ndarray, int], Callable[[np.ndarray], np.ndarray]]
        ) -> None:
    """Time ``fit(X, y, epochs) -> predict`` and print the JSON record (module docstring)."""
    args = options(f"train {peer} on Mackey-Glass")
    Xt, yt, Xc, yc = mackey_glass.train_check()
    config = {**config, "epochs": args.epochs}
    times, cpus = [], []
    predict: Callable[[np.ndarray], np.ndarray] | None = None
    with thread_limit(args.threads):
        fit(Xt, yt, 1)  # warm-up, untimed: first-call set-up (torch's above all)
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            predict = fit(Xt, yt, args.epochs)
            cpus.append(time.process_time() - c0)
            times.append(time.perf_counter() - t0)
        assert predict is not None
        record = {"peer": peer, "version": version, "config": config,
                  "threads": args.threads if args.threads == "default" else 1,
                  "times_s": times, "median_s": statistics.median(times),
                  "cpu_s": statistics.median(cpus),
                  "check_rmse": rmse(yc, predict(Xc)), "train_rmse": rmse(yt, predict(Xt))}
    print(json.dumps(record))
