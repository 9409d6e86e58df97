"""One fitness evaluator, three back ends: serial, local process pool, Dask cluster.

:class:`Evaluator` maps :func:`gear_twin.core.optimize.objective.evaluate` over a list of candidates and
returns the results **in the order of the candidates**, whatever the back end:

* ``serial`` — in this process;
* ``pool`` — :class:`concurrent.futures.ProcessPoolExecutor` (default: all cores), spawn
  start method, with an initializer that receives the pickled
  :class:`~gear_twin.core.optimize.objective.EvaluationContext` (compliance included) once per worker;
* ``dask`` — ``dask.distributed.Client(address)`` (scheduler ``tcp://HOST:PORT``) or a
  given Client; the context is scattered once (broadcast) and candidates go in chunks.

Determinism: ``evaluate`` is a pure function of (candidate, context); every back end
runs the same code on the same context, and order is preserved, so the same seed gives
the same GA on every back end. The workers pin BLAS/OpenMP to one thread (set before
numpy is imported in the worker), and the serial path does the same small dense solves,
so the results are bitwise identical on one machine (tested); on a cluster of different
CPUs, BLAS kernels may differ in the last bits.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.flank.modification import PhysicalModification
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> with Evaluator(ctx, backend="serial") as ev:
...     res = ev.map([PhysicalModification(10e-6, 5e-6), PhysicalModification(20e-6, 5e-6)])
>>> len(res)
2
"""
from __future__ import annotations

import math
import multiprocessing
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from typing import Any
from collections.abc import Sequence

from gear_twin.core.contact.kernel_threads import THREADS_VAR
from gear_twin.core.optimize.objective import evaluate
from gear_twin.core.optimize.scheduler import probe_scheduler
from gear_twin.errors import GearTwinError

BACKENDS = ("serial", "pool", "dask")
#: set to 1 in the pool's workers (the candidates fill the cores): BLAS, OpenMP and the
#: LTCA kernel's threads
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", THREADS_VAR)

# worker-side context (process pool: set by the initializer; dask: see _dask_eval)
_WORKER_CTX = None


def _init_worker(ctx_blob: bytes) -> None:
    """Process-pool initializer: one thread for BLAS, then unpickle the context once."""
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    global _WORKER_CTX
    _WORKER_CTX = pickle.loads(ctx_blob)


_CTX_FOR: dict = {}


def _with_conditions(ctx, conditions):
    """``ctx`` for other working conditions (cached per worker; None: ctx itself)."""
    if conditions is None:
        return ctx
    key = (id(ctx), conditions)
    hit = _CTX_FOR.get(key)
    if hit is not None and hit[0] is ctx:
        return hit[1]
    if len(_CTX_FOR) > 16:
        _CTX_FOR.clear()
    out = ctx.with_conditions(conditions)
    _CTX_FOR[key] = (ctx, out)
    return out


def _pool_eval(task):
    chunk, conditions, fn = task
    ctx = _with_conditions(_WORKER_CTX, conditions)
    return [(fn or evaluate)(c, ctx) for c in chunk]


def _dask_eval(task, ctx):
    chunk, conditions, fn = task
    ctx = _with_conditions(ctx, conditions)
    return [(fn or evaluate)(c, ctx) for c in chunk]


def _chunks(items: Sequence[Any], n: int) -> list[list[Any]]:
    return [list(items[i:i + n]) for i in range(0, len(items), n)]


