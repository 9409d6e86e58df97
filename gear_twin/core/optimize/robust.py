"""Robust objective: Eq. 34 averaged over misalignment and manufacturing deviations.

The nominal objective f(m) = Σ_i w_i X_i (Eq. 34) of a modification m (tip relief t, crown
c, lead slope correction C_β) is evaluated at the nodes ξ_j of a quadrature of the
distribution ``cfg.tolerance`` (:class:`~gear_twin.config.schema.ToleranceConfig`):

* the mesh misalignment f_ma ~ U[f_lo, f_hi] (added to the pair's nominal one),
* the amounts t, c, C_β each ~ U[−T, T] around the design with the ISO 1328-1:2013
  tolerances of the grade A (d = pinion reference diameter, b face width, m_n module, mm →
  µm, step √2^(A−5)), scaled by ``scale``:

      f_Hα = (0.4 m_n + 0.001 d + 4)·√2^(A−5)        tip relief (profile slope)
      f_fβ = (0.07 √d + 0.45 √b + 4)·√2^(A−5)        crown (helix form)
      f_Hβ = (0.05 √d + 0.35 √b + 4)·√2^(A−5)        lead slope (helix slope)

  (a perturbed amount below 0 is clipped to 0: the flank model has no negative relief).

Quadrature: the n-point centred rank-1 lattice rule (Korobov) on the unit cube [0, 1)^4,
u_j = frac(j g / n + 1/(2n)), j = 0..n−1, g = (1, a, a², a³) mod n with a the smallest integer >= 2
coprime to n (a = 2 for n = 5); equal weights 1/n. Every one-dimensional marginal is the
n-point midpoint rule (exact for a linear response, error O(n⁻²)); n = 1 is the nominal
point of the deviations and the centre of the f_ma range. The robust result is

    mean = Σ_j f(m; ξ_j) / n,     p90 = the 90th percentile of {f(m; ξ_j)}
    (linear interpolation between order statistics, numpy's default).

Cost: only the gaps change between the nodes — f_ma and C_β move the lead term, the
deviations δt, δc of the amounts add δt ∂g/∂t + δc ∂g/∂c (the flank gaps are linear in the
amounts to 0.3 % of a 10 µm change; :meth:`GearPair.amount_sensitivity`, built once per
pair), so there is one flank (one (a, b) solve) per design; the compliance is the pair's
cached one. On the LTCA provider the nodes' contact problems are independent (each
started cold) and solved in one call, whose chains the compiled kernel runs on its
threads (:func:`~gear_twin.core.contact.ltca.solve_loads_of_fields`); on another provider
each node starts from the node evaluated before it, the nodes taken in the order of the
lead slope they add (f_ma + δC_β).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> from gear_twin.core.flank.modification import PhysicalModification
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> rob = RobustObjective(ctx)
>>> r = rob.evaluate(PhysicalModification(20e-6, 10e-6))
>>> len(r.per_point), bool(r.p90 >= min(r.per_point))
(5, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gear_twin.core.contact.ltca import load_solutions, solve_loads_of_fields
from gear_twin.core.contact.tvms import fit
from gear_twin.core.flank.iso1328 import pinion_tolerances
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.optimize.objective import (
    Evaluation,
    EvaluationContext,
    TvmsProvider,
    evaluate,
    evaluate_with_state,
    evaluation_of_curves,
)
from gear_twin.errors import GearTwinError
from gear_twin.units import to_um

__all__ = [
    "RobustObjective",
    "RobustPoint",
    "RobustResult",
    "iso1328_tolerances",
    "lattice_points",
]

#: percentile reported beside the mean
PERCENTILE = 90.0
#: the nodes on the LTCA provider solve their contact together
#: (:func:`~gear_twin.core.contact.ltca.solve_loads_of_fields`) and fit Eq. 23 on the
#: approaches alone (no :class:`~gear_twin.core.contact.ltca.LtcaResult`: gaps after
#: loading, pressures, shares, KKT); False: the provider's full path, one node after the
#: other (:func:`~gear_twin.core.optimize.objective.evaluate_with_state`), the reference
LEAN_NODES = True


def iso1328_tolerances(geo, grade: int) -> dict[str, float]:
    """ISO 1328-1:2013 f_Hα, f_fβ, f_Hβ (m) of the pinion for the accuracy grade A
    (:mod:`gear_twin.core.flank.iso1328`, which also gives the form and total values)."""
    tol = pinion_tolerances(geo, grade)
    return {k: tol[k] for k in ("f_Halpha", "f_fbeta", "f_Hbeta")}


def lattice_points(n: int, dim: int = 4) -> np.ndarray:
    """(n, dim) nodes in [0, 1) of the centred rank-1 lattice rule (module docstring)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise GearTwinError(f"tolerance.points = {n!r}: must be an integer >= 1")
    a = 2
    while n > 1 and math.gcd(a, n) != 1:
        a += 1
    g = np.array([pow(a, k, n) if n > 1 else 0 for k in range(dim)], dtype=float)
    g[0] = 1.0
    j = np.arange(n, dtype=float)[:, None]
    return np.mod(j * g[None, :] / n + 0.5 / n, 1.0) if n > 1 else np.full((1, dim), 0.5)


