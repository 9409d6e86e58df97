"""Section 7, the Table 4 analogue: the RMS acceleration along the line of action (Eq. 35,
m/s²) per working load and its average (Eq. 34) for every scheme, by our model, next to
the paper's printed Table 4 (``paper_reference.table4_rms_m_s2``, for comparison only),
the ratio of our model on the printed coefficients to the printed averages, and the check
of the paper's claim on our four GA schemes. The rows come from
:mod:`gear_twin.report.paper_tables`."""
from __future__ import annotations

import html
from typing import Any
from collections.abc import Mapping, Sequence

from gear_twin.report.html import RawHtml, format_number, html_table
from gear_twin.report.paper_tables import PAPER_TABLE4_COLUMNS, paper_column_label
from gear_twin.report.sections.schemes import OURS


def add_section(b, rows4: Sequence[Mapping[str, Any]],
                claim: Mapping[str, Any] | None) -> None:
    """Our Table 4 (one column per scheme), the printed one and the claim check."""
    by = {r["name"]: r for r in rows4}
    ref = dict(b.cfg.paper_reference.get("table4_rms_m_s2", {}))
    loads = [float(x) for x in by[next(iter(by))]["loads_Nm"]]
    order = [n for n in OURS if n in by] + \
        [f"paper_{s.name}" for s in b.cfg.schemes if f"paper_{s.name}" in by] + \
        (["unmodified"] if "unmodified" in by else [])
    headers = ["load (N·m)"] + [b.schemes[n].label if n in b.schemes else n for n in order]
    rows = []
    for i, T in enumerate(loads):
        rows.append([f"{T:g}"] + [by[n]["rms_m_s2"][i] for n in order])
    rows.append([RawHtml("<b>average (Eq. 34)</b>")] + [by[n]["average_m_s2"] for n in order])
    if all(by[n].get("average_error_m_s2") is not None for n in order):
        rows.append(["± discretisation error"] + [by[n]["average_error_m_s2"] for n in order])
        rows.append(["average on the GA grid"] + [by[n]["average_ga_grid_m_s2"]
                                                  for n in order])
    body = ("<p>RMS of the acceleration along the line of action (Eq. 35, m/s²) at "
            f"{b.cfg.operating.speeds_rpm[0]:g} rpm, computed by our model (verified "
            f"values: the verification grid, with the discretisation error "
            f"|GA grid − fine grid| where given).</p>"
            + html_table(headers, rows, 4, "wide"))
    if ref:
        cols = [c for c in PAPER_TABLE4_COLUMNS if c in ref]
        prow = []
        for i, T in enumerate(ref.get("loads_Nm", [])):
            prow.append([f"{float(T):g}"] + [ref[c][i] for c in cols])
        avg = ref.get("average", {})
        prow.append([RawHtml("<b>average</b>")] + [avg.get(c) for c in cols])
        body += ("<h3>The paper's printed Table 4 (m/s², for comparison only)</h3>" +
                 html_table(["load (N·m)"] + [paper_column_label(c) for c in cols], prow, 4,
                            "wide"))
        # our model on the paper's coefficients vs the printed numbers
        rel = []
        for c in cols:
            n = "unmodified" if c == "unmodified" else f"paper_{c}"
            if n in by and c in avg:
                rel.append([b.schemes[n].label, by[n]["average_m_s2"], avg[c],
                            by[n]["average_m_s2"] / avg[c]])
        body += ("<p>Averages of our model on the printed coefficients against the "
                 "printed averages:</p>" +
                 html_table(["scheme", "ours (m/s²)", "paper (m/s²)", "ratio"], rel, 4))
    if claim and claim.get("summary"):
        body += (f"<p><b>Verdict: {html.escape(claim['verdict'])}.</b> "
                 f"{html.escape(claim['summary'])} Secondary criterion for equivalent "
                 f"designs: {html.escape(claim['secondary_criterion'])}.</p>")
    elif claim and claim.get("holds") is not None:
        body += (f"<p>The paper's claim on our four GA schemes — the full-range optimum has "
                 f"the lowest average: <b>{format_number(claim['full_range_lowest_average'])}"
                 f"</b>; the single-load optima win only near their own load: "
                 f"<b>{format_number(claim['single_load_wins_only_near_own_load'])}</b>. "
                 f"Winner per load: " +
                 ", ".join(f"{float(k):g} N·m → {html.escape(b.schemes[v].label)}"
                           for k, v in claim["winner_per_load"].items()) + ".</p>")
    b.numbers["table4"] = rows4
    b.numbers["claim"] = claim
    b.add("table4", "7. Table 4 analogue (RMS acceleration along the line of action)", body)
