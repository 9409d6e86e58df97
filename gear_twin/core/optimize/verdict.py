"""Ties called ties: the verdict on two designs and on the paper's claim.

A :class:`Design` is a named modification (amounts in µm) with its objective value and
uncertainty (:class:`~gear_twin.core.optimize.verification.ObjectiveValue`) and, when
computed, its robust result (mean, p90 over ``cfg.tolerance``). :func:`compare` of two
designs A, B (margin = f_B − f_A of the verified values, > 0: A lower) combines

    u = sqrt(u_disc² + u_model² + u_robust²)
    u_disc   = sqrt(e_A² + e_B²)                 the two discretisation errors
    u_model  = |Δ_FE − Δ_slice|                  how far the margin moves slice → FE
    u_robust = |Δ_robust mean − Δ_nominal|       how far it moves under the tolerances

(each part only where both designs have it) and calls them **tied** (equivalent) when
|margin| ≤ u, or when every amount differs by no more than the tie tolerance (the ISO
1328-1 profile / helix tolerances f_Hα (tip relief), f_fβ (crown), f_Hβ (lead slope) of
``tolerance.iso1328_grade``, or ``verification.tie_tolerance_um``): a difference the
model cannot resolve or a workshop cannot grind. A tie is broken by the stated secondary
criterion: the lower robust mean, then the lower robust p90 (each only when the two differ
by more than u_disc), then the smaller modification (Euclidean norm of the amounts).

:func:`claim_verdict`: the paper's claim — the full-range optimum has a lower Eq. 34
average over the load range than each single-load optimum — **holds** (lower beyond the
uncertainty against every one), **fails** (one single-load optimum lower beyond it) or is
**not resolved** (a tie), with the tightest margin, its uncertainty and one ``summary``
sentence that the demo, the report and the README print.

Example
-------
>>> from gear_twin.core.optimize.verification import ObjectiveValue
>>> a = Design("A", (20.0, 10.0, 0.0), ObjectiveValue(30.0, 0.5, 30.4, 30.0))
>>> b = Design("B", (40.0, 30.0, 0.0), ObjectiveValue(32.0, 0.5, 31.0, 32.0))
>>> c = compare(a, b, {"tip_relief": 7.0, "crown": 9.0, "lead_slope": 8.0})
>>> c.outcome, c.preferred, round(c.uncertainty, 3)
('first', 'A', 0.707)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Mapping, Sequence

#: amount keys of a tie tolerance, in the order of :attr:`Design.amounts_um`
AMOUNTS = ("tip_relief", "crown", "lead_slope")
SECONDARY = "robust mean, then robust p90, then the smaller modification"


@dataclass(frozen=True)
class Design:
    """A named design: amounts (tip relief, crown, lead slope) µm, its ObjectiveValue
    and, when computed, its robust result on the verification grid."""

    name: str
    amounts_um: tuple[float, float, float]
    value: Any
    robust: Any = None


@dataclass(frozen=True)
class Comparison:
    """The verdict on two designs (module docstring); ``outcome`` first / second / tied,
    ``preferred`` the lower one or the tie-break's choice (``tie_break`` its criterion)."""

    first: str
    second: str
    margin: float
    uncertainty: float
    parts: Mapping[str, float | None]
    within_tolerance: bool
    outcome: str
    preferred: str
    tie_reason: str | None = None
    tie_break: str | None = None

    def to_dict(self) -> dict:
        return {"first": self.first, "second": self.second, "margin_m_s2": self.margin,
                "uncertainty_m_s2": self.uncertainty,
                "uncertainty_parts_m_s2": dict(self.parts),
                "within_tie_tolerance": self.within_tolerance, "outcome": self.outcome,
                "preferred": self.preferred, "tie_reason": self.tie_reason,
                "tie_break": self.tie_break}


def uncertainty_parts(a: Design, b: Design) -> dict[str, float | None]:
    """u_disc, u_model, u_robust (m/s²; None where a design lacks it)."""
    va, vb = a.value, b.value
    model = None
    if va.fe is not None and vb.fe is not None:
        model = abs((vb.fe - va.fe) - (vb.fine - va.fine))
    rob = None
    if a.robust is not None and b.robust is not None and va.robust is None \
            and vb.robust is None:
        rob = abs((b.robust.mean - a.robust.mean) - (vb.fine - va.fine))
    return {"discretisation": math.hypot(va.error, vb.error), "slice_vs_fe": model,
            "robust_band": rob}


def within_tolerance(a: Design, b: Design, tol_um: Mapping[str, float]) -> bool:
    """Every amount of ``a`` and ``b`` within the tie tolerance of the other's."""
    return all(abs(x - y) <= float(tol_um[k])
               for k, x, y in zip(AMOUNTS, a.amounts_um, b.amounts_um))


def _norm(d: Design) -> float:
    return math.sqrt(sum(x * x for x in d.amounts_um))


