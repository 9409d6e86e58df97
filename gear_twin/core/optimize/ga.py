"""Genetic algorithm over the tooth-surface modification (paper Section 2.4, Fig. 9).

Design variables: the physical amounts (pinion tip relief, crown; µm) inside the box
``cfg.modification.bounds``, and the lead slope correction C_β (µm over the face, the third
variable, when ``cfg.misalignment.lead_slope_bounds_um`` is a non-empty interval or
``bounds`` has a third pair) — the GA never sees the paper's coefficients, whose scale
depends on the interpretation of b (DESIGN.md §4); each candidate is converted to (a, b)
by :func:`gear_twin.core.flank.physical.from_physical` inside the evaluation. Fitness: Eq. 34
over the working conditions of the context (:func:`gear_twin.core.optimize.objective.evaluate`),
through one :class:`~gear_twin.core.optimize.evaluator.Evaluator` (serial, process pool or Dask).

Algorithm: pymoo's single-objective ``GA`` (tournament selection, SBX crossover,
polynomial mutation, duplicate elimination), ``population`` × ``generations`` from
``cfg.optimizer`` unless given, seeded (``seed``) — the same seed gives the same result
on every back end (the evaluator preserves order and is deterministic). Progress (one
line per generation: generation, best objective, evaluations/s) on stderr.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> res = optimize(ctx, population=8, generations=3, seed=1, progress=False)
>>> res.evaluations <= 24 and res.best.objective > 0
True
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field, replace
from typing import Any
from collections.abc import Callable

import numpy as np

from gear_twin.core.flank.modification import MAX_LEAD_SLOPE, PhysicalModification
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.verification import distinct_best, verify
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um, to_um


@dataclass(frozen=True)
class OptimizationResult:
    """Best modification found: coefficients, physical amounts, per-condition RMS."""

    best: Any                      # gear_twin.core.optimize.objective.Evaluation (with .physical)
    evaluations: int
    generations: int
    population: int
    seed: int
    elapsed_s: float
    backend: str
    workers: int
    history: tuple = field(default=(), repr=False)   # (generation, best objective, evals)
    #: the best distinct evaluations (``verification.candidates`` of them), best first
    candidates: tuple = field(default=(), repr=False)
    #: the :class:`~gear_twin.core.optimize.verification.Verification` of the candidates
    verification: Any = field(default=None, repr=False)

    def verified(self, verifier) -> OptimizationResult:
        """This result with its candidates re-ranked beyond the GA's grid
        (:func:`gear_twin.core.optimize.verification.verify`)."""
        return replace(self, verification=verify(self.candidates or (self.best,), verifier))

    @property
    def objective(self) -> float:
        return self.best.objective

    def to_dict(self) -> dict:
        """The JSON form (``gear-twin optimize --json``, the optimizer node's result):
        with a verification, ``best`` / ``objective_m_s2`` / ``per_load_rms_m_s2`` are the
        verified optimum's (its error in ``objective_error_m_s2``), the GA's own best in
        ``ga_best`` / ``ga_objective_m_s2``."""
        b = self.best
        ver = self.verification
        v = ver.best if ver is not None else None
        top = v.evaluation if v is not None else b
        robust = v.value.robust if v is not None and v.value.robust is not None else \
            getattr(top, "robust", None)
        return {
            "best": _design_dict(top),
            "objective_m_s2": v.value.value if v is not None else b.objective,
            "per_load_rms_m_s2": list(v.value.per_condition if v is not None
                                      else b.per_condition_rms),
            "conditions": [{"torque_Nm": c.torque_Nm, "speed_rpm": c.speed_rpm,
                            "weight": c.weight} for c in b.conditions],
            "evaluations": self.evaluations, "generations": self.generations,
            "population": self.population, "seed": self.seed,
            "elapsed_s": self.elapsed_s, "backend": self.backend, "workers": self.workers,
            "history": [{"generation": g, "best_objective_m_s2": f, "evaluations": e}
                        for g, f, e in self.history],
            "robust": None if robust is None else robust.to_dict(),
            "objective_error_m_s2": v.value.error if v is not None else None,
            "objective_uncertainty_m_s2": v.value.uncertainty if v is not None else None,
            "per_load_rms_error_m_s2": None if v is None
            else list(v.value.per_condition_error),
            "per_load_rms_ga_grid_m_s2": None if v is None
            else list(v.value.per_condition_ga_grid),
            "ga_best": _design_dict(b),
            "ga_objective_m_s2": b.objective,
            "verification": None if ver is None else ver.to_dict(),
        }


def _design_dict(ev) -> dict:
    phys = ev.physical
    return {"a": ev.a, "b": ev.b,
            "tip_relief_um": to_um(phys.tip_relief) if phys else None,
            "crown_um": to_um(phys.crown) if phys else None,
            "lead_slope_um": to_um(getattr(ev, "lead_slope", 0.0))}


def _bounds_um(cfg, bounds) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) µm of (tip relief, crown[, lead slope])."""
    if bounds is None:
        tb, cb = cfg.modification.tip_relief_bounds, cfg.modification.crown_bounds
        bounds = ((to_um(tb[0]), to_um(tb[1])), (to_um(cb[0]), to_um(cb[1])))
        mis = getattr(cfg, "misalignment", None)
        if mis is not None and mis.lead_slope_bounds[1] > mis.lead_slope_bounds[0]:
            lb = mis.lead_slope_bounds
            bounds = bounds + ((to_um(lb[0]), to_um(lb[1])),)
    bounds = tuple(bounds)
    if len(bounds) not in (2, 3):
        raise GearTwinError(f"bounds: {len(bounds)} pairs given, needs 2 (tip relief, "
                            f"crown) or 3 (+ lead slope)")
    (t0, t1), (c0, c1) = bounds[:2]
    for name, lo, hi in (("tip_relief_um", t0, t1), ("crown_um", c0, c1)):
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi <= lo:
            raise GearTwinError(f"modification.bounds.{name} = [{lo:g}, {hi:g}]: needs "
                                f"0 <= lower < upper")
    if len(bounds) == 3:
        l0, l1 = bounds[2]
        if not (math.isfinite(l0) and math.isfinite(l1)) or l1 <= l0 or \
                max(abs(l0), abs(l1)) > to_um(MAX_LEAD_SLOPE):
            raise GearTwinError(f"misalignment.lead_slope_bounds_um = [{l0:g}, {l1:g}]: "
                                f"needs lower < upper within +-{to_um(MAX_LEAD_SLOPE):g}")
    return (np.array([b[0] for b in bounds], float), np.array([b[1] for b in bounds], float))


class _Progress:
    """One stderr line per generation (or a user callable(gen, best, evals, rate))."""

    def __init__(self, progress, generations: int, stream=None) -> None:
        self.fn = progress if callable(progress) else None
        self.enabled = bool(progress)
        self.generations = generations
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, gen: int, best: float, evals: int) -> None:
        if not self.enabled:
            return
        dt = max(time.perf_counter() - self.t0, 1e-9)
        rate = evals / dt
        if self.fn is not None:
            self.fn(gen, best, evals, rate)
            return
        self.stream.write(f"optimize: generation {gen:>3}/{self.generations}  best "
                          f"{best:.5g} m/s^2  evaluations {evals}  {rate:.1f} evals/s\n")
        self.stream.flush()


