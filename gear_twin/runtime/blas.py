"""OpenBLAS thread limits for the duration of a run (:class:`BlasThreads`).
"""
from __future__ import annotations

import ctypes
import os
from typing import Any
from collections.abc import Callable

import numpy  # noqa: F401  (loads numpy's OpenBLAS)

# --------------------------------------------------------------------------- BLAS threads
#: environment variable: OpenBLAS threads while the twin runs (default 1; 0: leave as is)
BLAS_THREADS_VAR = 'GEAR_TWIN_BLAS_THREADS'


_BLAS_FUNCS = (('scipy_openblas_get_num_threads64_', 'scipy_openblas_set_num_threads64_'),
               ('scipy_openblas_get_num_threads', 'scipy_openblas_set_num_threads'),
               ('openblas_get_num_threads64_', 'openblas_set_num_threads64_'),
               ('openblas_get_num_threads', 'openblas_set_num_threads'))


class BlasThreads:
    """Limit the OpenBLAS thread pools loaded in this process (numpy's and scipy's) for
    the duration of a run, and restore them afterwards.

    Why: the twin multiplies many small matrices (22×22 transition matrices, one expm per
    phase step when an operating point changes). With OpenBLAS's default threads on a
    busy 2-core machine one 22×22 ``scipy.linalg.expm`` took 7.6 ms instead of 0.04 ms
    single-threaded, and a 35-point sweep spent 16 of its 40 s there. Uses the libraries'
    own ``*_set_num_threads`` entry points (found through /proc/self/maps); where that is
    not possible it does nothing.
    """

    def __init__(self, n: int | None = None) -> None:
        if n is None:
            try:
                n = int(os.environ.get(BLAS_THREADS_VAR, '1'))
            except ValueError:
                n = 1
        self._restore: list[tuple[Callable[[ctypes.c_int], Any], int]] = []
        if n <= 0:
            return
        try:
            paths = set()
            with open('/proc/self/maps') as maps:
                for line in maps:
                    name = line.split()[-1] if line.split() else ''
                    if 'openblas' in name.lower() and '.so' in name:
                        paths.add(name)
        except OSError:
            return
        for path in sorted(paths):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for get_name, set_name in _BLAS_FUNCS:
                get = getattr(lib, get_name, None)
                put = getattr(lib, set_name, None)
                if get is None or put is None:
                    continue
                get.restype = ctypes.c_int
                old = int(get())
                put(ctypes.c_int(n))
                self._restore.append((put, old))
                break

    def restore(self) -> None:
        for put, old in self._restore:
            put(ctypes.c_int(old))
        self._restore.clear()