def tie_break(a: Design, b: Design, threshold: float) -> tuple[str, str]:
    """(preferred name, criterion) of two equivalent designs (module docstring)."""
    if a.robust is not None and b.robust is not None:
        for crit, key in (("robust mean", "mean"), ("robust p90", "p90")):
            x, y = getattr(a.robust, key), getattr(b.robust, key)
            if abs(x - y) > threshold:
                return (a.name if x < y else b.name), crit
    na, nb = _norm(a), _norm(b)
    crit = "smaller modification" if a.robust is not None and b.robust is not None else \
        "smaller modification (robust objective not computed)"
    return (a.name if na <= nb else b.name), crit


def compare(a: Design, b: Design, tol_um: Mapping[str, float]) -> Comparison:
    """The verdict on ``a`` against ``b`` (module docstring)."""
    parts = uncertainty_parts(a, b)
    u = math.sqrt(sum(v * v for v in parts.values() if v is not None))
    margin = float(b.value.value - a.value.value)
    close = within_tolerance(a, b, tol_um)
    if abs(margin) > u and not close:
        return Comparison(a.name, b.name, margin, u, parts, close,
                          "first" if margin > 0 else "second",
                          a.name if margin > 0 else b.name)
    why = []
    if close:
        why.append(f"amounts within the tie tolerance ({tol_um.get('source', 'given')}: "
                   + ", ".join(f"{k.replace('_', ' ')} {float(tol_um[k]):.3g} um"
                               for k in AMOUNTS) + ")")
    if abs(margin) <= u:
        why.append(f"|margin| {abs(margin):.3g} <= uncertainty {u:.3g} m/s^2")
    pref, crit = tie_break(a, b, parts["discretisation"])
    return Comparison(a.name, b.name, margin, u, parts, close, "tied", pref,
                      "; ".join(why), crit)


def choose(designs: Sequence[Design], tol_um: Mapping[str, float]
           ) -> tuple[Design, list[Comparison]]:
    """The preferred design of ``designs`` (best verified value first): the first, or
    an equivalent one the tie-break prefers; the comparisons made."""
    if not designs:
        raise ValueError("choose: no designs")
    by = {d.name: d for d in designs}
    cur, comps = designs[0], []
    for d in designs[1:]:
        c = compare(cur, d, tol_um)
        comps.append(c)
        if c.outcome == "tied":
            cur = by[c.preferred]
    return cur, comps


@dataclass(frozen=True)
class ClaimVerdict:
    """holds / fails / not resolved, the tightest comparison, all comparisons and the
    one sentence the demo, the report and the README say."""

    verdict: str
    margin: float
    uncertainty: float
    against: str
    comparisons: tuple[Comparison, ...]
    summary: str

    def to_dict(self) -> dict:
        return {"verdict": self.verdict, "margin_m_s2": self.margin,
                "uncertainty_m_s2": self.uncertainty, "against": self.against,
                "comparisons": [c.to_dict() for c in self.comparisons],
                "secondary_criterion": SECONDARY, "summary": self.summary}


def claim_verdict(full: Design, singles: Sequence[Design],
                  tol_um: Mapping[str, float]) -> ClaimVerdict:
    """The paper's claim on ``full`` (the full-range optimum) against the single-load
    optima ``singles``, all evaluated over the full working range."""
    comps = tuple(compare(full, s, tol_um) for s in singles)
    if not comps:
        raise ValueError("claim_verdict: no single-load optima")
    if all(c.outcome == "first" for c in comps):
        verdict = "holds"
        tight = min(comps, key=lambda c: c.margin)
    elif any(c.outcome == "second" for c in comps):
        verdict = "fails"
        tight = min((c for c in comps if c.outcome == "second"), key=lambda c: c.margin)
    else:
        verdict = "not resolved"
        tight = min((c for c in comps if c.outcome == "tied"), key=lambda c: c.margin)
    return ClaimVerdict(verdict, tight.margin, tight.uncertainty, tight.second, comps,
                        _sentence(verdict, full.name, tight))


def _sentence(verdict: str, full: str, c: Comparison) -> str:
    m, u, other = c.margin, c.uncertainty, c.second
    parts = ", ".join(f"{k.replace('_', ' ')} {v:.2g}" for k, v in c.parts.items()
                      if v is not None)
    unc = f"the combined uncertainty {u:.2g} m/s^2 ({parts})"
    if verdict == "holds":
        return (f"The paper's claim holds on our model: the full-range optimum ({full}) "
                f"has the lowest Eq. 34 average, {m:.3g} m/s^2 below the closest "
                f"single-load optimum ({other}), beyond {unc}.")
    if verdict == "fails":
        return (f"The paper's claim fails on our model: {other} has an Eq. 34 average "
                f"{-m:.3g} m/s^2 below the full-range optimum ({full}), beyond {unc}.")
    return (f"The paper's claim is not resolved by our model: the full-range optimum "
            f"({full}) and {other} are equivalent ({c.tie_reason}; margin {m:+.3g} m/s^2 "
            f"against {unc}); by the secondary criterion ({c.tie_break}) "
            f"{c.preferred} is preferred.")
