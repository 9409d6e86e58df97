"""The answer verified beyond the GA's grid: objective values with their discretisation
error, the GA's best candidates re-ranked, and the FE compliance as a second model.

The Eq. 34 objective (or the robust mean) of a design is computed on the GA's LTCA grid
(``ltca.positions_per_mesh_cycle`` x ``ltca.points_per_contact_line``) and on a finer one
(``verification.fine_positions_per_mesh_cycle`` x ``fine_points_per_contact_line``; by
default the same positions and twice the points per contact line). The discretisation
error of a value is estimated by the one function :func:`objective_with_error` (the second
grid from :func:`gear_twin.core.optimize.discretisation.fine_grid`):

    error = |f(GA grid) - f(fine grid)|

— the change the refinement makes, taken as the error of the GA grid's value and, as a
bound, of the fine value too: with the rolling cells the objective converges without
the old oscillation (docs/ltca-tvms.md §5), but its order of convergence is not
established for every design, so no Richardson extrapolation is made and the fine value
is not assumed to be better by a known factor. When the FE influence cache
of the pair exists (``verification.fe: auto``, ``ltca.compliance: slice``), the design is
also evaluated with the FE compliance on the fine grid; the reported (verified) value is
then the FE one and ``|f_FE - f_fine|`` is the model uncertainty (slice vs FE).

:func:`verify` takes the GA's best distinct candidates (:attr:`OptimizationResult.candidates`,
``verification.candidates``, default 20), evaluates each through
:func:`objective_with_error` and ranks them by the verified value; the reported optimum is
the best after verification, or — when the GA's best and others are equivalent to it
(:mod:`gear_twin.core.optimize.verdict`) — the one the stated secondary criterion prefers.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> from gear_twin.core.flank.modification import PhysicalModification
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> v = objective_with_error(PhysicalModification(20e-6, 10e-6), Verifier.of(ctx))
>>> v.error, v.value == v.ga_grid      # the synthetic stiffness has no grid
(0.0, True)
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Sequence

from gear_twin.config.variation import with_section
from gear_twin.core.contact.fe.build import cache_status
from gear_twin.core.optimize.discretisation import fine_grid as default_fine_grid
from gear_twin.core.optimize.objective import EvaluationContext, TvmsProvider, evaluate
from gear_twin.core.flank.modification import Modification
from gear_twin.core.optimize.robust import RobustObjective, iso1328_tolerances
from gear_twin.core.optimize.verdict import Design, choose
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError
from gear_twin.units import to_um

#: candidates whose amounts agree to this many µm are one candidate (GA duplicates)
DISTINCT_UM = 1e-3
#: equivalent candidates (best verified first) whose robust result breaks the tie
TIE_BREAK_MAX = 3


@dataclass(frozen=True)
class ObjectiveValue:
    """One design's objective (m/s²) with its uncertainty: ``value`` the verified value
    (FE on the fine grid when available, else the fine grid), ``error`` its
    discretisation error estimate, ``ga_grid`` / ``fine`` / ``fe`` the values on each
    grid and model (``fe`` None without the FE cache), per working condition the same
    (``per_condition`` of the verified value, ``per_condition_error``,
    ``per_condition_ga_grid``), and the fine
    grid's :class:`~gear_twin.core.optimize.robust.RobustResult` when the objective is
    the robust mean."""

    value: float
    error: float
    ga_grid: float
    fine: float
    fe: float | None = None
    per_condition: tuple[float, ...] = ()
    per_condition_error: tuple[float, ...] = ()
    robust: Any = field(default=None, repr=False)
    per_condition_ga_grid: tuple[float, ...] = ()

    @property
    def model_error(self) -> float | None:
        """|FE − slice| on the fine grid (m/s²; None without the FE cache)."""
        return None if self.fe is None else abs(self.fe - self.fine)

    @property
    def uncertainty(self) -> float:
        """Discretisation and model (slice vs FE) uncertainty combined in quadrature."""
        return math.hypot(self.error, self.model_error or 0.0)

    def to_dict(self) -> dict:
        """The JSON form (every objective value of ``--json`` with its error)."""
        return {"value_m_s2": self.value, "error_m_s2": self.error,
                "ga_grid_m_s2": self.ga_grid, "fine_grid_m_s2": self.fine,
                "fe_m_s2": self.fe, "model_error_m_s2": self.model_error,
                "uncertainty_m_s2": self.uncertainty,
                "per_condition_m_s2": list(self.per_condition),
                "per_condition_error_m_s2": list(self.per_condition_error),
                "per_condition_ga_grid_m_s2": list(self.per_condition_ga_grid)}


class Verifier:
    """The GA's context (``ctx``), the fine-grid context (``fine``) and the FE context on
    the fine grid (``fe``, or None: ``fe_status`` says why) with the settings of
    ``cfg.verification``. :meth:`of` builds them; a test may hand in its own contexts."""

    def __init__(self, ctx: EvaluationContext, fine: EvaluationContext,
                 fe: EvaluationContext | None = None, fe_status: str = "",
                 grids: tuple = ((0, 0), (0, 0)), settings=None) -> None:
        self.ctx, self.fine, self.fe = ctx, fine, fe
        self.fe_status = fe_status
        self.grids = grids
        self.settings = settings if settings is not None else ctx.cfg.verification
        self.tolerances_um = tie_tolerances_um(ctx, self.settings.tie_tolerance_um)

    @classmethod
    def of(cls, ctx: EvaluationContext, settings=None) -> Verifier:
        """The verifier of ``ctx``: its pair at the fine grid (the same provider when the
        stiffness does not come from the LTCA), the FE pair when its cache exists."""
        s = settings if settings is not None else ctx.cfg.verification
        lt = ctx.cfg.ltca
        coarse = (lt.positions_per_mesh_cycle, lt.points_per_contact_line)
        rule = default_fine_grid(ctx.cfg)        # the one doubling rule of the estimate
        fine_grid = (s.fine_positions_per_mesh_cycle or rule[0],
                     s.fine_points_per_contact_line or rule[1])
        if not isinstance(ctx.provider, TvmsProvider):
            return cls(ctx, ctx, None, f"stiffness provider {ctx.provider.name}: no LTCA "
                       f"grid", (coarse, coarse), s)
        fine = _at_grid(ctx, ctx.pair, fine_grid, _grid_key(s))
        fe, why = None, "verification.fe = off"
        if s.fe == "auto":
            fe, why = _fe_context(ctx, fine_grid)
        return cls(ctx, fine, fe, why, (coarse, fine_grid), s)

    def with_conditions(self, conditions) -> Verifier:
        """The same verifier (shared compliances) for other working conditions."""
        conds = tuple(conditions)
        return Verifier(self.ctx.with_conditions(conds), _conditions(self.fine, conds),
                        None if self.fe is None else _conditions(self.fe, conds),
                        self.fe_status, self.grids, self.settings)

    def to_dict(self) -> dict:
        """The verification settings as JSON."""
        (p0, n0), (p1, n1) = self.grids
        return {"ga_grid": {"positions_per_mesh_cycle": p0, "points_per_contact_line": n0},
                "fine_grid": {"positions_per_mesh_cycle": p1, "points_per_contact_line": n1},
                "fe": self.fe is not None, "fe_status": self.fe_status or "FE cache found",
                "error_estimate": "|f(GA grid) - f(fine grid)|",
                "tie_tolerance_um": self.tolerances_um,
                "candidates": self.settings.candidates}


def tie_tolerances_um(ctx, tie_tolerance_um=None) -> dict[str, float]:
    """Amounts (µm) below which two designs are equivalent: ``tie_tolerance_um`` for each
    amount, else the ISO 1328-1 tolerances of ``tolerance.iso1328_grade`` (f_Hα for the
    tip relief, f_fβ for the crown, f_Hβ for the lead slope)."""
    if tie_tolerance_um is not None:
        t = float(tie_tolerance_um)
        if not math.isfinite(t) or t <= 0:
            raise GearTwinError(f"verification.tie_tolerance_um = {tie_tolerance_um!r}: "
                                f"must be > 0 um")
        return {"tip_relief": t, "crown": t, "lead_slope": t, "source": "tie_tolerance_um"}
    grade = ctx.cfg.tolerance.iso1328_grade
    tol = iso1328_tolerances(ctx.geo, grade)
    return {"tip_relief": to_um(tol["f_Halpha"]), "crown": to_um(tol["f_fbeta"]),
            "lead_slope": to_um(tol["f_Hbeta"]), "source": f"ISO 1328-1 grade {grade}"}


def _conditions(ctx: EvaluationContext, conds) -> EvaluationContext:
    c = ctx.with_conditions(conds)
    if ctx.robust is None:
        return c
    rob = ctx.robust
    return RobustObjective(c.with_robust(None), len(rob.points), rob.tolerance).context()


def _with_robust_like(ref: EvaluationContext, ctx: EvaluationContext) -> EvaluationContext:
    if ref.robust is None:
        return ctx
    return RobustObjective(ctx, len(ref.robust.points), ref.robust.tolerance).context()


def _grid_key(settings) -> tuple[str, int | None]:
    """The key that set the verification grid (the one a refusal names) and its value;
    both keys (value None) when neither or both are set."""
    p, n = settings.fine_positions_per_mesh_cycle, settings.fine_points_per_contact_line
    if n is not None and p is None:
        return "verification.fine_points_per_contact_line", n
    if p is not None and n is None:
        return "verification.fine_positions_per_mesh_cycle", p
    return "verification.fine_positions_per_mesh_cycle x fine_points_per_contact_line", None


def _at_grid(ctx, pair: GearPair, grid, key=(None, None)) -> EvaluationContext:
    """``ctx`` on ``pair`` at ``grid`` (positions, points); a refused grid names the
    ``key`` (name, value) that set it."""
    try:
        p = pair.with_discretisation(*grid)
    except GearTwinError as exc:
        name, value = key if key[0] else _grid_key(ctx.cfg.verification)
        shown = f"{grid[0]} x {grid[1]}"
        if value is not None:
            shown = f"{value} (grid {shown})"
        raise GearTwinError(f"{name} = {shown}: {exc}") from None
    c = EvaluationContext(p, ctx.model, ctx.conditions, TvmsProvider(p))
    return _with_robust_like(ctx, c)


def _fe_context(ctx, grid) -> tuple[EvaluationContext | None, str]:
    """The FE context on ``grid`` when both gears' FE caches are valid, else (None, why)."""
    cfg = ctx.cfg
    if cfg.fe.compliance != "slice":
        return None, f"ltca.compliance = {cfg.fe.compliance}: the GA already uses it"
    for gear in (0, 1):
        status, path, cause = cache_status(ctx.geo, gear, cfg.fe)
        if status != "ok":
            return None, (f"FE cache {status}: {path}{' (' + cause + ')' if cause else ''}"
                          f"; build it with gear-twin fe-compliance")
    fe_cfg = with_section(cfg, "fe", compliance="fe")
    pair = GearPair(fe_cfg, ctx.geo, misalignment=ctx.pair.misalignment)
    return _at_grid(ctx, pair, grid), ""


