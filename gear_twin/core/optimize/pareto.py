"""Multi-objective optimum of the modification: pymoo NSGA-II over the physical box.

Design variables: the physical amounts in ``cfg.modification.bounds`` (µm; the same box
and candidate type as the scalar GA, :mod:`gear_twin.core.optimize.ga`). Objectives, all
minimised, each a picklable ``fn(modification, ctx) -> float`` (:data:`OBJECTIVES`):

* ``rms`` — the RMS-acceleration objective f = Σ w_i X_i (Eq. 34, m/s²) through
  :data:`SCALAR_OBJECTIVE` (:func:`~.objective.evaluate`: the plain Eq. 34, or the robust
  mean over misalignment and tolerances when the context carries a
  :class:`~.robust.RobustObjective`, ``optimize --objectives … --robust``);
* ``pressure`` — the largest Hertz pressure p0 over the contact cells and mesh positions
  at the largest working torque (Pa; an LTCA the TVMS fit already cached when that torque
  is a fit load);
* ``lte`` — the peak-to-peak loaded transmission error at the LTE-experiment point
  (``cfg.lte_experiment``: 100 N·m at 14 rpm, quasi-static, so the LTCA's LTE; arcsec);
* ``khb`` — the face load factor K_Hβ of the LTCA at the largest working torque under the
  config's misalignment (:mod:`gear_twin.core.contact.misalignment`).

The **front** returned is the non-dominated set of *every* candidate evaluated (an
archive, :func:`non_dominated`), not only NSGA-II's last population: a point p dominates q
when p_k <= q_k for all k and p_k < q_k for one. The **knee**: with each objective scaled
to [0, 1] over the front, f̂_k = (f_k − min_k)/(max_k − min_k), the point farthest below the
hyperplane Σ f̂_k = 1 through the scaled extremes, ``argmax (1 − Σ_k f̂_k)/sqrt(m)`` — for two
objectives the point farthest from the chord between the two end points of the front.

Cost: one candidate = one plain candidate (three LTCA solves for the TVMS fit + one
harmonic balance per condition) plus an LTCA for a torque that is not a fit load.

Example (closed-form problem, Schaffer's f1 = x², f2 = (x − 2)²)
----------------------------------------------------------------
>>> import numpy as np
>>> fn = lambda X: np.column_stack([X[:, 0] ** 2, (X[:, 0] - 2) ** 2])
>>> F, X = nsga2(fn, np.array([-5.0]), np.array([5.0]), 2, 12, 8, seed=1)
>>> front = non_dominated(F)
>>> bool(np.all((X[front, 0] > -0.05) & (X[front, 0] < 2.05)))
True
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from collections.abc import Callable, Sequence

import numpy as np

from gear_twin.core.flank.modification import PhysicalModification
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.ga import _bounds_um
from gear_twin.core.optimize.objective import evaluate
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um


# =========================================================================== objectives
def plain_rms(mod, ctx) -> float:
    """Eq. 34 over the context's conditions (m/s²)."""
    return evaluate(mod, ctx).objective


#: the RMS objective of ``rms`` (robust when the context is: see :func:`~.objective.evaluate`)
SCALAR_OBJECTIVE: Callable = plain_rms


def _ltca_at_largest_load(mod, ctx):
    """The pair's (cached) LTCA of ``mod`` at the largest working torque."""
    return ctx.pair.ltca(mod, [max(c.torque_Nm for c in ctx.conditions)])[0]


def max_contact_pressure(mod, ctx) -> float:
    """Largest Hertz p0 (Pa) over cells and positions at the largest working torque."""
    r = _ltca_at_largest_load(mod, ctx)
    return float(r.pressure[r.mask].max())


def face_load_factor(mod, ctx) -> float:
    """Face load factor K_Hβ (max / mean of the cycle-mean line load along the face) of the
    LTCA at the largest working torque, under the pair's misalignment (``misalignment:``
    section; :mod:`gear_twin.core.contact.misalignment`)."""
    return float(_ltca_at_largest_load(mod, ctx).face_load.khb)


def lte_ptp(mod, ctx) -> float:
    """Peak-to-peak LTE (arcsec) at ``cfg.lte_experiment.torque`` (quasi-static)."""
    return ctx.pair.ltca(mod, [ctx.cfg.lte_experiment.torque])[0].lte_ptp_arcsec


#: name -> (JSON key with its unit, unit, function(mod, ctx))
OBJECTIVES: dict[str, tuple[str, str, Callable]] = {
    "rms": ("rms_m_s2", "m/s^2", None),                 # SCALAR_OBJECTIVE at call time
    "pressure": ("max_contact_pressure_Pa", "Pa", max_contact_pressure),
    "lte": ("lte_ptp_arcsec", "arcsec", lte_ptp),
    "khb": ("khb", "1", face_load_factor),
}


