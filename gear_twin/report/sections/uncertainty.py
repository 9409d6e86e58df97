"""Section 14, the uncertainty of the answer (:mod:`gear_twin.core.optimize.uncertainty`):
our GA optima (Table 3 analogue) re-evaluated with each parameter the paper does not
publish at a plausible value (``cfg.uncertainty``): the recommendation with its band, a
tornado chart of the recommended design's objective (Eq. 34) per parameter and "the claim
holds under k of n variants". Quick mode varies only the dynamics parameters (no
compliance rebuilt). The figure function also serves ``gear-twin uncertainty --plot``."""
from __future__ import annotations

import html
from typing import Any
from collections.abc import Mapping

from gear_twin.core.optimize import designs_from_rows, uncertainty
from gear_twin.report.figures import pyplot, save_figure
from gear_twin.report.html import figure_html, html_table

TITLE = "Uncertainty of the recommendation (unpublished parameters)"


def tornado_figure(d: Mapping[str, Any]):
    """The tornado chart of an :class:`UncertaintyResult` JSON (``to_dict()``)."""
    plt = pyplot()
    rows = list(d["tornado"])[::-1]
    nom = d["nominal"]["recommended_m_s2"]
    fig, ax = plt.subplots(figsize=(9.0, 0.55 * len(rows) + 1.8))
    for i, r in enumerate(rows):
        lo, hi = min(r["low_m_s2"], nom), max(r["high_m_s2"], nom)
        ax.barh(i, hi - lo, left=lo, color="C0" if r["claim_holds"] else "C3", alpha=0.8)
        for v, x in ((r.get("low_value"), r["low_m_s2"]), (r.get("high_value"), r["high_m_s2"])):
            ax.text(x, i, f" {v:g} " if isinstance(v, float) else f" {v} ", va="center",
                    ha="left" if x >= nom else "right", fontsize=7)
    ax.axvline(nom, color="black", lw=1.0, label=f"nominal {nom:.3g} m/s²")
    ax.margins(x=0.08)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{r['label']} (nominal {r['nominal']})" for r in rows], fontsize=8)
    ax.set_xlabel("objective of the recommended design, Eq. 34 (m/s²)")
    lo, hi = d["band_m_s2"]
    ax.set_title(f"Band {lo:.3g}–{hi:.3g} m/s²; claim holds under {d['claim_holds']} of "
                 f"{d['n_variants']} variants (red: fails under one of the values)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def write_tornado(d: Mapping[str, Any], path) -> str:
    """Save :func:`tornado_figure` as a PNG at ``path``; returns the path."""
    return str(save_figure(tornado_figure(d), path))


def add_section(b) -> None:
    """Run the study on the builder's context with its GA rows and draw the tornado."""
    rows = [r for r in b.ga_rows.values()]
    if "ours_full" not in b.ga_rows or len(rows) < 2:
        b.skip("uncertainty", TITLE, "needs our GA optima (Table 3 analogue)")
        return
    params = [p for p, (_l, kind) in uncertainty.PARAMETERS.items() if kind == "dynamics"] \
        if b.quick else None
    res = uncertainty.study(b.ctx, designs_from_rows(rows), parameters=params, progress=False).to_dict()
    b.numbers["uncertainty"] = res
    f = b.save(tornado_figure(res), "uncertainty_tornado")
    table = [[html.escape(v["label"]), v["recommended_m_s2"], html.escape(v["lowest"]),
              "yes" if v["claim_holds"] else "no", v["margin"]]
             for v in [res["nominal"]] + res["variants"]]
    body = (f"<p><b>{html.escape(res['statement'])}</b></p>"
            "<p>Each variant changes one parameter the paper does not publish and "
            "re-evaluates the fixed designs found with the nominal values (no new GA); the "
            "claim is that the full-range optimum has the lowest Eq. 34 average among our "
            "optima. Margin: (best other − recommended) / recommended.</p>"
            + figure_html(f, "Tornado: the recommended design's objective per parameter")
            + html_table(["variant", "recommended (m/s²)", "lowest average", "claim holds",
                          "margin"], table, 4, "wide"))
    b.add("uncertainty", TITLE, body)