@dataclass(frozen=True)
class RobustPoint:
    """One quadrature node: the f_ma offset and the deviations of the amounts (m)."""

    f_ma: float
    d_tip: float
    d_crown: float
    d_lead: float
    weight: float

    def to_dict(self) -> dict:
        return {"f_ma_um": to_um(self.f_ma), "d_tip_relief_um": to_um(self.d_tip),
                "d_crown_um": to_um(self.d_crown), "d_lead_slope_um": to_um(self.d_lead),
                "weight": self.weight}


@dataclass(frozen=True)
class RobustResult:
    """The robust objective of one design: ``mean`` and ``p90`` (m/s², Eq. 34 over the
    nodes), ``per_point`` objectives (m/s²) at ``points``, the nominal evaluation."""

    mean: float
    p90: float
    per_point: tuple[float, ...]
    points: tuple[RobustPoint, ...] = field(repr=False)
    nominal: object = field(default=None, repr=False)
    per_condition_mean: tuple[float, ...] = field(default=(), repr=False)
    modification: object = field(default=None, repr=False)
    physical: object = field(default=None, repr=False)

    @property
    def std(self) -> float:
        """Standard deviation of the objective over the nodes (m/s²)."""
        w = np.array([p.weight for p in self.points])
        x = np.array(self.per_point)
        return float(np.sqrt(np.sum(w * (x - self.mean) ** 2)))

    def to_dict(self) -> dict:
        return {"robust_mean_m_s2": self.mean, "robust_p90_m_s2": self.p90,
                "robust_std_m_s2": self.std,
                "nominal_m_s2": None if self.nominal is None else self.nominal.objective,
                "per_point_m_s2": list(self.per_point),
                "points": [p.to_dict() for p in self.points]}


