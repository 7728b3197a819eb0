"""BLAS thread pinning for the small matrices of ANFIS training.

Training multiplies and solves matrices of a few hundred by about a hundred. On such
sizes a multi-threaded BLAS spends more time waking and synchronising its threads than
computing, and on a loaded machine the threads oversubscribe the cores: one ``500 x 80``
least-squares solve took 3-43 ms with one OpenBLAS thread and 0.1-5.4 s with two.
:func:`blas_threads` limits every loaded BLAS (numpy's and, if imported, scipy's) to a
given number of threads for the duration of a ``with`` block and restores the previous
setting after it (``threadpoolctl``).

The controller (threadpoolctl's scan of the loaded libraries, about 1 ms, as long as the
fastest training) is kept and scanned again only when modules were imported since, which is
how a new BLAS arrives.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from threadpoolctl import ThreadpoolController

TRAINING_BLAS_THREADS = 1
"""BLAS threads :func:`tsla_controllers.anfis.train_anfis` uses by default."""

_controller: tuple[int, ThreadpoolController] | None = None
"""``(len(sys.modules)`` at the scan, the controller), or None before the first."""


def _blas_controller() -> ThreadpoolController:
    global _controller
    if _controller is None or _controller[0] != len(sys.modules):
        from threadpoolctl import ThreadpoolController

        controller = ThreadpoolController()
        _controller = (len(sys.modules), controller)
    return _controller[1]


@contextmanager
def blas_threads(limit: int | None = TRAINING_BLAS_THREADS) -> Iterator[None]:
    """Limit the BLAS libraries loaded in this process to ``limit`` threads in the block.

    Parameters
    ----------
    limit : int or None
        Threads per BLAS library (``>= 1``); ``None`` leaves the threading alone.
    """
    if limit is None:
        yield
        return
    if not (isinstance(limit, int) and limit >= 1):
        raise ValueError(f"BLAS thread limit {limit!r} is invalid: use an integer >= 1 or None")
    with _blas_controller().limit(limits=limit, user_api="blas"):
        yield
