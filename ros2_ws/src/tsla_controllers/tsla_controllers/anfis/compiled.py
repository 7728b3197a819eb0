"""The compiled training loop (``_cepoch.c``): the whole of hybrid learning in one C call.

:func:`train` runs the loop of :func:`.numpy_loop.run` (the numpy loop, the readable
reference it is tested against) in C: the same equations, the same normal equations with
the same conditioning tests and refinement (:mod:`.lsq`), factored by the same LAPACK
(scipy's ``dpotrf``, a function pointer from ``scipy.linalg.cython_lapack``, so
``threadpoolctl`` limits its threads), the same step-size rule and best-model bookkeeping.
The results agree with the numpy loop's to rounding (sums run in another order), not to
the bit: over 100 Mackey-Glass epochs the RMSE curves agree to about 1e-9 relative, and
the step sizes and best epochs are equal.

Scope: ``method="hybrid"``, every input ``gbellmf`` or ``gaussmf``, no rule weights other
than 1 (:func:`out_of_scope`). Where the reference takes a special path (a row where no
rule fires, a least-squares problem its refined Cholesky does not solve, which the
reference hands to ``lstsq``; an MF no rule uses), :func:`train` returns the epoch where
it stopped (``LoopResult.fallback_epoch``) and the caller runs the numpy loop from the
start.

The library is built by ``make setup`` (``gcc -O3 -march=native``, glibc's ``libmvec`` for
the vectorised ``log`` and ``exp``) next to this module; without it :func:`available` is
False and training uses the numpy loop.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from tsla_controllers.anfis.lsq import ACCEPT, MAX_REFINEMENTS, PIVOT_MIN, pair_structure
from tsla_controllers.anfis.membership import N_PARAMS
from tsla_controllers.anfis.model import AnfisModel
from tsla_controllers.anfis.numpy_loop import Best, EpochCallback, LoopResult
from tsla_msgs_py.types import FloatArray

if TYPE_CHECKING:
    from ctypes import _CDataType

LIBRARY = Path(__file__).with_name("_cepoch.so")
"""The shared library ``make setup`` builds from ``_cepoch.c``."""
KINDS = {"gbellmf": 0, "gaussmf": 1}
"""MF types the compiled loop evaluates, and their codes in ``_cepoch.c``."""
_FALLBACK, _NOMEM = 1, 3
"""Return codes of ``tsla_anfis_train`` (0: done; 2: the callback stopped it)."""

_P = ctypes.POINTER
_dbl: type[ctypes.c_void_p] = ctypes.c_void_p  # arrays go in as their data addresses
_int = _dbl  # (ndarray.ctypes.data); double * and int * in _cepoch.c
_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                             ctypes.c_double)


_PROBLEM: list[tuple[str, type[_CDataType]]] = [
    *((name, ctypes.c_int) for name in
      ("n", "R", "M", "nt", "N", "q", "U", "npu", "epochs", "shared", "has_check")),
    *((name, _dbl) for name in ("Zc", "XaT", "XaYT", "PuT", "y", "xc")),
    *((name, _int) for name in ("kind", "gather", "jrep", "krep", "index")),
    *((name, ctypes.c_double) for name in
      ("step_size", "decrease_rate", "increase_rate", "error_goal", "accept", "pivot_min")),
    ("max_refinements", ctypes.c_int), ("dpotrf", ctypes.c_void_p), ("callback", _CALLBACK)]
"""problem_t of _cepoch.c, field by field."""


class _Problem(ctypes.Structure):
    _fields_ = _PROBLEM


class _Result(ctypes.Structure):
    _fields_ = [(name, _dbl) for name in
                ("params", "cons", "train_rmse", "check_rmse", "steps", "best_train_params",
                 "best_train_cons", "best_check_params", "best_check_cons")] + [
        (name, ctypes.c_int) for name in
        ("epochs_run", "stop_reason", "best_train_epoch", "best_check_epoch",
         "fallback_epoch", "refinements")]


def _capsule_pointer(module: object, name: str) -> int:
    """The C function pointer behind a Cython ``__pyx_capi__`` capsule."""
    capsule = vars(module)["__pyx_capi__"][name]  # a module's attributes are its __dict__
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get = ctypes.pythonapi.PyCapsule_GetPointer
    get.restype, get.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    pointer = get(capsule, get_name(capsule))
    return int(pointer)


@lru_cache(maxsize=1)
def _library() -> tuple[ctypes.CDLL, int] | None:
    if not LIBRARY.exists():
        return None
    try:
        lib = ctypes.CDLL(str(LIBRARY))
    except OSError:
        return None
    from scipy.linalg import cython_lapack

    fn = lib.tsla_anfis_train
    fn.restype, fn.argtypes = ctypes.c_int, [_P(_Problem), _P(_Result)]
    lib.tsla_anfis_profile.restype = ctypes.c_int
    lib.tsla_anfis_profile.argtypes = [ctypes.c_void_p]
    return lib, _capsule_pointer(cython_lapack, "dpotrf")


def available() -> bool:
    """True when the compiled library is built and loads."""
    return _library() is not None


def out_of_scope(base: AnfisModel, method: str) -> str | None:
    """Why the compiled loop cannot train this model (None: it can)."""
    if method != "hybrid":
        return f"method={method!r} (the compiled loop is hybrid learning only)"
    bad = sorted({t for t in base.mf_types if t not in KINDS})
    if bad:
        return f"MF types {bad} (the compiled loop has {sorted(KINDS)})"
    if base.rule_weights is not None and np.any(np.asarray(base.rule_weights) != 1.0):
        return "rule weights other than 1"
    return None


@dataclass(frozen=True)
class _Structure:
    """What the C loop needs of a rule base (:func:`_structure`)."""

    offset: NDArray[np.int64]  # (n + 1,): the first MF row of each input
    gather: NDArray[np.intc]  # (n, R): 1-based MF row of input i in rule j, 0: don't care
    kind: NDArray[np.intc]  # (M,)
    jrep: NDArray[np.intc]
    krep: NDArray[np.intc]
    index: NDArray[np.intc]
    lo: NDArray[np.intp]  # the input-pair products (l <= m): np.triu_indices(q)
    hi: NDArray[np.intp]


@lru_cache(maxsize=32)
def _structure(rules: bytes, n_mfs: tuple[int, ...], kinds: tuple[str, ...], q: int
               ) -> _Structure:
    n = len(n_mfs)
    rl = np.frombuffer(rules, dtype=np.int64).reshape(-1, n)
    R = rl.shape[0]
    offset = np.concatenate([[0], np.cumsum(n_mfs)]).astype(np.int64)
    gather = np.ascontiguousarray(np.where(rl.T == 0, 0, rl.T + offset[:-1, None]),
                                  dtype=np.intc)
    kind = np.repeat([KINDS[t] for t in kinds], n_mfs).astype(np.intc)
    index, jrep, krep, _ = pair_structure(R, q, rules, n, None)
    lo, hi = np.triu_indices(q)
    return _Structure(offset, gather, kind, jrep.astype(np.intc), krep.astype(np.intc),
                      index.astype(np.intc), lo, hi)


def train(Xt: FloatArray, yt: FloatArray, chk: tuple[FloatArray, FloatArray] | None,
          base: AnfisModel, order: int, epochs: int, step_size: float,
          decrease_rate: float, increase_rate: float, error_goal: float,
          callback: EpochCallback | None, shared_step_rule: bool) -> LoopResult | None:
    """Hybrid learning from ``base`` in C.

    ``None`` when the library is missing or the model out of scope; a
    :class:`.numpy_loop.LoopResult` with ``fallback_epoch > 0`` when an epoch needs the
    numpy loop.

    Parameters as :func:`.numpy_loop.run` (``method="hybrid"``, in scope:
    :func:`out_of_scope`). An exception raised by ``callback`` stops training and is
    raised here.
    """
    lib = _library()
    if lib is None or out_of_scope(base, "hybrid") is not None:
        return None
    cdll, dpotrf = lib
    nt, n = Xt.shape
    R = base.n_rules
    q = n + 1 if order == 1 else 1
    rules = np.ascontiguousarray(base.rules, dtype=np.int64)
    st = _structure(rules.tobytes(), tuple(int(m) for m in base.n_mfs), tuple(base.mf_types), q)
    offset = st.offset
    M = int(offset[-1])
    params = np.zeros((M, 3))
    for i, p in enumerate(base.mf_params):
        params[offset[i]:offset[i + 1], :p.shape[1]] = p
    # the data of lsq.ConsequentSolver (centred on the training mean), per term
    xc = Xt.mean(axis=0) if order == 1 else np.zeros(n)
    Z = Xt if chk is None else np.vstack([Xt, chk[0]])
    y_all = yt if chk is None else np.concatenate([yt, chk[1]])
    N = Z.shape[0]
    Zc = np.empty((n + 1, N))
    np.subtract(Z.T, xc[:, None], out=Zc[:n])
    Zc[n] = 1.0
    XaT = np.ascontiguousarray(Zc[:, :nt]) if order == 1 else np.ones((1, nt))
    XaYT = XaT * yt
    PuT = XaT[st.lo] * XaT[st.hi]
    cons = np.array(base.consequents, dtype=float)
    cons[:, n] += cons[:, :n] @ xc  # the centred form f_j = p_j . (x - xc) + r'_j
    raised: list[BaseException] = []

    def on_epoch(epoch: int, e_tr: float, e_ck: float, ss: float) -> int:
        try:
            assert callback is not None
            callback(epoch, e_tr, e_ck, ss)
        except BaseException as exc:  # stop the C loop, raise it below
            raised.append(exc)
            return 1
        return 0

    cb = _CALLBACK(on_epoch) if callback is not None else _CALLBACK()
    prob = _Problem(
        n=n, R=R, M=M, nt=nt, N=N, q=q, U=int(st.jrep.size), npu=int(PuT.shape[0]),
        epochs=int(epochs), shared=int(bool(shared_step_rule)), has_check=int(chk is not None),
        Zc=Zc.ctypes.data, XaT=XaT.ctypes.data, XaYT=XaYT.ctypes.data, PuT=PuT.ctypes.data,
        y=y_all.ctypes.data, xc=xc.ctypes.data, kind=st.kind.ctypes.data,
        gather=st.gather.ctypes.data, jrep=st.jrep.ctypes.data, krep=st.krep.ctypes.data,
        index=st.index.ctypes.data, step_size=float(step_size),
        decrease_rate=float(decrease_rate), increase_rate=float(increase_rate),
        error_goal=float(error_goal), accept=ACCEPT, pivot_min=PIVOT_MIN,
        max_refinements=MAX_REFINEMENTS, dpotrf=dpotrf,
        callback=cb)
    bufs = {name: np.zeros(shape) for name, shape in (
        ("train_rmse", epochs), ("check_rmse", epochs), ("steps", epochs),
        ("best_train_params", (M, 3)), ("best_train_cons", cons.shape),
        ("best_check_params", (M, 3)), ("best_check_cons", cons.shape))}
    res = _Result(params=params.ctypes.data, cons=cons.ctypes.data,
                  **{k: v.ctypes.data for k, v in bufs.items()})
    status = cdll.tsla_anfis_train(ctypes.byref(prob), ctypes.byref(res))
    if raised:
        raise raised[0]
    if status == _NOMEM:
        raise MemoryError(f"the compiled ANFIS loop could not allocate its buffers for "
                          f"{N} rows, {M} MFs and {R} rules")
    k = res.epochs_run

    def best(error: Sequence[float], epoch: int, p: FloatArray, c: FloatArray) -> Best:
        if not epoch:
            return Best()
        c = c.copy()
        c[:, n] -= c[:, :n] @ xc  # back to f_j = p_j . x + r_j
        return Best(float(error[epoch - 1]), epoch,
                    [p[offset[i]:offset[i + 1], :N_PARAMS[t]].copy()
                     for i, t in enumerate(base.mf_types)], c)

    train_rmse = bufs["train_rmse"][:k].tolist()
    check_rmse = bufs["check_rmse"][:k].tolist() if chk is not None else []
    bt = best(train_rmse, res.best_train_epoch, bufs["best_train_params"],
              bufs["best_train_cons"])
    if chk is None or res.best_check_epoch == 0:
        bc = Best()
    elif res.best_check_epoch == res.best_train_epoch:
        bc = Best(check_rmse[res.best_check_epoch - 1], bt.epoch, bt.params, bt.consequents)
    else:
        bc = best(check_rmse, res.best_check_epoch, bufs["best_check_params"],
                  bufs["best_check_cons"])
    return LoopResult(train_rmse, check_rmse, bufs["steps"][:k].tolist(), bt, bc,
                      "error_goal" if res.stop_reason == 1 else "epochs", res.refinements,
                      res.fallback_epoch if status == _FALLBACK else 0)