def _design(candidate):
    """A GA Evaluation as its PhysicalModification (or (a, b, lead slope)); else as is."""
    if hasattr(candidate, "per_condition_rms"):
        if candidate.physical is not None:
            return candidate.physical
        return Modification(candidate.a, candidate.b, candidate.lead_slope)
    return candidate


def objective_with_error(candidate, verifier: Verifier, ga_evaluation=None) -> ObjectiveValue:
    """THE estimate of an objective value's discretisation error (module docstring):
    ``candidate`` on the GA grid (``ga_evaluation`` if already computed), on the fine
    grid and, when available, with the FE compliance on the fine grid."""
    cand = _design(candidate)
    coarse = ga_evaluation if ga_evaluation is not None else evaluate(cand, verifier.ctx)
    fine = coarse if verifier.fine is verifier.ctx else evaluate(cand, verifier.fine)
    fe = None if verifier.fe is None else evaluate(cand, verifier.fe)
    best = fe if fe is not None else fine
    err = abs(coarse.objective - fine.objective)
    per_err = tuple(abs(a - b) for a, b in zip(coarse.per_condition_rms,
                                                fine.per_condition_rms))
    return ObjectiveValue(float(best.objective), float(err), float(coarse.objective),
                          float(fine.objective), None if fe is None else float(fe.objective),
                          tuple(float(x) for x in best.per_condition_rms), per_err,
                          getattr(best, "robust", None),
                          tuple(float(x) for x in coarse.per_condition_rms))


