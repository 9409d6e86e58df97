"""The paper's Table 3 and Table 4, computed by our model.

* **Table 3 analogue** (:func:`table3`): our GA optimum (physical bounds of the config,
  Eq. 34) for the single loads 100, 300 and 400 N·m and for the full working range,
  as (a, b) and physical amounts, next to the paper's printed coefficients.
* **Table 4 analogue** (:func:`table4`): the RMS acceleration along the line of action
  (Eq. 35) at 100, 150, …, 400 N·m and the average (Eq. 34) for our four schemes, the
  unmodified pair and the paper's printed Table 3 coefficients evaluated by our model
  (b read in ``cfg.modification.axial_length_unit``, see :mod:`gear_twin.core.flank.modification`).
* :func:`check_claim`: the paper's main claim — the full-range optimum has the lowest
  average of the four schemes, while single-load optima win only near their own load.

Note: our full-range optimum minimises exactly the Table 4 average (Eq. 34 over the
same 7 loads), so it has the lowest average among *our* schemes unless the GA misses the
optimum; the informative parts are the margins and where each scheme wins.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
>>> ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
>>> rows = table4(ctx, {"unmodified": ("Unmodified", (0.0, 0.0))})
>>> rows[0]["name"], len(rows[0]["rms_m_s2"])
('unmodified', 7)
"""
from __future__ import annotations

import sys
from typing import Any

from gear_twin.core.flank.modification import Modification
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import Condition, evaluate
from gear_twin.units import to_um

#: Table 3 single-load optima of the paper (N·m)
SINGLE_LOADS = (100.0, 300.0, 400.0)


def _speeds(ctx) -> list[float]:
    return sorted({c.speed_rpm for c in ctx.conditions})


def single_load_conditions(ctx, torque: float) -> tuple[Condition, ...]:
    """One load at the context's speeds (equal weights)."""
    sp = _speeds(ctx)
    return tuple(Condition(float(torque), s, 1.0 / len(sp)) for s in sp)


def table3(ctx, evaluator, loads=SINGLE_LOADS, population=None, generations=None,
           seed=None, progress=True) -> list[dict]:
    """Our GA optima: one per single load in ``loads`` and one over the full range.

    Rows: ``name`` (``ours_100`` …, ``ours_full``), ``label``, ``conditions``, ``a``,
    ``b``, ``tip_relief_um``, ``crown_um``, ``objective_m_s2`` (on its own conditions),
    ``evaluations``, ``elapsed_s``, ``paper`` (the printed row: a, b).
    """

    paper = {s.name: s for s in ctx.cfg.schemes}
    paper_names = {100.0: "scheme1", 300.0: "scheme2", 400.0: "scheme3"}
    runs = [(f"ours_{int(T)}", f"Our optimum at {T:g} N m", single_load_conditions(ctx, T),
             paper_names.get(float(T))) for T in loads]
    runs.append(("ours_full", "Our optimum over the full working range", ctx.conditions,
                 "scheme4"))
    rows = []
    for name, label, conds, pname in runs:
        if progress:
            sys.stderr.write(f"schemes: GA for {label}\n")
        res = optimize(ctx, evaluator=evaluator, population=population,
                       generations=generations, seed=seed, conditions=conds,
                       progress=progress)
        b = res.best
        p = paper.get(pname)
        rows.append({
            "name": name, "label": label,
            "conditions": [{"torque_Nm": c.torque_Nm, "speed_rpm": c.speed_rpm,
                            "weight": c.weight} for c in conds],
            "a": b.a, "b": b.b,
            "tip_relief_um": to_um(b.physical.tip_relief),
            "crown_um": to_um(b.physical.crown),
            "objective_m_s2": b.objective, "evaluations": res.evaluations,
            "elapsed_s": res.elapsed_s,
            "paper": None if p is None else {"name": p.name, "a": p.a, "b": p.b},
        })
    return rows