class RobustObjective:
    """Eq. 34 averaged over ``cfg.tolerance`` (module docstring).

    ``RobustObjective(ctx_or_pair, n_points=None, tolerance=None)``: an
    :class:`EvaluationContext` (or a :class:`~gear_twin.core.pair.GearPair`, whose
    default context is built), the number of nodes (default ``tolerance.points``) and a
    :class:`ToleranceConfig` (default ``cfg.tolerance``). ``evaluate(mod)`` ->
    :class:`RobustResult`; ``context()`` -> a copy of the context whose
    :func:`~gear_twin.core.optimize.objective.evaluate` (hence the Evaluator and the GA)
    minimises the robust mean. Picklable (no open resources).
    """

    def __init__(self, ctx, n_points: int | None = None, tolerance=None) -> None:
        if not isinstance(ctx, EvaluationContext):
            ctx = EvaluationContext.from_config(ctx.cfg, pair=ctx)
        self.ctx = ctx.with_robust(None) if getattr(ctx, "robust", None) else ctx
        tol = tolerance if tolerance is not None else ctx.cfg.tolerance
        n = tol.points if n_points is None else n_points
        lo, hi = tol.f_ma_range
        for name, v in (("tolerance.f_ma_range_um", lo), ("tolerance.f_ma_range_um", hi),
                        ("tolerance.scale", tol.scale)):
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise GearTwinError(f"{name} = {v!r}: must be finite")
        if hi < lo:
            raise GearTwinError(f"tolerance.f_ma_range_um = [{to_um(lo):g}, {to_um(hi):g}]:"
                                f" needs lower <= upper")
        if tol.scale < 0:
            raise GearTwinError(f"tolerance.scale = {tol.scale:g}: must be >= 0")
        self.tolerance = tol
        self.tolerances = iso1328_tolerances(ctx.geo, tol.iso1328_grade)
        u = lattice_points(n)
        half = np.array([self.tolerances[k] * tol.scale
                         for k in ("f_Halpha", "f_fbeta", "f_Hbeta")])
        f = lo + (hi - lo) * u[:, 0]
        dev = (2.0 * u[:, 1:] - 1.0) * half[None, :]
        if n == 1:
            dev[:] = 0.0
        self.points = tuple(RobustPoint(float(f[j]), float(dev[j, 0]), float(dev[j, 1]),
                                        float(dev[j, 2]), 1.0 / n) for j in range(n))
        #: evaluation order: by the lead slope the node adds (f_ma + δC_β), so that a
        #: warm start (providers other than the LTCA's) comes from the nearest gap tilt
        self._order = tuple(int(j) for j in np.argsort(f + dev[:, 2], kind="stable"))

    # ------------------------------------------------------------------ evaluation
    def _physical(self, mod) -> PhysicalModification:
        if isinstance(mod, PhysicalModification):
            return mod
        m = self.ctx.modification(mod)
        return self.ctx.provider.to_physical(m)

    def _ctx_for(self, ctx) -> EvaluationContext:
        """This objective's context, or ``ctx``'s working conditions on it (the
        evaluator's ``conditions=`` override)."""
        if ctx is None or ctx is self.ctx or tuple(ctx.conditions) == self.ctx.conditions:
            return self.ctx
        return ctx.with_robust(None)

    def evaluate(self, mod, nominal: bool = True, ctx=None) -> RobustResult:
        """The :class:`RobustResult` of ``mod`` (Modification, PhysicalModification,
        (a, b)); ``nominal``: also the nominal Eq. 34 (one more evaluation); ``ctx``: a
        context whose working conditions replace this objective's."""
        c = self._ctx_for(ctx)
        phys = self._physical(mod)
        m0 = c.modification(phys)
        base_mis = c.pair.misalignment
        n = len(self.points)
        per, rows, warm = [0.0] * n, [()] * n, None
        nodes = []
        for j in self._order:
            pt = self.points[j]
            m = Modification(m0.a, m0.b, phys.lead_slope + pt.d_lead)
            dev = (max(-phys.tip_relief, pt.d_tip), max(-phys.crown, pt.d_crown))
            nodes.append((j, m, base_mis.shifted(pt.f_ma), dev))
        if isinstance(c.provider, TvmsProvider):
            # the LTCA's nodes are independent (each started cold): one batched solve
            # (lean) or one provider call per node (the reference); bit-identical
            evs = _lean_nodes(c, nodes) if LEAN_NODES else [
                evaluate_with_state(m, c, misalignment=mis, deviation=dev)[0]
                for _, m, mis, dev in nodes]
            for (j, *_), ev in zip(nodes, evs):
                per[j], rows[j] = ev.objective, ev.per_condition_rms
        else:
            for j, m, mis, dev in nodes:    # another provider: each node warm from the last
                ev, warm = evaluate_with_state(m, c, misalignment=mis, warm=warm,
                                               deviation=dev)
                per[j], rows[j] = ev.objective, ev.per_condition_rms
        x = np.array(per)
        w = np.array([p.weight for p in self.points])
        nom = evaluate(m0, c) if nominal else None
        return RobustResult(mean=float(np.sum(w * x)), p90=float(np.percentile(x, PERCENTILE)),
                            per_point=tuple(per), points=self.points, nominal=nom,
                            per_condition_mean=tuple(float(v) for v in w @ np.array(rows)),
                            modification=m0, physical=phys)

    def evaluation(self, mod, ctx=None):
        """An :class:`~gear_twin.core.optimize.objective.Evaluation` of ``mod`` whose
        ``objective`` is the robust mean, ``per_condition_rms`` the node-mean X_i and
        ``robust`` the :class:`RobustResult` (without the nominal: the GA's call)."""
        r = self.evaluate(mod, nominal=False, ctx=ctx)
        m = r.modification
        return Evaluation(float(m.a), float(m.b), r.per_condition_mean, r.mean,
                          self._ctx_for(ctx).conditions, (), r.physical,
                          float(r.physical.lead_slope), robust=r)

    def context(self) -> EvaluationContext:
        """A copy of the context that evaluates this robust objective."""
        return self.ctx.with_robust(self)


def _node_models(c: EvaluationContext, nodes) -> list:
    """The fitted TVMS model (Eq. 23) of each node (j, modification, misalignment,
    (δt, δc)) on the LTCA provider: the gaps of
    :meth:`~gear_twin.core.pair.GearPair.deviated_gaps` (those of
    :meth:`~gear_twin.core.pair.GearPair.tvms_deviated`), every node's fit loads in one
    contact solve (:func:`~gear_twin.core.contact.ltca.solve_loads_of_fields`: the nodes'
    chains run on the kernel's threads), fitted on the approaches alone."""
    pair = c.provider.pair
    torques = [float(T) for T in pair.cfg.ltca.fit_loads]
    fields = [pair.deviated_gaps(m, dev, mis) for _, m, mis, dev in nodes]
    comp = pair.compliance
    models = []
    for F, p, Z in solve_loads_of_fields(comp, fields, torques):
        pair.tvms_fits += 1
        models.append(fit(load_solutions(comp, torques, F, p, Z),
                          pair.cfg.ltca.stiffness_definition))
    return models


def _lean_nodes(c: EvaluationContext, nodes) -> list:
    """The :class:`Evaluation` of each node of :func:`_node_models`: bit-identical to the
    provider's path, node by node (test_robust.py)."""
    return [evaluation_of_curves(m, c, TvmsProvider.curves_of(model, c.torques))
            for (_, m, _, _), model in zip(nodes, _node_models(c, nodes))]