def parse_objectives(names) -> tuple[str, ...]:
    """Objective names from 'rms,pressure' or a sequence; GearTwinError naming
    ``objectives`` for an unknown or repeated name or an empty list."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",")]
    names = tuple(str(n) for n in names)
    if not names or any(not n for n in names):
        raise GearTwinError(f"give one or more of {', '.join(OBJECTIVES)}", key="objectives",
                            value=','.join(names))
    for n in names:
        if n not in OBJECTIVES:
            raise GearTwinError(f"unknown objective {n!r}; known: {', '.join(OBJECTIVES)}",
                                key="objectives", value=','.join(names))
    if len(set(names)) != len(names):
        raise GearTwinError("an objective is repeated", key="objectives",
                            value=','.join(names))
    return names


class ObjectiveVector:
    """Picklable ``(candidate, ctx) -> tuple`` of the named objectives (the evaluator's
    ``fn``); ``scalar`` replaces :data:`SCALAR_OBJECTIVE` for ``rms``."""

    def __init__(self, names: Sequence[str], scalar: Callable | None = None) -> None:
        self.names = parse_objectives(names)
        self.scalar = scalar

    def __call__(self, candidate, ctx) -> tuple[float, ...]:
        mod = ctx.modification(candidate)
        out = []
        for n in self.names:
            fn = OBJECTIVES[n][2] or self.scalar or SCALAR_OBJECTIVE
            out.append(float(fn(mod, ctx)))
        return tuple(out)


# =========================================================================== front, knee
def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of F (n, m), minimisation; of identical rows
    the first is kept."""
    F = np.asarray(F, float)
    keep = []
    for i in range(F.shape[0]):
        le = np.all(F[i] >= F, axis=1)
        lt = np.any(F[i] > F, axis=1)
        dominated = np.any(le & lt)
        duplicate = np.any(np.all(F[:i] == F[i], axis=1)) if i else False
        if not dominated and not duplicate:
            keep.append(i)
    return np.array(keep, dtype=int)


def knee_index(F: np.ndarray) -> int:
    """The knee of a front F (n, m) (module docstring); 0 for a single point."""
    F = np.asarray(F, float)
    if F.shape[0] < 2:
        return 0
    lo, hi = F.min(axis=0), F.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    Fn = (F - lo) / span
    return int(np.argmax((1.0 - Fn.sum(axis=1)) / math.sqrt(F.shape[1])))


