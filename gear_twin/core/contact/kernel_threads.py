"""The LTCA kernel's chains on threads: which systems are independent, and how many threads.

A call of :func:`gear_twin.core.contact.pdas_kernel.pdas_batch` solves many systems (mesh
position × load); a system starts from the solution of the one before it only when that
is the previous mesh position at the same load (``ltca.WARM_POSITIONS``). Such a run of
systems is a *chain* (:func:`chains`); chains share nothing but read-only inputs, so they
run on threads (the compiled kernel is ``nogil``) and give bit for bit the loads of a
serial call, whatever the number of threads or the order (test_ltca_threads.py).

How many: ``GEAR_TWIN_LTCA_THREADS`` (an integer >= 1; default the CPUs this process may
use, at most 2: the machines this runs on have two cores and three fit loads per
candidate), and 1 off the main thread (a Dask worker's or a ROS executor's task threads
already share the cores). The GA's process-pool workers get 1
(:mod:`gear_twin.core.optimize.evaluator`): there the candidates already fill the cores;
so do the processes of a ROS graph unless the user sets it (:func:`one_thread_by_default`).
The first call of a process runs serially (it compiles or loads the kernel and seals its
cache, :mod:`gear_twin.runtime.jitcache`).
"""
from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from queue import Empty, SimpleQueue

import numpy as np

from gear_twin.errors import GearTwinError

__all__ = ["MAX_DEFAULT_THREADS", "THREADS_VAR", "chains", "one_thread_by_default", "run_chains",
           "threads"]

MAX_DEFAULT_THREADS = 2

#: the environment variable of the thread count (module doc)
THREADS_VAR = "GEAR_TWIN_LTCA_THREADS"
_POOL: list = []
_POOL_LOCK = threading.Lock()
_FIRST_CALL: list = []


def _forget_pool_in_child() -> None:
    """After a fork the child has none of the pool's threads (a task given to the copied
    pool would never run): it starts its own pool when it needs one."""
    global _POOL_LOCK
    _POOL.clear()
    _POOL_LOCK = threading.Lock()


os.register_at_fork(after_in_child=_forget_pool_in_child)


def one_thread_by_default() -> str:
    """Make 1 the default of ``THREADS_VAR`` in this process (a user's value wins); return
    the value in force. For the processes of a ROS graph (every node's ``main``, the
    twin's rig run): there the nodes and the recorder share the cores already."""
    return os.environ.setdefault(THREADS_VAR, "1")


def threads() -> int:
    """Threads a kernel call may use (``THREADS_VAR``, module doc); 1 off the main
    thread. GearTwinError (one line naming the variable) for a bad value."""
    raw = os.environ.get(THREADS_VAR, "").strip()
    if raw:
        try:
            n = int(raw)
        except ValueError:
            n = 0
        if n < 1:
            raise GearTwinError("must be an integer >= 1", key=THREADS_VAR, value=raw)
    else:
        try:
            n = min(MAX_DEFAULT_THREADS, len(os.sched_getaffinity(0)))
        except AttributeError:     # pragma: no cover - not Linux
            n = min(MAX_DEFAULT_THREADS, os.cpu_count() or 1)
    if threading.current_thread() is not threading.main_thread():
        return 1
    return n


def chains(pos, F) -> list[tuple[int, int]]:
    """The chains of the systems as ranges [b0, b1): a chain is a run of systems each of
    which is the next mesh position at the same load as the one before it (the systems a
    warm start links, :func:`gear_twin.core.contact.kernel_start.start_from_previous`).
    No system of one chain starts from one of another (module doc)."""
    pos, F = np.asarray(pos), np.asarray(F)
    if pos.size == 0:
        return []
    linked = (pos[1:] == pos[:-1] + 1) & (F[1:] == F[:-1])
    starts = [0] + (np.flatnonzero(~linked) + 1).tolist()
    return list(zip(starts, starts[1:] + [int(pos.size)]))


def _pool(n: int) -> ThreadPoolExecutor:
    with _POOL_LOCK:
        if not _POOL or _POOL[0][0] < n:
            if _POOL:
                _POOL.pop()[1].shutdown(wait=False)
            _POOL.append((n, ThreadPoolExecutor(max_workers=n,
                                                thread_name_prefix="gear_twin-ltca")))
        return _POOL[0][1]


def run_chains(run: Callable[[int, int], None], pos, F) -> None:
    """``run(b0, b1)`` over every chain of the systems (positions ``pos``, loads ``F``):
    one call over all of them with one thread (or one chain); else the heaviest chains
    (largest load: the largest loaded patch) first, each taken by whichever thread is
    free, the caller's and :func:`threads` − 1 pool threads."""
    B = len(F)
    n = threads()                           # read (and checked) on every call
    if not _FIRST_CALL:                     # the first call compiles / loads: serial
        n = 1
    todo = chains(pos, F) if n > 1 else []
    if len(todo) <= 1:
        run(0, B)
    else:
        todo.sort(key=lambda c: -F[c[0]])
        queue: SimpleQueue = SimpleQueue()
        for c in todo:
            queue.put(c)

        def drain() -> None:
            while True:
                try:
                    b0, b1 = queue.get_nowait()
                except Empty:
                    return
                run(b0, b1)

        helpers = [_pool(n - 1).submit(drain) for _ in range(min(n, len(todo)) - 1)]
        drain()
        for fut in helpers:
            fut.result()
    if not _FIRST_CALL:
        _FIRST_CALL.append(True)