def table4(ctx, schemes: dict[str, tuple[str, Any]], evaluator=None,
           loads=None) -> list[dict]:
    """RMS acceleration per load and average for each scheme.

    ``schemes``: name → (label, candidate) with candidate a Modification,
    PhysicalModification or (a, b). ``loads`` default: the context's conditions.
    Rows: ``name``, ``label``, ``a``, ``b``, ``tip_relief_um``, ``crown_um``,
    ``loads_Nm``, ``rms_m_s2`` (per condition), ``average_m_s2`` (Eq. 34, the context's
    weights), ``dynamic_factor``.
    """

    conds = ctx.conditions if loads is None else tuple(
        Condition(float(T), s, 1.0 / (len(loads) * len(_speeds(ctx))))
        for T in loads for s in _speeds(ctx))
    c2 = ctx if loads is None else ctx.with_conditions(conds)
    names = list(schemes)
    cands = [schemes[n][1] for n in names]
    evs = [evaluate(c, c2, with_dynamic_factor=True) for c in cands] if evaluator is None \
        else evaluator.map(cands, conditions=conds)
    rows = []
    for n, ev in zip(names, evs):
        phys = ev.physical
        if phys is None:
            try:
                phys = ctx.provider.to_physical(c2.modification((ev.a, ev.b)))
            except Exception:  # noqa: BLE001 - physical amounts are informative only
                phys = None
        rows.append({
            "name": n, "label": schemes[n][0], "a": ev.a, "b": ev.b,
            "tip_relief_um": None if phys is None else to_um(phys.tip_relief),
            "crown_um": None if phys is None else to_um(phys.crown),
            "loads_Nm": [c.torque_Nm for c in conds],
            "speeds_rpm": [c.speed_rpm for c in conds],
            "rms_m_s2": list(ev.per_condition_rms), "average_m_s2": ev.objective,
            "dynamic_factor": list(ev.dynamic_factor) if ev.dynamic_factor else None,
        })
    return rows


def paper_schemes(cfg) -> dict[str, tuple[str, Any]]:
    """The paper's printed Table 3 rows (``paper_scheme1`` …) and the unmodified pair."""
    out = {f"paper_{s.name}": (f"Paper {s.label}", Modification(s.a, s.b)) for s in cfg.schemes}
    out["unmodified"] = ("Unmodified", Modification(0.0, 0.0))
    return out


def check_claim(rows: list[dict], ours=("ours_100", "ours_300", "ours_400", "ours_full"),
                near_Nm: float = 100.0) -> dict:
    """The paper's claim on the Table 4 rows of our four schemes.

    Returns ``full_range_lowest_average`` (bool), ``averages``, ``winner_per_load``
    (load → name of the lowest RMS among the four), ``wins`` (name → loads won) and
    ``single_load_wins_only_near_own_load`` (each single-load optimum wins only at loads
    within ``near_Nm`` of its own load), and ``holds`` (both).
    """
    by = {r["name"]: r for r in rows if r["name"] in ours}
    missing = [n for n in ours if n not in by]
    if missing:
        return {"holds": None, "missing": missing}
    avg = {n: by[n]["average_m_s2"] for n in ours}
    full = ours[-1]
    lowest = min(avg, key=avg.get)
    loads = by[full]["loads_Nm"]
    winner = {}
    wins = {n: [] for n in ours}
    for i, T in enumerate(loads):
        w = min(ours, key=lambda n: by[n]["rms_m_s2"][i])
        winner[str(T)] = w
        wins[w].append(T)
    near = True
    for n in ours[:-1]:
        own = float(n.split("_")[1])
        if any(abs(T - own) > near_Nm for T in wins[n]):
            near = False
    return {"full_range_lowest_average": lowest == full, "lowest_average": lowest,
            "averages": avg, "winner_per_load": winner, "wins": wins,
            "single_load_wins_only_near_own_load": near,
            "holds": bool(lowest == full and near)}


def paper_table4(cfg) -> dict:
    """The paper's printed Table 4 (for comparison only), from ``cfg.paper_reference``."""
    return dict(cfg.paper_reference.get("table4_rms_m_s2", {}))


def run(ctx, evaluator, population=None, generations=None, seed=None, progress=True,
        skip_ga: bool = False) -> dict:
    """Table 3 (unless ``skip_ga``) and Table 4 analogues, the claim check, the paper's
    printed values."""
    t3 = [] if skip_ga else table3(ctx, evaluator, population=population,
                                   generations=generations, seed=seed, progress=progress)
    schemes: dict = {}
    for r in t3:
        schemes[r["name"]] = (r["label"], (r["a"], r["b"]))
    schemes.update(paper_schemes(ctx.cfg))
    t4 = table4(ctx, schemes, evaluator=None)
    # the GA's physical amounts are exact for our rows (no round trip through (a, b))
    for r in t4:
        for g in t3:
            if g["name"] == r["name"]:
                r["tip_relief_um"], r["crown_um"] = g["tip_relief_um"], g["crown_um"]
    return {"table3": t3, "table4": t4, "claim": check_claim(t4) if t3 else None,
            "paper_table3": [{"name": s.name, "label": s.label, "a": s.a, "b": s.b}
                             for s in ctx.cfg.schemes],
            "paper_table4": paper_table4(ctx.cfg),
            "axial_length_unit": ctx.cfg.modification.axial_length_unit,
            "stiffness_provider": getattr(ctx.provider, "name", "?")}
