"""Where the ANFIS trainer's time goes: the compiled loop's phases per epoch, and references.

``run() -> dict`` trains on Jang's Mackey-Glass set (``peers/mackey_glass.py``, 100
epochs, one BLAS thread: what ``train_anfis`` does by default) with a profiling build of
the compiled loop (``_cepoch.c`` with ``-DTSLA_PROFILE``: ``make bench`` builds it into
``benchmarks/out/``), whose phase timers sum each phase over the epochs:

- membership: the MF arguments and ``mu`` of every MF row, training and checking rows
  (gbellmf: one ``log`` and one ``exp`` per value, glibc's libmvec);
- firing: the firing strengths over the rules' shared prefixes, their sum, ``wbar``;
- pairs: the normal matrix's distinct products ``C = W2 Pu`` (81 x 15 sums over the 500
  training rows, the pair products formed in registers);
- cholesky: the scatter into ``A^T A``, its diagonal tests, LAPACK ``dpotrf``;
- solves: ``A^T y``, the triangular solves, one refinement with the true residual;
- output: ``yhat`` and the errors of every row;
- gradient: the premise gradient;
- step: the step, the step-size rule and the best-model copies.

Each timer is two ``clock_gettime`` calls (about 50 ns) per phase and epoch; the epoch is
timed without them (the normal build). The **references** are library calls on the same
shapes: BLAS ``dgemm`` for the pair products (``W2 @ Pu`` with ``W2`` formed beforehand,
as the numpy loop does it) and LAPACK ``dpotrf`` alone, and the numpy loop's epoch.
``python benchmarks/anfis_profile.py`` prints the table.
"""

from __future__ import annotations

import ctypes
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "peers"))
PROFILE_LIBRARY = HERE / "out" / "_cepoch_profile.so"
"""The profiling build (``make bench``, or ``make benchmarks/out/_cepoch_profile.so``)."""

EPOCHS = 100
PHASES = (
    ("membership", "membership: MF arguments, ln t^2, exp(b ln t^2), mu (1000 rows)"),
    ("firing", "firing strengths, their sum, wbar"),
    ("pairs", "normal matrix: the distinct pair products C = W2 Pu"),
    ("cholesky", "scatter into A^T A, its tests, LAPACK dpotrf"),
    ("solves", "A^T y, triangular solves, one refinement"),
    ("output", "outputs and errors (1000 rows)"),
    ("gradient", "premise gradient"),
    ("step", "step, step-size rule, best-model copies"),
)
"""(key, what) of each phase, in _cepoch.c's order."""


def _median_call(fn: Callable[[], Any], n: int = 2000) -> float:
    """Median over 5 batches of ``n`` calls of one call's time [s]."""
    fn()
    out = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        out.append((time.perf_counter() - t) / n)
    return statistics.median(out)


def _references() -> dict[str, Any]:
    """dgemm and dpotrf on the shapes of the pair products and the Cholesky, one thread [s]."""
    import mackey_glass
    from scipy.linalg import lapack

    from tsla_controllers.anfis import genfis_grid
    from tsla_controllers.anfis.kernel import Kernel
    from tsla_controllers.anfis.lsq import ConsequentSolver
    from tsla_controllers.anfis.threads import blas_threads

    Xt, yt, _, _ = mackey_glass.train_check()
    base = genfis_grid(Xt, 2, "gbellmf", yt)
    kern = Kernel(base.mf_types, base.n_mfs, base.rules, None, Xt, Xt.shape[0])
    wbar = np.ascontiguousarray(kern.forward(kern.pack(base.mf_params)).wbar)
    solver = ConsequentSolver(Xt, yt, base.n_rules, 1, base.rules, None)
    M = solver.normal_matrix(wbar).copy()
    W2, Pu, C = solver._W2, solver.Pu, solver._C
    with blas_threads(1):
        product = _median_call(lambda: np.matmul(W2, Pu, out=C))
        chol = _median_call(lambda: lapack.dpotrf(M, lower=0, clean=0, overwrite_a=0))
    return {"dgemm_s": product, "dpotrf_s": chol,
            "product_shape": f"({W2.shape[0]} x {W2.shape[1]}) @ ({Pu.shape[0]} x {Pu.shape[1]})",
            "cholesky_order": int(M.shape[0])}


