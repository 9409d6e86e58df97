"""The paper's Table 3 and Table 4, computed by our model.

* **Table 3 analogue** (:func:`table3`): our GA optimum (physical bounds of the config,
  Eq. 34) for the single loads 100, 300 and 400 N·m and for the full working range,
  as (a, b) and physical amounts, next to the paper's printed coefficients.
* **Table 4 analogue** (:func:`table4`): the RMS acceleration along the line of action
  (Eq. 35) at 100, 150, …, 400 N·m and the average (Eq. 34) for our four schemes, the
  unmodified pair and the paper's printed Table 3 coefficients evaluated by our model
  (b read in ``cfg.modification.axial_length_unit``, see :mod:`gear_twin.core.flank.modification`).
* :func:`run` gathers both and the claim check in a :class:`SchemesResult`; the rows are
  :class:`Table3Row` / :class:`Table4Row`, each with one ``to_dict()`` for the JSON.
* :func:`check_claim`: the paper's main claim — the full-range optimum has the lowest
  average of the four schemes, while single-load optima win only near their own load —
  with the verdict holds / fails / not resolved against the combined uncertainty
  (:func:`gear_twin.core.optimize.verdict.claim_verdict`).

With a :class:`~gear_twin.core.optimize.verification.Verifier` (``run`` builds one) every
GA optimum is the best of its candidates re-ranked on the fine grid (and the FE when its
cache exists), and every Table 4 value is the verified one with its discretisation error
and the GA grid's value beside it.

Note: our full-range optimum minimises exactly the Table 4 average (Eq. 34 over the
same 7 loads), so it has the lowest average among *our* schemes unless the GA misses the
optimum; the informative parts are the margins and where each scheme wins.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> rows = table4(ctx, {"unmodified": ("Unmodified", (0.0, 0.0))})
>>> rows[0].name, len(rows[0].rms_m_s2), rows[0].to_dict()['average_error_m_s2']
('unmodified', 7, None)
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from typing import Any
from collections.abc import Sequence

from gear_twin.config.schema import Scheme
from gear_twin.core.flank.modification import Modification
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import Condition, evaluate
from gear_twin.core.optimize.verdict import Design, claim_verdict
from gear_twin.core.optimize.verification import Verifier, objective_with_error, robust_on_fine
from gear_twin.units import to_um

#: Table 3 single-load optima of the paper (N·m)
SINGLE_LOADS = (100.0, 300.0, 400.0)
#: the paper's Table 3 row next to our optimum at a single load (and the full range)
PAPER_ROW_OF_LOAD = {100.0: "scheme1", 300.0: "scheme2", 400.0: "scheme3"}
PAPER_ROW_FULL_RANGE = "scheme4"


def _conditions_dicts(conditions: Sequence[Condition]) -> list[dict]:
    return [{"torque_Nm": c.torque_Nm, "speed_rpm": c.speed_rpm, "weight": c.weight}
            for c in conditions]


@dataclass(frozen=True)
class Table3Row:
    """One GA optimum of the Table 3 analogue: coefficients (a in 1/mm, b in 1/axial
    unit), physical amounts (µm), the Eq. 34 objective on its own ``conditions`` (m/s²),
    the GA's cost, the paper's printed row it corresponds to (or None) and, where the GA
    budget differs between rows, ``budget`` = (population, generations)."""

    name: str
    label: str
    conditions: tuple[Condition, ...]
    a: float
    b: float
    tip_relief_um: float
    crown_um: float
    objective_m_s2: float
    evaluations: int
    elapsed_s: float
    paper: Scheme | None = None
    budget: tuple[int, int] | None = None
    #: the GA's own best on its grid: (tip relief µm, crown µm, objective m/s²)
    ga_best: tuple[float, float, float] | None = None
    #: the verified optimum's ObjectiveValue and the Verification (None: not verified)
    value: Any = None
    verification: Any = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """The JSON row (``table3[]`` of ``gear-twin schemes --json``)."""
        v = self.value
        out = {"name": self.name, "label": self.label,
               "conditions": _conditions_dicts(self.conditions),
               "a": self.a, "b": self.b, "tip_relief_um": self.tip_relief_um,
               "crown_um": self.crown_um, "objective_m_s2": self.objective_m_s2,
               "evaluations": self.evaluations, "elapsed_s": self.elapsed_s}
        if self.budget is not None:
            out["population"], out["generations"] = self.budget
        p = self.paper
        out["paper"] = None if p is None else {"name": p.name, "a": p.a, "b": p.b}
        out.update({"objective_error_m_s2": None if v is None else v.error,
                    "objective_uncertainty_m_s2": None if v is None else v.uncertainty,
                    "objective": None if v is None else v.to_dict(),
                    "ga_best": None if self.ga_best is None else dict(zip(
                        ("tip_relief_um", "crown_um", "objective_m_s2"), self.ga_best)),
                    "verification": None if self.verification is None
                    else self.verification.to_dict()})
        return out


@dataclass(frozen=True)
class Table4Row:
    """One scheme of the Table 4 analogue: RMS acceleration along the line of action
    (Eq. 35, m/s²) per working condition, the Eq. 34 average, the dynamic factors (when
    computed) and the scheme's coefficients and physical amounts (µm; None if unknown)."""

    name: str
    label: str
    a: float
    b: float
    tip_relief_um: float | None
    crown_um: float | None
    loads_Nm: tuple[float, ...]
    speeds_rpm: tuple[float, ...]
    rms_m_s2: tuple[float, ...]
    average_m_s2: float
    dynamic_factor: tuple[float, ...] | None = None
    #: the average's ObjectiveValue (verified values and errors; None: not verified)
    value: Any = None
    lead_slope_um: float = 0.0

    def to_dict(self) -> dict:
        """The JSON row (``table4[]`` of ``gear-twin schemes --json``): with a
        verification the verified RMS / average, their errors and the GA grid's average."""
        v = self.value
        return {"name": self.name, "label": self.label, "a": self.a, "b": self.b,
                "tip_relief_um": self.tip_relief_um, "crown_um": self.crown_um,
                "loads_Nm": list(self.loads_Nm), "speeds_rpm": list(self.speeds_rpm),
                "rms_m_s2": list(self.rms_m_s2), "average_m_s2": self.average_m_s2,
                "dynamic_factor": None if self.dynamic_factor is None
                else list(self.dynamic_factor),
                "rms_error_m_s2": None if v is None else list(v.per_condition_error),
                "average_error_m_s2": None if v is None else v.error,
                "average_uncertainty_m_s2": None if v is None else v.uncertainty,
                "average_ga_grid_m_s2": None if v is None else v.ga_grid,
                "average_fe_m_s2": None if v is None else v.fe}