@dataclass(frozen=True)
class VerifiedCandidate:
    """One GA candidate: its GA evaluation, its :class:`ObjectiveValue`, its rank in the
    GA (0: the GA's best) and after verification."""

    evaluation: Any
    value: ObjectiveValue
    ga_rank: int
    rank: int

    @property
    def amounts_um(self) -> tuple[float, float, float]:
        """(tip relief, crown, lead slope) µm."""
        p = self.evaluation.physical
        return (to_um(p.tip_relief), to_um(p.crown), to_um(p.lead_slope))

    def to_dict(self) -> dict:
        t, c, s = self.amounts_um
        return {"tip_relief_um": t, "crown_um": c, "lead_slope_um": s,
                "a": self.evaluation.a, "b": self.evaluation.b, "ga_rank": self.ga_rank,
                "rank": self.rank, "objective": self.value.to_dict()}


def distinct_best(evaluations: Sequence, n: int) -> tuple:
    """The ``n`` best evaluations (lowest objective) whose amounts differ by more than
    :data:`DISTINCT_UM` (GA duplicates dropped), best first."""
    out, seen = [], set()
    for ev in sorted(evaluations, key=lambda e: e.objective):
        p = ev.physical
        key = tuple(round(to_um(v) / DISTINCT_UM) for v in
                    (p.tip_relief, p.crown, p.lead_slope)) if p is not None else (ev.a, ev.b)
        if key in seen:
            continue
        seen.add(key)
        out.append(ev)
        if len(out) >= n:
            break
    return tuple(out)