def _train(kernel: str) -> Callable[[], Any]:
    import mackey_glass

    from tsla_controllers.anfis import train_anfis

    Xt, yt, Xc, yc = mackey_glass.train_check()
    return lambda: train_anfis(Xt, yt, epochs=EPOCHS, check=(Xc, yc), kernel=kernel)


def run(repeats: int = 5) -> dict[str, Any]:
    """Phases per epoch [s] (medians over ``repeats`` trainings), the epoch, the references."""
    from tsla_controllers.anfis import compiled

    if not PROFILE_LIBRARY.exists():
        return {"error": f"{PROFILE_LIBRARY.relative_to(HERE.parent)} is missing: `make bench` "
                         "builds it"}
    compiled_fit, numpy_fit = _train("compiled"), _train("numpy")
    compiled_fit(), numpy_fit()  # warm-up
    epoch = statistics.median(_timed(compiled_fit) for _ in range(repeats)) / EPOCHS
    numpy_epoch = statistics.median(_timed(numpy_fit) for _ in range(repeats)) / EPOCHS
    # the profiling build in place of the library, for these trainings only
    compiled._library.cache_clear()
    saved = compiled.LIBRARY
    compiled.LIBRARY = PROFILE_LIBRARY
    try:
        lib = compiled._library()
        assert lib is not None, f"{PROFILE_LIBRARY} does not load"
        out = (ctypes.c_double * len(PHASES))()
        lib[0].tsla_anfis_profile(out)  # reset
        runs = []
        for _ in range(repeats):
            compiled_fit()
            lib[0].tsla_anfis_profile(out)
            runs.append([v / EPOCHS for v in out])
    finally:
        compiled.LIBRARY = saved
        compiled._library.cache_clear()
    phases = {k: statistics.median(r[i] for r in runs) for i, (k, _) in enumerate(PHASES)}
    return {"epoch_s": epoch, "numpy_epoch_s": numpy_epoch, "phases_s": phases,
            "references": _references(), "epochs": EPOCHS, "repeats": repeats}


def _timed(fn: Callable[[], Any]) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def markdown(res: dict[str, Any], budget_s: float | None = None) -> str:
    """The table; ``budget_s``: the time per epoch a target allows (a line beside it)."""
    if "error" in res:
        return f"Profile not run: {res['error']}.\n"
    us = 1e6
    timed = sum(res["phases_s"].values())
    rows = ["| phase of the compiled loop (Mackey-Glass, per epoch) | time | share |",
            "|---|---|---|"]
    for key, what in PHASES:
        v = res["phases_s"][key]
        rows.append(f"| {what} | {v * us:.1f} us | {v / timed:.0%} |")
    rows.append(f"| **sum of the phases** (profiling build) | **{timed * us:.0f} us** | 100% |")
    ref = res["references"]
    lines = [
        *rows, "",
        f"One epoch of the normal build, timed whole: {res['epoch_s'] * us:.0f} us "
        f"({res['epoch_s'] * res['epochs'] * 1e3:.1f} ms a training, set-up included); the "
        f"numpy loop's: {res['numpy_epoch_s'] * us:.0f} us.",
        f"References on the same shapes, one thread: BLAS dgemm {ref['product_shape']} "
        f"{ref['dgemm_s'] * us:.0f} us (the pair products above: "
        f"{res['phases_s']['pairs'] * us:.0f} us, the products formed too); LAPACK dpotrf of "
        f"order {ref['cholesky_order']} {ref['dpotrf_s'] * us:.0f} us."]
    if budget_s is not None:
        lines.append(f"The 20x target allows {budget_s * us:.0f} us an epoch "
                     f"({budget_s * res['epochs'] * 1e3:.1f} ms a training).")
    lines.append(f"Phase timers in a profiling build, {res['repeats']} trainings of "
                 f"{res['epochs']} epochs (`python benchmarks/anfis_profile.py`).")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown(run()))
