"""The answer first: which modification to grind, how sure we are, what the claim came to.

:func:`build_answer` reads what the report computed (``ReportBuilder.numbers``: the
verified Table 3 rows, the claim's verdict with the robust results, the uncertainty
study) and gives an :class:`Answer` — the same lines for the top of the report
(:meth:`Answer.html`) and for the demo's terminal summary (:meth:`Answer.text`):

1. the recommended modification in µm (tip relief, root relief, crown, lead slope) with
   the ISO 1328-1 tolerance of the configured grade on each (f_Hα on the reliefs, f_fβ on
   the crown, f_Hβ on the lead slope);
2. its Eq. 34 objective with its uncertainty (the discretisation error of the verification
   grid, and the slice-vs-FE difference when the FE check ran);
3. the verdict on the paper's claim (holds / fails / not resolved, with the margin against
   the combined uncertainty: :func:`gear_twin.core.optimize.verdict.claim_verdict`);
4. the robust mean and p90 of the recommended design (``cfg.tolerance``);
5. the LTE the core LTCA predicts for the rig's LTE experiment (``lte_experiment``);
6. the three things that most limit confidence: the widest bands among the uncertainty
   study's parameters (the recommended design's objective, low → high) and the claim's
   own uncertainty parts (discretisation, slice vs FE, robust band; ± each, so width 2u).

Which design is recommended: the full-range optimum when the claim holds; the single-load
optimum that beats it when it fails; the tie-break's choice (robust mean, then p90, then
the smaller modification) when it is not resolved.
"""
from __future__ import annotations

import html
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Mapping

from gear_twin.core.flank import Modification
from gear_twin.errors import GearTwinError

#: our designs' internal names as a reader says them
DESIGN_WORDS = {"ours_full": "the full-range optimum", "ours_100": "the 100 N m optimum",
                "ours_300": "the 300 N m optimum", "ours_400": "the 400 N m optimum"}

#: what the labels of the claim's uncertainty parts mean to a reader
PART_LABELS = {"discretisation": "contact-grid discretisation (GA vs verification grid)",
               "slice_vs_fe": "tooth compliance model (slice vs FE)",
               "robust_band": "manufacturing tolerances and misalignment (robust band)"}


@dataclass(frozen=True)
class Answer:
    """The summary lines (plain text) and the numbers behind them."""

    lines: tuple[str, ...]
    data: Mapping[str, Any] = field(default_factory=dict)

    def text(self) -> str:
        """The lines as the demo prints them."""
        return "\n".join(self.lines)

    def html(self) -> str:
        """The block at the top of the report page."""
        items = "".join(f"<li>{html.escape(ln)}</li>" for ln in self.lines[1:])
        return (f'<section class="answer" id="answer"><h2>{html.escape(self.lines[0])}</h2>'
                f"<ul>{items}</ul></section>")


def readable(text: str) -> str:
    """``text`` with our designs' internal names in words (no internal names on the page)."""
    text = text.replace(" (ours_full)", "")
    for name, words in DESIGN_WORDS.items():
        text = text.replace(name, words)
    return text


def recommended_name(claim: Mapping[str, Any]) -> str:
    """The design the claim's verdict recommends (module doc)."""
    verdict = claim.get("verdict")
    if verdict == "holds":
        return "ours_full"
    if verdict == "fails":
        return str(claim["against"])
    for c in claim.get("comparisons") or ():
        if c.get("second") == claim.get("against"):
            return str(c.get("preferred"))
    return "ours_full"


def _limits(numbers: Mapping[str, Any], claim: Mapping[str, Any]) -> list[tuple[str, float]]:
    out = []
    unc = numbers.get("uncertainty") or {}
    for r in unc.get("tornado") or ():
        out.append((f"{r['label']} (nominal {r['nominal']})",
                    abs(float(r["high_m_s2"]) - float(r["low_m_s2"]))))
    for c in claim.get("comparisons") or ():
        if c.get("second") == claim.get("against"):
            for k, v in (c.get("uncertainty_parts_m_s2") or {}).items():
                if v:
                    out.append((PART_LABELS.get(k, k), 2.0 * float(v)))
    return sorted(out, key=lambda kv: -kv[1])[:3]