def _speeds(ctx) -> list[float]:
    return sorted({c.speed_rpm for c in ctx.conditions})


def single_load_conditions(ctx, torque: float) -> tuple[Condition, ...]:
    """One load at the context's speeds (equal weights)."""
    sp = _speeds(ctx)
    return tuple(Condition(float(torque), s, 1.0 / len(sp)) for s in sp)


def table3(ctx, evaluator, loads=SINGLE_LOADS, population=None, generations=None,
           seed=None, progress=True,
           single_load_budget: tuple[int, int] | None = None,
           verifier: Verifier | None = None) -> list[Table3Row]:
    """Our GA optima: one per single load in ``loads`` (rows ``ours_100`` …) and one over
    the full range (``ours_full``), each on its own conditions; with ``verifier`` each
    the best of its GA's candidates re-ranked beyond the GA's grid.

    ``population`` / ``generations`` (default ``cfg.optimizer``) for every run, or, with
    ``single_load_budget`` = (population, generations), that smaller budget for the
    single-load runs; the rows then record their budget.
    """
    paper = {s.name: s for s in ctx.cfg.schemes}
    full_budget = (population, generations)
    if single_load_budget is not None:
        ocfg = ctx.cfg.optimizer
        full_budget = (population if population is not None else ocfg.population,
                       generations if generations is not None else ocfg.generations)
    runs = [(f"ours_{int(T)}", f"Our optimum at {T:g} N m", single_load_conditions(ctx, T),
             PAPER_ROW_OF_LOAD.get(float(T)), single_load_budget or full_budget)
            for T in loads]
    runs.append(("ours_full", "Our optimum over the full working range", ctx.conditions,
                 PAPER_ROW_FULL_RANGE, full_budget))
    rows = []
    for name, label, conds, pname, (pop, gens) in runs:
        if progress:
            budget = "" if single_load_budget is None else f" ({pop} x {gens})"
            sys.stderr.write(f"schemes: GA for {label}{budget}\n")
        res = optimize(ctx, evaluator=evaluator, population=pop, generations=gens,
                       seed=seed, conditions=conds, progress=progress)
        g = res.best
        ver = None if verifier is None else res.verified(verifier.with_conditions(conds)
                                                         ).verification
        b = g if ver is None else ver.best.evaluation
        if progress and ver is not None:
            sys.stderr.write(f"schemes: verified {len(ver.candidates)} candidates of "
                             f"{label}: {_verified_line(ver)}\n")
        rows.append(Table3Row(
            name=name, label=label, conditions=tuple(conds), a=b.a, b=b.b,
            tip_relief_um=to_um(b.physical.tip_relief), crown_um=to_um(b.physical.crown),
            objective_m_s2=b.objective if ver is None else ver.best.value.value,
            evaluations=res.evaluations,
            elapsed_s=res.elapsed_s, paper=paper.get(pname),
            budget=None if single_load_budget is None else (res.population,
                                                            res.generations),
            ga_best=(to_um(g.physical.tip_relief), to_um(g.physical.crown), g.objective),
            value=None if ver is None else ver.best.value, verification=ver))
    return rows