# =========================================================================== driver
def nsga2(fn: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray,
          n_obj: int, population: int, generations: int, seed: int = 1,
          callback: Callable[[int, int], None] | None = None):
    """Run pymoo NSGA-II on ``fn(X (k, n_var)) -> F (k, n_obj)`` in the box [lo, hi];
    returns every evaluated (F, X) in order (the archive)."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    if population < 4:
        raise GearTwinError("must be >= 4", key="population", value=population,
                            shown=f"{population}")
    if generations < 1:
        raise GearTwinError("must be >= 1", key="generations", value=generations,
                            shown=f"{generations}")
    Fs, Xs = [], []

    class _Problem(Problem):
        def __init__(self):
            super().__init__(n_var=len(lo), n_obj=n_obj, xl=lo, xu=hi)

        def _evaluate(self, X, out, *args, **kwargs):
            F = np.asarray(fn(np.asarray(X, float)), float).reshape(len(X), n_obj)
            Fs.append(F)
            Xs.append(np.array(X, float))
            out["F"] = F

    class _Cb(Callback):
        def notify(self, algorithm):
            if callback is not None:
                callback(int(algorithm.n_gen), sum(len(f) for f in Fs))

    minimize(_Problem(), NSGA2(pop_size=int(population), eliminate_duplicates=True),
             ("n_gen", int(generations)), seed=int(seed), verbose=False, callback=_Cb(),
             save_history=False)
    return np.vstack(Fs), np.vstack(Xs)


@dataclass(frozen=True)
class ParetoResult:
    """The front of :func:`optimize_pareto`: design variables (µm) and objectives of each
    front point (sorted by the first objective), the knee's index, the run's cost."""

    objectives: tuple[str, ...]
    variables: tuple[str, ...]
    x_um: np.ndarray               # (n_front, n_var)
    F: np.ndarray                  # (n_front, n_obj), units of OBJECTIVES
    coefficients: tuple            # (a, b) per front point
    knee: int
    evaluations: int
    population: int
    generations: int
    seed: int
    elapsed_s: float
    backend: str
    workers: int
    scalar: str = "eq34"
    history: tuple = field(default=(), repr=False)   # (generation, evaluations)

    def point(self, i: int) -> dict:
        """Front point i as a JSON row: variables (µm), a, b and the named objectives."""
        row = {v: float(x) for v, x in zip(self.variables, self.x_um[i])}
        row["a"], row["b"] = (float(c) for c in self.coefficients[i])
        row.update({OBJECTIVES[n][0]: float(f) for n, f in zip(self.objectives, self.F[i])})
        return row

    def to_dict(self) -> dict:
        """The JSON form (``gear-twin optimize --objectives … --json``)."""
        return {"objectives": list(self.objectives),
                "units": {n: OBJECTIVES[n][1] for n in self.objectives},
                "rms_objective": self.scalar,
                "front": [self.point(i) for i in range(len(self.F))],
                "knee_index": self.knee, "knee": self.point(self.knee),
                "evaluations": self.evaluations, "population": self.population,
                "generations": self.generations, "seed": self.seed,
                "elapsed_s": self.elapsed_s, "backend": self.backend,
                "workers": self.workers,
                "history": [{"generation": g, "evaluations": e} for g, e in self.history]}


VARIABLES = ("tip_relief_um", "crown_um")


def candidate_of(x_um) -> PhysicalModification:
    """The physical candidate of a gene vector (µm, in the order of :data:`VARIABLES`)."""
    return PhysicalModification(*(from_um(float(v)) for v in x_um))


def optimize_pareto(ctx, objectives=("rms", "pressure"), evaluator: Evaluator | None = None,
                    population: int | None = None, generations: int | None = None,
                    seed: int | None = None, bounds=None, scalar: Callable | None = None,
                    progress: bool | Callable = True, backend: str = "serial",
                    workers: int | None = None) -> ParetoResult:
    """NSGA-II over the physical box (``bounds`` µm, default the config's) for the named
    ``objectives`` (:data:`OBJECTIVES`); population / generations / seed default
    ``cfg.optimizer``. ``scalar``: the RMS objective (default :data:`SCALAR_OBJECTIVE`)."""
    names = parse_objectives(objectives)
    ocfg = ctx.cfg.optimizer
    pop = int(population if population is not None else ocfg.population)
    gens = int(generations if generations is not None else ocfg.generations)
    seed = int(seed if seed is not None else ocfg.seed)
    if seed < 0:
        raise GearTwinError("must be >= 0", key="seed", value=seed, shown=f"{seed}")
    lo, hi = _bounds_um(ctx.cfg, bounds)
    vec = ObjectiveVector(names, scalar)
    own = evaluator is None
    ev = evaluator or Evaluator(ctx, backend=backend, workers=workers)
    n0, t0 = ev.evaluations, time.perf_counter()
    history = []

    def fn(X):
        return np.array(ev.map([candidate_of(x) for x in X], fn=vec), float)

    def cb(gen, evals):
        history.append((gen, evals))
        if callable(progress):
            progress(gen, evals)
        elif progress:
            sys.stderr.write(f"optimize: NSGA-II generation {gen:>3}/{gens}  evaluations "
                             f"{evals}  {evals / max(time.perf_counter() - t0, 1e-9):.1f} "
                             f"evals/s\n")
            sys.stderr.flush()

    try:
        F_all, X_all = nsga2(fn, lo, hi, len(names), pop, gens, seed, cb)
    finally:
        if own:
            ev.close()
    idx = non_dominated(F_all)
    idx = idx[np.argsort(F_all[idx, 0], kind="stable")]
    F, X = F_all[idx], X_all[idx]
    coeffs = tuple((m.a, m.b) for m in (ctx.modification(candidate_of(x)) for x in X))
    return ParetoResult(objectives=names, variables=VARIABLES[:X.shape[1]], x_um=X, F=F,
                        coefficients=coeffs, knee=knee_index(F),
                        evaluations=ev.evaluations - n0, population=pop, generations=gens,
                        seed=seed, elapsed_s=time.perf_counter() - t0, backend=ev.backend,
                        workers=ev.workers,
                        scalar=getattr(scalar or SCALAR_OBJECTIVE, "__name__", "custom"),
                        history=tuple(history))


def scalar_point(ctx, result: ParetoResult, candidate) -> np.ndarray:
    """The objective vector of ``candidate`` (e.g. the scalar GA optimum) in the units of
    ``result`` — to place it against the front."""
    return np.array(ObjectiveVector(result.objectives)(candidate, ctx), float)


__all__ = ["OBJECTIVES", "ObjectiveVector", "ParetoResult", "knee_index", "non_dominated",
           "nsga2", "optimize_pareto", "parse_objectives"]
