"""The inner loop of the drive-line stepper, compiled with numba (the project's one
compiled-kernel technology) when it is available.

:class:`~gear_twin.core.dynamics.driveline_stepper.DriveLineStepper` advances
``s ← P_A (P_B s + Γ_B u) + Γ_A u`` once per step with tabulated matrices P, Γ picked by
the step's stiffness levels (A, B). In numpy that is two 29 × 29 matrix-vector products and
their call overhead per step; :func:`step_loop` runs the same loop compiled by numba
(``cache=True``, its cache only in this user's private folder, verified before loading:
:mod:`gear_twin.runtime.jitcache`) and falls back to the numpy loop — the same arithmetic,
identical results to round-off (tests) — when numba has no private cache folder or
``GEAR_TWIN_NO_NUMBA_KERNEL`` is set.

An earlier version compiled this loop in C at run time (``cc -march=native`` into the user
cache, loaded with ctypes). It was dropped (docs/reliability.md, third pass): a second
compiled-kernel technology doubles what has to be secured (a ``.so`` in a cache folder runs
its constructor when loaded), and numba is pinned anyway.
"""
from __future__ import annotations

import os

import numpy as np

from gear_twin.runtime import jitcache

_LIB: list = []          # [compiled function or None] once tried


def _step_loop_py(P, G, ia, ib, U, s, S):   # pragma: no cover - runs compiled
    n, ns, nu = ia.shape[0], P.shape[1], G.shape[2]
    t = np.empty(ns)
    for j in range(n):
        a, b = ia[j], ib[j]
        for i in range(ns):
            acc = 0.0
            for k in range(ns):
                acc += P[b, i, k] * s[k]
            for k in range(nu):
                acc += G[b, i, k] * U[j, k]
            t[i] = acc
        for i in range(ns):
            acc = 0.0
            for k in range(ns):
                acc += P[a, i, k] * t[k]
            for k in range(nu):
                acc += G[a, i, k] * U[j, k]
            S[j, i] = acc
        for i in range(ns):
            s[i] = S[j, i]


def _load():
    """The compiled loop or None (numba missing, no private cache, disabled)."""
    if not _LIB:
        fn = None
        if not os.environ.get("GEAR_TWIN_NO_NUMBA_KERNEL"):
            numba = jitcache.numba_module()
            if numba is not None:
                fn = jitcache.seal_after(numba.njit(cache=True)(_step_loop_py))
        _LIB.append(fn)
    return _LIB[0]


def compiled() -> bool:
    """True when the compiled loop is in use."""
    return _load() is not None


def transposed(P: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tables as the compiled loop reads them (C-contiguous float64)."""
    return np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(G, dtype=np.float64)


def step_loop(P: np.ndarray, G: np.ndarray, ia, ib, U: np.ndarray, s: np.ndarray,
              PL: list | None = None, T: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Steps j = 0..n−1: ``s ← P[ia_j] (P[ib_j] s + G[ib_j] u_j) + G[ia_j] u_j``; returns
    (the states after each step (n, ns), the last state). ``P`` (L, ns, ns), ``G``
    (L, ns, nu) float64; ``PL`` = list(P) speeds up the numpy fallback, ``T`` =
    :func:`transposed` (P, G) the compiled loop (computed here when not given)."""
    n, ns = len(ia), P.shape[1]
    S = np.empty((n, ns))
    fn = _load()
    if fn is not None:
        PC, GC = T if T is not None else transposed(P, G)
        s = np.array(s, dtype=np.float64)
        fn(PC, GC, np.ascontiguousarray(ia, dtype=np.int64),
           np.ascontiguousarray(ib, dtype=np.int64),
           np.ascontiguousarray(U, dtype=np.float64), s, S)
        return S, s
    PL = PL if PL is not None else list(P)
    qa = np.einsum("nij,nj->ni", G[ia], U)
    qb = np.einsum("nij,nj->ni", G[ib], U)
    a_, b_, QA, QB, rows = list(ia), list(ib), list(qa), list(qb), []
    for j in range(n):
        s = PL[a_[j]].dot(PL[b_[j]].dot(s) + QB[j]) + QA[j]
        rows.append(s)
    if n:
        S[:] = rows
    return S, s
