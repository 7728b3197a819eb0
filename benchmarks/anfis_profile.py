"""Where the ANFIS trainer's time goes: its phases per epoch, and the floor under them.

``run() -> dict`` trains on Jang's Mackey-Glass set (``peers/mackey_glass.py``, 100
epochs, one BLAS thread: what ``train_anfis`` does by default) with timers around the
trainer's phases, installed for the measurement and removed after it:

- ``Kernel.forward`` (memberships, firing strengths, normalisation; training and
  checking rows), and inside it ``ProductTree.evaluate`` (the firing strengths);
- ``ConsequentSolver.solve_centred`` (the consequents' least squares), and inside it
  ``normal_matrix`` (pair products, the BLAS product ``C = W2 Pu``, the scatter) and
  LAPACK's ``dpotrf`` (the Cholesky factorisation); the rest of the solve is the right-hand
  side, the triangular solves and the refinement with the true residual;
- ``Kernel.premise_gradient``;
- the loop itself: everything else in ``_epochs`` (outputs, errors, best-model copies,
  the step, the step-size rule), as the total minus the timed phases.

Each timer adds about 0.3 us a call; the total is timed without them. The **floor** is
what the two library calls of every epoch take alone, on the same shapes: the
normal-matrix product and the Cholesky factorisation, which no rearrangement of the
Python around them removes. ``python benchmarks/anfis_profile.py`` prints the table.
"""

from __future__ import annotations

import contextlib
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "peers"))

EPOCHS = 100
PHASES = (
    ("forward", "Kernel.forward: memberships, firing strengths, normalisation", ""),
    ("tree", "of which ProductTree.evaluate: the firing strengths", "forward"),
    ("solve", "ConsequentSolver.solve_centred: the consequents' least squares", ""),
    ("normal", "of which normal_matrix: pair products, BLAS C = W2 Pu, scatter", "solve"),
    ("dpotrf", "of which LAPACK dpotrf: the Cholesky factorisation", "solve"),
    ("gradient", "Kernel.premise_gradient", ""),
)
"""(key, what, parent) of each timed phase."""


@contextlib.contextmanager
def _timers(acc: dict[str, float]) -> Iterator[None]:
    """Timers around the phases (module docstring), removed on exit."""
    from scipy.linalg import lapack

    from tsla_controllers.anfis import kernel, lsq

    targets: list[tuple[Any, str, str]] = [
        (kernel.Kernel, "forward", "forward"), (kernel.ProductTree, "evaluate", "tree"),
        (lsq.ConsequentSolver, "solve_centred", "solve"),
        (lsq.ConsequentSolver, "normal_matrix", "normal"), (lapack, "dpotrf", "dpotrf"),
        (kernel.Kernel, "premise_gradient", "gradient")]
    saved = [(owner, name, owner.__dict__[name]) for owner, name, _ in targets]

    def timed(fn: Callable[..., Any], key: str) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t
        return wrapper

    try:
        for (owner, name, key), (_, _, fn) in zip(targets, saved):
            setattr(owner, name, timed(fn, key))
        yield
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)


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


def _floor() -> dict[str, Any]:
    """The normal-matrix product and the Cholesky factorisation alone, one thread [s]."""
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
    return {"product_s": product, "cholesky_s": chol,
            "product_shape": f"({W2.shape[0]} x {W2.shape[1]}) @ ({Pu.shape[0]} x {Pu.shape[1]})",
            "cholesky_order": int(M.shape[0])}


def run(repeats: int = 5) -> dict[str, Any]:
    """Phases per epoch [s] (medians over ``repeats`` trainings), the total, the floor."""
    import mackey_glass

    from tsla_controllers.anfis import train_anfis

    Xt, yt, Xc, yc = mackey_glass.train_check()
    train_anfis(Xt, yt, epochs=2, check=(Xc, yc))  # warm-up
    totals, runs = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        res = train_anfis(Xt, yt, epochs=EPOCHS, check=(Xc, yc))
        totals.append((time.perf_counter() - t) / res.epochs_run)
        acc: dict[str, float] = {}
        with _timers(acc):
            res = train_anfis(Xt, yt, epochs=EPOCHS, check=(Xc, yc))
        runs.append({k: v / res.epochs_run for k, v in acc.items()})
    phases = {k: statistics.median(r.get(k, 0.0) for r in runs) for k, _, _ in PHASES}
    total = statistics.median(totals)
    top = sum(phases[k] for k, _, parent in PHASES if not parent)
    return {"epoch_s": total, "phases_s": phases, "loop_rest_s": max(total - top, 0.0),
            "floor": _floor(), "epochs": EPOCHS, "repeats": repeats}


def markdown(res: dict[str, Any], budget_s: float | None = None) -> str:
    """The table; ``budget_s``: the time per epoch a target allows (a line beside it)."""
    tot = res["epoch_s"]
    us = 1e6
    rows = ["| phase (Mackey-Glass, per epoch) | time | share |", "|---|---|---|"]
    for key, what, parent in PHASES:
        v = res["phases_s"][key]
        rows.append(f"| {'- ' if parent else ''}{what} | {v * us:.0f} us | {v / tot:.0%} |")
    rows.append(f"| the loop's own Python and numpy (outputs, errors, copies, the step) | "
                f"{res['loop_rest_s'] * us:.0f} us | {res['loop_rest_s'] / tot:.0%} |")
    rows.append(f"| **one epoch** (timed without the timers) | **{tot * us:.0f} us** | 100% |")
    fl = res["floor"]
    lib = fl["product_s"] + fl["cholesky_s"]
    lines = [
        *rows, "",
        f"The floor under it, the epoch's two library calls alone (one BLAS thread): the "
        f"normal-matrix product {fl['product_shape']} {fl['product_s'] * us:.0f} us, the "
        f"Cholesky factorisation of order {fl['cholesky_order']} "
        f"{fl['cholesky_s'] * us:.0f} us: {lib * us:.0f} us an epoch, "
        f"{lib * res['epochs'] * 1e3:.1f} ms of {res['epochs']} epochs."]
    if budget_s is not None:
        lines.append(f"The 20x target allows {budget_s * us:.0f} us an epoch "
                     f"({budget_s * res['epochs'] * 1e3:.1f} ms a training): those two calls "
                     f"are {lib / budget_s:.0%} of it.")
    lines.append(f"Timers around the phases, {res['repeats']} trainings of {res['epochs']} "
                 "epochs (`python benchmarks/anfis_profile.py`).")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown(run()))
