"""The full-working-condition objective (paper Eqs. 34-35) over loads × speeds × weights.

For a modification, every working condition i (pinion torque T_i, pinion speed n_i,
weight w_i) gets the RMS vibration acceleration along the line of action X_i (Eq. 35,
:meth:`gear_twin.core.dynamics.model.DynamicModel.rms_accel`: harmonic balance on the TVMS of that
modification at T_i), and the objective is

    f = Σ_i w_i X_i,   Σ_i w_i = 1                                            (Eq. 34)

which is the paper's plain mean ``Σ X / N`` for equal weights (the default: the 7 loads
100, 150, …, 400 N·m at 5000 rpm). Unequal weights make it a duty-cycle mean.

Cost per candidate: one TVMS model (three LTCA solves at ``cfg.ltca.fit_loads``, Eq. 23,
on the cached compliance) and one (2N+1) harmonic-balance solve per condition on the
receptance cached per speed (:class:`EvaluationContext`).

Where the stiffness comes from is a *provider*: :class:`~gear_twin.core.pair.TvmsProvider`
(the real one, the three-load fit of :class:`gear_twin.core.pair.GearPair` on its cached
compliance) or :class:`SyntheticProvider` (a closed-form stand-in with the same interface, for fast
tests of the optimiser and the evaluator back ends; never used for results).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> ev = evaluate(PhysicalModification(20e-6, 10e-6), ctx)
>>> len(ev.per_condition_rms), ev.objective > 0
(7, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Sequence


from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stiffness import synthetic_stiffness
from gear_twin.core.flank.modification import Modification, PhysicalModification
# the LTCA stiffness provider lives beside the pair it wraps (the run-up uses it too)
from gear_twin.core.pair import GearPair, TvmsProvider
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um, to_um


# =========================================================================== conditions
@dataclass(frozen=True)
class Condition:
    """One working condition: pinion torque (N·m), pinion speed (rpm), weight (sum 1)."""

    torque_Nm: float
    speed_rpm: float
    weight: float


def make_conditions(loads: Sequence[float], speeds_rpm: Sequence[float],
                    weights: Sequence[float] | None = None) -> tuple[Condition, ...]:
    """Loads × speeds (load-major) with weights normalised to sum 1 (None: equal).

    Raises GearTwinError naming the quantity (``loads``, ``speeds_rpm``, ``weights``) for
    an empty list, a value <= 0, a wrong number of weights or all-zero / negative weights.
    """
    loads = [float(v) for v in loads]
    speeds = [float(v) for v in speeds_rpm]
    for name, vals, unit in (("loads", loads, "N m"), ("speeds_rpm", speeds, "rpm")):
        if not vals:
            raise GearTwinError("needs at least one value", key=name)
        for v in vals:
            if not math.isfinite(v) or v <= 0:
                raise GearTwinError(f"must be a positive {unit} value", key=name, value=v,
                                    shown=f"{v:g}", sep=" value ")
    n = len(loads) * len(speeds)
    if weights is None:
        w = [1.0] * n
    else:
        w = [float(v) for v in weights]
        if len(w) != n:
            raise GearTwinError(f"{len(w)} values given, needs one per load x speed "
                                f"({len(loads)} x {len(speeds)} = {n})", key="weights")
        if any((not math.isfinite(v)) or v < 0 for v in w) or sum(w) <= 0:
            raise GearTwinError("must be >= 0 and not all zero", key="weights", value=w,
                                shown=f"{w}")
    total = sum(w)
    if not math.isfinite(total):   # 1e308 + 1e308 = inf would make every weight 0
        raise GearTwinError("their sum overflows to inf; scale them down (only their ratios "
                            "matter)", key="weights", value=w)
    out, i = [], 0
    for T in loads:
        for s in speeds:
            out.append(Condition(T, s, w[i] / total))
            i += 1
    return tuple(out)


def conditions_from_config(cfg) -> tuple[Condition, ...]:
    """``cfg.operating.conditions`` as :class:`Condition` objects."""
    return tuple(Condition(float(T), float(s), float(w))
                 for T, s, w in cfg.operating.conditions)


# =========================================================================== candidates
@dataclass(frozen=True)
class Evaluation:
    """Result of :func:`evaluate` (SI: m/s²). ``per_condition_rms[i]`` is X (Eq. 35)
    at ``conditions[i]``; ``objective`` = Σ w_i X_i (Eq. 34)."""

    a: float
    b: float
    per_condition_rms: tuple[float, ...]
    objective: float
    conditions: tuple[Condition, ...] = field(repr=False)
    dynamic_factor: tuple[float, ...] = field(default=(), repr=False)
    physical: PhysicalModification | None = None
    lead_slope: float = 0.0        # m, lead slope correction C_β of the modification
    robust: Any = field(default=None, repr=False)   # RobustResult when the objective is robust


# =========================================================================== providers


class SyntheticProvider:
    """A closed-form stand-in for the LTCA stiffness (tests and benchmarks only).

    Helical-like smooth curve (``synthetic_stiffness(kind='smooth')``), mean
    ``k0 (T/250)^0.08 (1 − 0.003·crown_µm)`` and relative ripple
    ``r0 |1 − tip_µm / (20 (T/250)^0.8)| + 0.004 crown_µm/10 + 0.01 + 0.003 |f_µm|``
    (f = C_β + the misalignment's slope at zero torque, µm) — the ripple
    vanishes where the tip relief matches the load's deflection, so single-load optima
    differ from the full-range optimum, as in the paper. Physical ↔ coefficients:
    tip_µm = 6000 a, crown_µm = 26000 b (roughly the real pair's scale).
    """

    name = "synthetic"

    def __init__(self, n: int = 48, k0: float = 4.5e8, r0: float = 0.06) -> None:
        self.n, self.k0, self.r0 = int(n), float(k0), float(r0)

    def _tip_crown_um(self, mod) -> tuple[float, float]:
        return 6000.0 * mod.a, 26000.0 * mod.b

    def curves_and_state(self, mod, torques, misalignment=None, warm=None, deviation=None):
        return self.curves(mod, torques, misalignment, warm, deviation), None

    def curves(self, mod, torques, misalignment=None, warm=None, deviation=None) -> list:
        tip, crown = self._tip_crown_um(mod)
        if deviation is not None:
            tip, crown = tip + to_um(deviation[0]), crown + to_um(deviation[1])
        slope = to_um(abs(getattr(mod, "lead_slope", 0.0) +
                          (misalignment.slope(0.0) if misalignment is not None else 0.0)))
        out = []
        for T in torques:
            s = float(T) / 250.0
            mean = self.k0 * s ** 0.08 * (1.0 - 0.003 * crown)
            ripple = self.r0 * abs(1.0 - tip / (20.0 * s ** 0.8)) + 0.0004 * crown + 0.01 \
                + 0.003 * slope
            if not (mean > 0 and ripple < 1.0):
                raise GearTwinError("the synthetic stiffness (--stiffness synthetic) is not "
                                    f"positive at this load (ripple {ripple:.3g}, tip relief "
                                    f"{tip:.0f} um); use a larger load or --stiffness ltca",
                                    key="torque_Nm", value=float(T), shown=f"{float(T):g}")
            out.append(synthetic_stiffness(self.n, mean, ripple, "smooth"))
        return out

    def from_physical(self, cand: PhysicalModification) -> Modification:
        return Modification(to_um(cand.tip_relief) / 6000.0, to_um(cand.crown) / 26000.0,
                            cand.lead_slope)

    def to_physical(self, mod) -> PhysicalModification:
        tip, crown = self._tip_crown_um(mod)
        return PhysicalModification(from_um(tip), from_um(crown),
                                    lead_slope=getattr(mod, "lead_slope", 0.0))


# =========================================================================== context
class EvaluationContext:
    """Everything :func:`evaluate` reuses between candidates: the gear pair (config,
    geometry, compliance), the dynamic model, the working conditions, the stiffness
    provider and the receptance H(nω_m) per speed. Picklable (the process pool and Dask
    workers receive one copy each)."""

    def __init__(self, pair: GearPair, model, conditions, provider, robust=None) -> None:
        self.pair, self.model = pair, model
        #: a RobustObjective (gear_twin.core.optimize.robust) that :func:`evaluate` uses
        #: instead of the nominal Eq. 34, or None
        self.robust = robust
        self.cfg, self.geo = pair.cfg, pair.geo
        self.conditions = tuple(conditions)
        if not self.conditions:
            raise GearTwinError("working conditions: none given")
        self.provider = provider
        self.torques = tuple(sorted({c.torque_Nm for c in self.conditions}))
        self.receptances = {s: model.receptance(s)
                            for s in sorted({c.speed_rpm for c in self.conditions})}

    @classmethod
    def from_config(cls, cfg, conditions=None, provider=None, geo=None,
                    compliance=None, pair: GearPair | None = None) -> EvaluationContext:
        """Context for ``cfg`` or ``pair`` (conditions default: ``cfg.operating``;
        provider default: :class:`TvmsProvider` on the pair)."""
        pair = pair or GearPair(cfg, geo, compliance)
        model = DynamicModel(pair.cfg, pair.geo)
        conditions = conditions_from_config(pair.cfg) if conditions is None else conditions
        provider = provider or TvmsProvider(pair)
        return cls(pair, model, conditions, provider)

    def with_conditions(self, conditions) -> EvaluationContext:
        """The same context (shared provider / compliance) for other conditions."""
        return EvaluationContext(self.pair, self.model, conditions, self.provider,
                                 self.robust)

    def with_robust(self, robust) -> EvaluationContext:
        """The same context whose :func:`evaluate` is ``robust.evaluation`` (None: the
        nominal Eq. 34)."""
        return EvaluationContext(self.pair, self.model, self.conditions, self.provider,
                                 robust)

    def modification(self, candidate) -> Modification:
        """A Modification from a Modification, a PhysicalModification or an (a, b) pair."""
        if isinstance(candidate, PhysicalModification):
            return self.provider.from_physical(candidate)
        if isinstance(candidate, Modification):
            return candidate
        if hasattr(candidate, "a") and hasattr(candidate, "b"):
            return Modification(float(candidate.a), float(candidate.b))
        a, b = candidate
        return Modification(float(a), float(b))


def evaluate(mod, ctx: EvaluationContext, with_dynamic_factor: bool = False,
             misalignment=None, warm=None, deviation=None) -> Evaluation:
    """Eq. 34 objective and Eq. 35 RMS accelerations of one modification (the robust
    mean instead when the context has a robust objective, ``ctx.robust``).

    Parameters
    ----------
    mod : :class:`~gear_twin.core.flank.modification.Modification`, :class:`PhysicalModification`
        (tip relief, crown in m) or an (a, b) pair.
    ctx : :class:`EvaluationContext`.
    with_dynamic_factor : also compute the dynamic factors (full steady state per
        condition; ~2x slower).
    misalignment : a :class:`~gear_twin.core.contact.misalignment.Misalignment` replacing
        the pair's nominal one (this evaluation is then nominal, never robust).
    warm : LTCA results of a neighbouring case to warm-start the contact solver.
    deviation : (δt, δc) m, deviations of the tip relief and crown applied to the gaps
        (a tolerance point of the robust objective).
    """
    if ctx.robust is not None and misalignment is None and not with_dynamic_factor:
        return ctx.robust.evaluation(mod, ctx)
    return evaluate_with_state(mod, ctx, with_dynamic_factor, misalignment, warm,
                               deviation)[0]


def evaluate_with_state(mod, ctx: EvaluationContext, with_dynamic_factor: bool = False,
                        misalignment=None, warm=None, deviation=None):
    """(:class:`Evaluation`, the provider's LTCA state for a warm start): the nominal
    Eq. 34 of :func:`evaluate` (never the robust one)."""
    physical = mod if isinstance(mod, PhysicalModification) else None
    m = ctx.modification(mod)
    mis = ctx.pair.misalignment if misalignment is None else misalignment
    curve_list, state = ctx.provider.curves_and_state(m, ctx.torques, mis, warm, deviation)
    return evaluation_of_curves(m, ctx, curve_list, physical, with_dynamic_factor), state


def evaluation_of_curves(m: Modification, ctx: EvaluationContext, curve_list,
                         physical: PhysicalModification | None = None,
                         with_dynamic_factor: bool = False) -> Evaluation:
    """The :class:`Evaluation` of ``m`` from its mesh stiffness curves, one per
    ``ctx.torques`` (the provider's): X_i per condition (Eq. 35) and Eq. 34."""
    curves = dict(zip(ctx.torques, curve_list))
    rms, dyn = [], []
    for c in ctx.conditions:
        rec = ctx.receptances[c.speed_rpm]
        if with_dynamic_factor:
            ss = ctx.model.steady_state(curves[c.torque_Nm], c.torque_Nm, c.speed_rpm,
                                        receptance=rec)
            rms.append(ss.rms_accel_m_s2)
            dyn.append(ss.dynamic_factor)
        else:
            rms.append(ctx.model.rms_accel(curves[c.torque_Nm], c.torque_Nm, c.speed_rpm,
                                           receptance=rec))
    objective = float(sum(c.weight * x for c, x in zip(ctx.conditions, rms)))
    return Evaluation(float(m.a), float(m.b), tuple(rms), objective, ctx.conditions,
                      tuple(dyn), physical, float(m.lead_slope))