def _verified_line(ver) -> str:
    v, g = ver.best, ver.ga_best
    return (f"{v.value.value:.4g} +- {v.value.error:.2g} m/s^2 (GA grid {v.value.ga_grid:.4g};"
            f" the GA's best: {g.value.value:.4g} verified, GA rank {v.ga_rank} chosen)")


def table4(ctx, schemes: dict[str, tuple[str, Any]], evaluator=None,
           loads=None, verifier: Verifier | None = None) -> list[Table4Row]:
    """RMS acceleration per load and average for each scheme.

    ``schemes``: name → (label, candidate) with candidate a Modification,
    PhysicalModification or (a, b). ``loads`` default: the context's conditions. The
    average is Eq. 34 with the context's weights; the dynamic factors are computed on the
    serial path (``evaluator`` None) only, on the GA's grid. With ``verifier`` the RMS
    and the average are the verified values
    (:func:`~gear_twin.core.optimize.verification.objective_with_error`) with their errors.
    """
    conds = ctx.conditions if loads is None else tuple(
        Condition(float(T), s, 1.0 / (len(loads) * len(_speeds(ctx))))
        for T in loads for s in _speeds(ctx))
    c2 = ctx if loads is None else ctx.with_conditions(conds)
    names = list(schemes)
    cands = [schemes[n][1] for n in names]
    evs = [evaluate(c, c2, with_dynamic_factor=True) for c in cands] if evaluator is None \
        else evaluator.map(cands, conditions=conds)
    ver = None if verifier is None else (verifier if loads is None
                                         else verifier.with_conditions(conds))
    rows = []
    for n, cand, ev in zip(names, cands, evs):
        val = None if ver is None else objective_with_error(cand, ver, ga_evaluation=ev)
        phys = ev.physical
        if phys is None:
            try:
                phys = ctx.provider.to_physical(c2.modification((ev.a, ev.b)))
            except Exception:
                phys = None
        rows.append(Table4Row(
            name=n, label=schemes[n][0], a=ev.a, b=ev.b,
            tip_relief_um=None if phys is None else to_um(phys.tip_relief),
            crown_um=None if phys is None else to_um(phys.crown),
            loads_Nm=tuple(c.torque_Nm for c in conds),
            speeds_rpm=tuple(c.speed_rpm for c in conds),
            rms_m_s2=tuple(ev.per_condition_rms if val is None else val.per_condition),
            average_m_s2=ev.objective if val is None else val.value,
            dynamic_factor=tuple(ev.dynamic_factor) if ev.dynamic_factor else None,
            value=val, lead_slope_um=to_um(ev.lead_slope)))
    return rows