def build_answer(numbers: Mapping[str, Any], pair, lte_experiment) -> Answer:
    """The answer of a report's ``numbers`` on ``pair`` (module doc); ``lte_experiment``
    is ``cfg.lte_experiment``. Without a GA (no Table 3 rows or no claim) the answer says
    so instead of recommending anything."""
    cfg = pair.cfg
    rows = {r["name"]: r for r in numbers.get("table3") or ()}
    claim = numbers.get("claim") or {}
    title = "The answer"
    if not rows or not claim.get("verdict"):
        return Answer((title, "No recommendation: the GA did not run (the Table 3 analogue "
                       "is missing), so there is no verified optimum to grind."), {})
    name = recommended_name(claim)
    row = rows.get(name) or rows.get("ours_full")
    name = row["name"]
    best = ((row.get("verification") or {}).get("best") or {})
    lead_um = float(best.get("lead_slope_um") or 0.0)
    phys = pair.to_physical(Modification(float(row["a"]), float(row["b"]))).as_um()
    tol = claim.get("tie_tolerance_um") or {}
    obj = row.get("objective") or {"value_m_s2": row["objective_m_s2"],
                                   "uncertainty_m_s2": row.get("objective_error_m_s2")}
    value, unc = float(obj["value_m_s2"]), obj.get("uncertainty_m_s2")
    fe = obj.get("fe_m_s2")
    robust = (claim.get("robust") or {}).get(name) or {}
    lines = [title,
             f"Grind: {row.get('label', name)} — tip relief {phys['tip_relief_um']:.1f} ± "
             f"{tol.get('tip_relief', 0):.1f} um, root relief {phys['root_relief_um']:.1f} ± "
             f"{tol.get('tip_relief', 0):.1f} um, crown {phys['crown_um']:.1f} ± "
             f"{tol.get('crown', 0):.1f} um, lead slope {lead_um:.1f} ± "
             f"{tol.get('lead_slope', 0):.1f} um ({tol.get('source', 'ISO 1328-1')}; "
             f"pinion flanks, gear unmodified; sheet: section 'Flank modification sheet').",
             f"Objective (Eq. 34, mean RMS acceleration over the working range): {value:.1f}"
             + (f" ± {float(unc):.1f}" if unc is not None else "") + " m/s^2"
             + (f" (FE compliance: {float(fe):.1f} m/s^2)" if fe is not None else "") + ".",
             readable(claim.get("summary") or f"The paper's claim: {claim['verdict']}.")]
    if robust.get("robust_mean_m_s2") is not None:
        lines.append(f"Under the tolerances and misalignment of the config (robust): mean "
                     f"{robust['robust_mean_m_s2']:.1f} m/s^2, p90 "
                     f"{robust['robust_p90_m_s2']:.1f} m/s^2.")
    exp = lte_experiment
    try:
        scheme = cfg.scheme(exp.scheme)
        lt = pair.ltca(Modification(float(scheme.a), float(scheme.b)), [exp.torque])[0]
        ptp = float(lt.summary()["lte_ptp_arcsec"])
        ref = (cfg.paper_reference or {}).get("lte_experiment_ptp_arcsec") or {}
        lines.append(f"Rig LTE experiment ({exp.scheme}, {exp.torque:g} N m, "
                     f"{exp.speed_rpm:g} rpm): predicted LTE peak-to-peak {ptp:.2f} arcsec"
                     + (f" (paper: simulated {ref['simulated']}, measured {ref['measured']})"
                        if {"simulated", "measured"} <= set(ref) else "") + ".")
    except (KeyError, ValueError, GearTwinError):
        ptp = None
    lim = _limits(numbers, claim)
    if lim:
        lines.append("What limits confidence most (width of the objective's band, m/s^2): "
                     + "; ".join(f"{label} {w:.1f}" for label, w in lim) + ".")
    data = {"recommended": name, "amounts_um": {**phys, "lead_slope_um": lead_um},
            "tolerance_um": dict(tol), "objective_m_s2": value, "uncertainty_m_s2": unc,
            "fe_m_s2": fe, "claim": claim.get("verdict"), "robust": dict(robust),
            "lte_experiment_ptp_arcsec": ptp,
            "limits": [{"what": k, "width_m_s2": w} for k, w in lim]}
    return Answer(tuple(lines), data)