class Evaluator:
    """Evaluate candidates on one back end (see the module docstring).

    Parameters
    ----------
    ctx : :class:`~gear_twin.core.optimize.objective.EvaluationContext`.
    backend : ``'serial'``, ``'pool'`` or ``'dask'``.
    workers : pool size (default: ``os.cpu_count()``); ignored otherwise.
    scheduler : Dask scheduler address ``tcp://HOST:PORT`` or a ``distributed.Client``.
    chunk : candidates per task (default: spread each batch evenly, >= 1).

    Attribute ``evaluations``: the number of candidates evaluated so far.
    """

    def __init__(self, ctx, backend: str = "serial", workers: int | None = None,
                 scheduler: Any = None, chunk: int | None = None) -> None:
        if backend not in BACKENDS:
            raise GearTwinError(f"backend = {backend!r}: must be one of {', '.join(BACKENDS)}")
        self.ctx = ctx
        self.backend = backend
        self.chunk = chunk
        self.evaluations = 0
        self._pool = None
        self._client = None
        self._own_client = False
        self._ctx_future = None
        if backend == "pool":
            n = (os.cpu_count() or 1) if workers is None else int(workers)
            if n < 1:
                raise GearTwinError("must be >= 1", key="workers", value=workers,
                                    shown=f"{workers}")
            self.workers = n
        elif backend == "dask":
            if scheduler is None:
                raise GearTwinError("the dask back end needs a scheduler address "
                                    "tcp://HOST:PORT", key="scheduler")
            self._connect(scheduler)
        else:
            self.workers = 1

    # ------------------------------------------------------------------ set-up
    def _connect(self, scheduler) -> None:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - pinned dependency
            raise GearTwinError(f"dask back end: dask.distributed is not installed ({exc})")
        if isinstance(scheduler, Client):
            self._client = scheduler
        else:
            addr = str(scheduler)
            if "://" not in addr:
                raise GearTwinError("give the address as tcp://HOST:PORT", key="scheduler",
                                    value=addr)
            probe_scheduler(addr)   # bounded connect + handshake (scheduler.py)
            try:
                self._client = Client(addr, timeout="10s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise GearTwinError(f"cannot connect ({type(exc).__name__})", key="scheduler",
                                    value=addr, shown=f"{addr}") from None
            self._own_client = True
        info = self._client.scheduler_info()
        self.workers = max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))
        self._ctx_future = self._client.scatter(self.ctx, broadcast=True, hash=False)

    def _ensure_pool(self):
        if self._pool is None:
            blob = pickle.dumps(self.ctx, protocol=pickle.HIGHEST_PROTOCOL)
            saved = {v: os.environ.get(v) for v in _THREAD_VARS}
            try:
                for v in _THREAD_VARS:     # inherited by the spawned workers
                    os.environ[v] = "1"
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_init_worker, initargs=(blob,))
                # start the workers now, while the variables are set
                list(self._pool.map(_noop, range(self.workers)))
            finally:
                for v, old in saved.items():
                    if old is None:
                        os.environ.pop(v, None)
                    else:
                        os.environ[v] = old
        return self._pool

    # ------------------------------------------------------------------ mapping
    def _chunk_size(self, n: int) -> int:
        if self.chunk:
            return max(1, int(self.chunk))
        return max(1, math.ceil(n / (2 * self.workers)))

    def map(self, candidates: Sequence[Any], conditions=None, fn=None) -> list:
        """[evaluate(c, ctx) for c in candidates], in order (list of Evaluation).

        ``fn``: a picklable ``fn(candidate, ctx)`` evaluated instead of ``evaluate`` (e.g.
        the objective vector of :mod:`gear_twin.core.optimize.pareto`).

        ``conditions``: a tuple of :class:`~gear_twin.core.optimize.objective.Condition` replacing the
        context's working conditions for this call (e.g. a single-load optimum); the
        workers keep their context (and compliance) and derive the variant once.
        """
        cands = list(candidates)
        if not cands:
            return []
        conditions = None if conditions is None else tuple(conditions)
        tasks = [(part, conditions, fn) for part in _chunks(cands, self._chunk_size(len(cands)))]
        if self.backend == "serial":
            ctx = _with_conditions(self.ctx, conditions)
            out = [(fn or evaluate)(c, ctx) for c in cands]
        elif self.backend == "pool":
            pool = self._ensure_pool()
            out = [r for part in pool.map(_pool_eval, tasks) for r in part]
        else:
            futs = self._client.map(_dask_eval, tasks, ctx=self._ctx_future, pure=False)
            out = [r for part in self._client.gather(futs) for r in part]
        self.evaluations += len(cands)
        return out

    def close(self) -> None:
        """Shut the pool down / close an own Dask client (idempotent)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            if self._ctx_future is not None:
                try:
                    self._client.cancel(self._ctx_future)
                except Exception:
                    pass
                self._ctx_future = None
            if self._own_client:
                self._client.close()
            self._client = None

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _noop(i):
    return i