def paper_schemes(cfg) -> dict[str, tuple[str, Any]]:
    """The paper's printed Table 3 rows (``paper_scheme1`` …) and the unmodified pair."""
    out = {f"paper_{s.name}": (f"Paper {s.label}", Modification(s.a, s.b)) for s in cfg.schemes}
    out["unmodified"] = ("Unmodified", Modification(0.0, 0.0))
    return out


def table4_schemes(cfg, table3_rows: Sequence[Table3Row]) -> dict[str, tuple[str, Any]]:
    """The schemes of the Table 4 analogue: our GA optima, the paper's printed rows and
    the unmodified pair (name → (label, candidate))."""
    out: dict[str, tuple[str, Any]] = {r.name: (r.label, (r.a, r.b)) for r in table3_rows}
    out.update(paper_schemes(cfg))
    return out


def check_claim(rows: Sequence[Table4Row],
                ours=("ours_100", "ours_300", "ours_400", "ours_full"),
                near_Nm: float = 100.0, tol_um=None, robust=None) -> dict:
    """The paper's claim on the Table 4 rows of our four schemes.

    Returns ``full_range_lowest_average`` (bool), ``averages``, ``winner_per_load``
    (load → name of the lowest RMS among the four), ``wins`` (name → loads won) and
    ``single_load_wins_only_near_own_load`` (each single-load optimum wins only at loads
    within ``near_Nm`` of its own load), and ``holds`` (both). With verified rows (their
    ``value``) and the tie tolerances ``tol_um``, the verdict of
    :func:`~gear_twin.core.optimize.verdict.claim_verdict` on the averages (``robust``:
    name → RobustResult for the tie-break and the robust band) is merged in
    (``verdict`` holds / fails / not resolved, ``margin_m_s2``, ``uncertainty_m_s2``,
    ``summary``, …) and ``holds`` is True / False / None (not resolved).
    """
    by = {r.name: r for r in rows if r.name in ours}
    missing = [n for n in ours if n not in by]
    if missing:
        return {"holds": None, "missing": missing}
    avg = {n: by[n].average_m_s2 for n in ours}
    full = ours[-1]
    lowest = min(avg, key=avg.get)
    loads = by[full].loads_Nm
    winner = {}
    wins: dict[str, list] = {n: [] for n in ours}
    for i, T in enumerate(loads):
        w = min(ours, key=lambda n: by[n].rms_m_s2[i])
        winner[str(T)] = w
        wins[w].append(T)
    near = True
    for n in ours[:-1]:
        own = float(n.split("_")[1])
        if any(abs(T - own) > near_Nm for T in wins[n]):
            near = False
    out = {"full_range_lowest_average": lowest == full, "lowest_average": lowest,
           "averages": avg, "winner_per_load": winner, "wins": wins,
           "single_load_wins_only_near_own_load": near,
           "holds": bool(lowest == full and near)}
    if tol_um is not None and all(by[n].value is not None for n in ours):
        rob = robust or {}
        des = {n: Design(n, (by[n].tip_relief_um, by[n].crown_um, by[n].lead_slope_um),
                         by[n].value, rob.get(n)) for n in ours}
        v = claim_verdict(des[full], [des[n] for n in ours[:-1]], tol_um)
        out.update(v.to_dict())
        out["holds"] = {"holds": True, "fails": False}.get(v.verdict)
        out["tie_tolerance_um"] = dict(tol_um)
        out["robust"] = {n: r.to_dict() | {"per_point_m_s2": None, "points": None}
                         for n, r in rob.items()}
    return out


