"""The Table 3 / Table 4 analogues of the report: its one door to
:mod:`gear_twin.core.optimize.schemes`.

Table 3 analogue: our GA optima (one per single load 100 / 300 / 400 N·m and one over the
full working range, Eq. 34 on each one's loads), run here through
:func:`gear_twin.core.optimize.schemes.run` or handed over by the caller (the demo's GA).
Table 4 analogue: the RMS acceleration along the line of action (Eq. 35) per working load
and its average (Eq. 34) for every scheme shown — the run's rows, or
:func:`gear_twin.core.optimize.schemes.table4` on the schemes shown when no GA ran.
The rows leave this module as plain dicts (the keys of ``schemes.table3`` / ``table4``).
"""
from __future__ import annotations

from typing import Any
from collections.abc import Mapping

from gear_twin.core.optimize import schemes, table4

#: population × generations of the token GA of quick mode
QUICK_GA = (6, 2)
#: columns of the paper's printed Table 4 (``paper_reference.table4_rms_m_s2``), in order
PAPER_TABLE4_COLUMNS = ("scheme1", "scheme2", "scheme3", "scheme4", "unmodified")


def paper_column_label(column: str) -> str:
    """Heading of a printed Table 4 column: ``scheme1`` -> ``Scheme 1``."""
    return column.replace("scheme", "Scheme ").replace("unmodified", "Unmodified")


def schemes_result(b, given: Mapping | None, run_ga: bool, evaluator,
                   progress: bool) -> tuple[Mapping | None, str]:
    """(the schemes result, a note on how its GA ran): ``given``, or a GA run on
    ``b.ctx`` (``QUICK_GA`` in quick mode, else ``cfg.optimizer``) if ``run_ga``."""
    cfg = b.cfg
    if given is None and run_ga:
        pop, gens = QUICK_GA if b.quick else (cfg.optimizer.population,
                                              cfg.optimizer.generations)
        # the single-load optima on half the budget, as the demo runs them: they only set
        # the context of the full-range optimum (the same optima as `gear-twin demo`)
        single = None if b.quick else (max(4, pop // 2), max(2, gens // 2))
        with b.evaluator(evaluator) as ev:
            res = schemes.run(b.ctx, ev, population=pop, generations=gens,
                              progress=progress, single_load_budget=single).to_dict()
        return res, (f"GA (pymoo) over the physical box, Eq. 34 on each scheme's loads; "
                     f"population × generations = {pop} × {gens} for the full range"
                     + (f", {single[0]} × {single[1]} for the single loads" if single else "")
                     + f", seed {cfg.optimizer.seed}.")
    if given is not None:
        t3 = table3_rows(given)
        return given, ("GA (pymoo) over the physical box, run by the caller (gear-twin demo)"
                       + (": " + "; ".join(f"{r['label']}: {r.get('population', '?')} × "
                                           f"{r.get('generations', '?')}, "
                                           f"{r.get('evaluations', 0)} evaluations"
                                           for r in t3) + "." if t3 else "."))
    return None, "not computed (run_ga=False)."


def table3_rows(res: Mapping | None) -> list[Mapping[str, Any]]:
    """Our GA optima (the Table 3 analogue rows) of a schemes result; [] without one."""
    return list((res or {}).get("table3") or [])


def table4_rows(b, res: Mapping | None) -> list[Mapping[str, Any]]:
    """The Table 4 analogue rows: the result's, or computed on ``b.schemes``."""
    if res and res.get("table4"):
        return list(res["table4"])
    return [r.to_dict() for r in
            table4(b.ctx, {n: (s.label, (s.a, s.b)) for n, s in b.schemes.items()})]


def claim(res: Mapping | None) -> Mapping[str, Any] | None:
    """The result's check of the paper's claim on our four GA schemes (None without)."""
    return (res or {}).get("claim")