def optimize(ctx, evaluator=None, population: int | None = None,
             generations: int | None = None, seed: int | None = None,
             bounds=None, conditions=None, progress: bool | Callable = True,
             backend: str = "serial", workers: int | None = None,
             scheduler: Any = None) -> OptimizationResult:
    """Minimise Eq. 34 (or the robust mean, ``ctx.robust``) over (tip relief, crown[, lead
    slope]) in ``bounds`` (µm; default the config's).

    Parameters
    ----------
    ctx : :class:`~gear_twin.core.optimize.objective.EvaluationContext` (conditions, provider).
    evaluator : an open :class:`~gear_twin.core.optimize.evaluator.Evaluator` on ``ctx`` (reused and
        left open); default: one made from ``backend`` / ``workers`` / ``scheduler``
        and closed at the end.
    population, generations, seed : GA settings (default ``cfg.optimizer``); a
        GearTwinError names the quantity (``population = 1: must be >= 2``).
    conditions : working conditions for this run (default: the context's).
    progress : True (stderr lines), False, or ``callable(gen, best, evals, rate)``.
    """
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    ocfg = ctx.cfg.optimizer
    pop = int(population if population is not None else ocfg.population)
    gens = int(generations if generations is not None else ocfg.generations)
    seed = int(seed if seed is not None else ocfg.seed)
    if pop < 2:
        raise GearTwinError("must be >= 2", key="population", value=pop, shown=f"{pop}")
    if gens < 1:
        raise GearTwinError("must be >= 1", key="generations", value=gens, shown=f"{gens}")
    if seed < 0:
        raise GearTwinError("must be >= 0", key="seed", value=seed, shown=f"{seed}")
    lo, hi = _bounds_um(ctx.cfg, bounds)
    conds = None if conditions is None else tuple(conditions)
    own = evaluator is None
    ev = evaluator or Evaluator(ctx, backend=backend, workers=workers, scheduler=scheduler)
    record: dict = {}
    n0 = ev.evaluations
    t0 = time.perf_counter()
    prog = _Progress(progress, gens)

    class _Problem(Problem):
        def __init__(self):
            super().__init__(n_var=lo.size, n_obj=1, xl=lo, xu=hi)

        def _evaluate(self, X, out, *args, **kwargs):
            cands = [PhysicalModification(from_um(float(x[0])), from_um(float(x[1])),
                                          lead_slope=from_um(float(x[2])) if x.size > 2
                                          else 0.0) for x in X]
            res = ev.map(cands, conditions=conds)
            for x, r in zip(X, res):
                record[tuple(float(v) for v in x)] = r
            out["F"] = np.array([[r.objective] for r in res])

    history = []

    class _Cb(Callback):
        def notify(self, algorithm):
            gen = algorithm.n_gen
            best = float(algorithm.opt.get("F")[0, 0])
            evals = ev.evaluations - n0
            history.append((int(gen), best, int(evals)))
            prog(gen, best, evals)

    try:
        res = minimize(_Problem(), GA(pop_size=pop, eliminate_duplicates=True),
                       ("n_gen", gens), seed=seed, verbose=False, callback=_Cb(),
                       save_history=False)
        best = record[tuple(float(v) for v in np.atleast_1d(res.X))]
    finally:
        if own:
            ev.close()
    return OptimizationResult(best=best, evaluations=ev.evaluations - n0, generations=gens,
                              population=pop, seed=seed,
                              elapsed_s=time.perf_counter() - t0, backend=ev.backend,
                              workers=ev.workers, history=tuple(history),
                              candidates=distinct_best(
                                  record.values(), ctx.cfg.verification.candidates))