def paper_table4(cfg) -> dict:
    """The paper's printed Table 4 (for comparison only), from ``cfg.paper_reference``."""
    return dict(cfg.paper_reference.get("table4_rms_m_s2", {}))


@dataclass(frozen=True)
class SchemesResult:
    """Table 3 and Table 4 analogues, the claim check (None without GA rows) and the
    paper's printed tables."""

    table3: tuple[Table3Row, ...]
    table4: tuple[Table4Row, ...]
    claim: dict | None
    paper_table3: tuple[Scheme, ...]
    paper_table4: dict
    axial_length_unit: str
    stiffness_provider: str
    verification: dict | None = None

    @classmethod
    def of(cls, ctx, table3_rows: Sequence[Table3Row],
           table4_rows: Sequence[Table4Row],
           verifier: Verifier | None = None) -> SchemesResult:
        """The result of these rows; our Table 4 rows take the GA's physical amounts
        (exact: no round trip through (a, b)). With ``verifier`` (on the context's
        conditions) the claim gets its verdict, our four optima their robust results on
        the fine grid."""
        ga = {r.name: r for r in table3_rows}
        t4 = tuple(replace(r, tip_relief_um=ga[r.name].tip_relief_um,
                           crown_um=ga[r.name].crown_um) if r.name in ga else r
                   for r in table4_rows)
        claim = None
        if table3_rows:
            robust = None if verifier is None else {
                n: robust_on_fine(r.verification.best.evaluation if r.verification
                                  else (r.a, r.b), verifier) for n, r in ga.items()}
            claim = check_claim(t4, tol_um=None if verifier is None
                                else verifier.tolerances_um, robust=robust)
        return cls(table3=tuple(table3_rows), table4=t4, claim=claim,
                   paper_table3=tuple(ctx.cfg.schemes), paper_table4=paper_table4(ctx.cfg),
                   axial_length_unit=ctx.cfg.modification.axial_length_unit,
                   stiffness_provider=getattr(ctx.provider, "name", "?"),
                   verification=None if verifier is None else verifier.to_dict())

    def to_dict(self) -> dict:
        """The JSON form (``gear-twin schemes --json`` without ``config``)."""
        return {"table3": [r.to_dict() for r in self.table3],
                "table4": [r.to_dict() for r in self.table4], "claim": self.claim,
                "paper_table3": [{"name": s.name, "label": s.label, "a": s.a, "b": s.b}
                                 for s in self.paper_table3],
                "paper_table4": self.paper_table4,
                "axial_length_unit": self.axial_length_unit,
                "stiffness_provider": self.stiffness_provider,
                "verification": self.verification}


def run(ctx, evaluator, population=None, generations=None, seed=None, progress=True,
        skip_ga: bool = False, verifier: Verifier | None = None,
        single_load_budget: tuple[int, int] | None = None) -> SchemesResult:
    """Table 3 (unless ``skip_ga``) and Table 4 analogues (serial, with dynamic
    factors), verified (``verifier``, default
    :meth:`Verifier.of` the context), the claim's verdict, the paper's printed values."""
    ver = verifier if verifier is not None else Verifier.of(ctx)
    t3 = [] if skip_ga else table3(ctx, evaluator, population=population,
                                   generations=generations, seed=seed, progress=progress,
                                   single_load_budget=single_load_budget, verifier=ver)
    t4 = table4(ctx, table4_schemes(ctx.cfg, t3), verifier=ver)
    return SchemesResult.of(ctx, t3, t4, verifier=ver)