def robust_on_fine(candidate, verifier: Verifier):
    """The robust result (mean, p90 over ``cfg.tolerance``) of ``candidate`` on the
    fine grid (the tie-break's secondary criterion)."""
    base = verifier.fine.with_robust(None)
    return RobustObjective(base).evaluate(_design(candidate), nominal=False)


def design_of(name: str, cand: VerifiedCandidate, robust=None) -> Design:
    """A :class:`~gear_twin.core.optimize.verdict.Design` of a verified candidate."""
    return Design(name, cand.amounts_um, cand.value,
                  robust if robust is not None else cand.value.robust)


@dataclass(frozen=True)
class Verification:
    """The re-ranked candidates (best verified value first), the reported optimum
    (``best``: the best verified, or an equivalent one the tie-break prefers), the GA's
    own best, the comparisons that chose it and the verifier's settings."""

    candidates: tuple[VerifiedCandidate, ...]
    best: VerifiedCandidate
    ga_best: VerifiedCandidate
    comparisons: tuple = ()
    equivalent: tuple[int, ...] = ()
    settings: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    def to_dict(self) -> dict:
        """The JSON form (``verification`` of ``optimize --json``)."""
        return {"best": self.best.to_dict(), "ga_best": self.ga_best.to_dict(),
                "ga_best_is_verified_best": self.best is self.ga_best,
                "equivalent_ranks": list(self.equivalent),
                "comparisons": [c.to_dict() for c in self.comparisons],
                "candidates": [c.to_dict() for c in self.candidates],
                "settings": self.settings, "elapsed_s": self.elapsed_s}


def verify(candidates: Sequence, verifier: Verifier, robust_fn=robust_on_fine
           ) -> Verification:
    """Re-rank ``candidates`` (GA evaluations, best first) by their verified value and
    choose the reported optimum: the best verified one, or among it and the candidates
    equivalent to it (at most :data:`TIE_BREAK_MAX`, best verified first) the one the
    secondary criterion prefers (``robust_fn(candidate, verifier)``: its robust result,
    computed only for those)."""
    if not candidates:
        raise GearTwinError("verification: no candidates (the GA evaluated nothing)")
    t0 = time.perf_counter()
    vals = [objective_with_error(ev, verifier, ga_evaluation=ev) for ev in candidates]
    order = sorted(range(len(vals)), key=lambda i: vals[i].value)
    ranked = tuple(VerifiedCandidate(candidates[i], vals[i], i, r)
                   for r, i in enumerate(order))
    tol = verifier.tolerances_um
    top = design_of("rank 0", ranked[0])
    tied = [c for c in ranked[1:]
            if choose([top, design_of(f"rank {c.rank}", c)], tol)[1][0].outcome == "tied"]
    pool = [ranked[0]] + tied[:TIE_BREAK_MAX - 1]
    best, comps = ranked[0], []
    if len(pool) > 1:
        designs = [design_of(f"rank {c.rank}", c,
                             None if c.value.robust is not None else robust_fn(c.evaluation,
                                                                               verifier))
                   for c in pool]
        chosen, comps = choose(designs, tol)
        best = pool[[d.name for d in designs].index(chosen.name)]
    ga_best = next(c for c in ranked if c.ga_rank == 0)
    return Verification(ranked, best, ga_best, tuple(comps),
                        tuple(c.rank for c in tied), verifier.to_dict(),
                        time.perf_counter() - t0)
