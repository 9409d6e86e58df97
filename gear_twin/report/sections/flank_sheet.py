"""Report section: the flank-modification sheet of the recommended design.

The recommended design (:func:`gear_twin.report.answer.recommended_name`: the full-range
GA optimum unless the claim's verdict prefers another; the paper's scheme 4 without a GA) in the terms of ISO 21771 / VDI 2607 (:mod:`gear_twin.core.flank.sheet`): the
amounts per pinion flank, the ISO 1328-1 tolerances of the configured grade, the K-chart
and the topography (:mod:`gear_twin.report.flank_sheet`), whose CSV lands in the report
folder (``flank_sheet/topography.csv``) for a CAM or measuring program.
"""
from __future__ import annotations

import html

from gear_twin.core.flank import Modification, flank_sheet
from gear_twin.report.answer import recommended_name
from gear_twin.report.flank_sheet import FIELDS, write_sheet
from gear_twin.report.html import figure_html, html_table
from gear_twin.units import from_um

TITLE = "Flank modification sheet of the recommended design"


def add_section(b, sid: str = "flank_sheet", number: str = "") -> None:
    """Add the section (``number``: the heading's number, e.g. ``"19. "``)."""
    title = f"{number}{TITLE}"
    claim = b.numbers.get("claim") or {}
    name = recommended_name(claim) if claim.get("verdict") else "ours_full"
    s = b.schemes.get(name) or b.schemes.get("ours_full") or b.schemes.get("paper_scheme4")
    if s is None:
        b.skip(sid, title, "no recommended design and no scheme 4 to show")
        return
    best = ((b.ga_rows.get(s.name) or {}).get("verification") or {}).get("best") or {}
    mod = Modification(float(s.a), float(s.b), from_um(float(best.get("lead_slope_um") or 0.0)))
    cfg, geo = b.cfg, b.geo
    sheet = flank_sheet(geo, mod, cfg.modification, cfg.tolerance.iso1328_grade)
    files = write_sheet(geo, mod, cfg.modification, sheet, b.out / "flank_sheet", s.label)
    b.figures["flank_kchart"] = files["kchart"]
    b.figures["flank_topography"] = files["topography_png"]
    b.numbers["flank_sheet"] = {**sheet.to_dict(), "design_name": s.name}
    rows = [[label, unit, *(getattr(f, key) for f in sheet.flanks)]
            for key, label, unit in FIELDS]
    t = sheet.tolerances_um
    body = (f"<p>{html.escape(s.label)}: the pinion flanks as a grinding or measuring "
            f"department takes them; the mating gear is unmodified. Tolerances ISO 1328-1 "
            f"grade {sheet.grade}: F_α {t['F_alpha']:.1f} µm, f_Hα {t['f_Halpha']:.1f} µm, "
            f"F_β {t['F_beta']:.1f} µm, f_Hβ {t['f_Hbeta']:.1f} µm. Topography and charts as "
            f"CSV: <code>flank_sheet/topography.csv</code> (readable back with "
            f"<code>gear-twin sheet --measured</code>).</p>"
            + html_table(["quantity", "unit", *(f.flank for f in sheet.flanks)], rows, 3)
            + "<ul>" + "".join(f"<li>{html.escape(c)}</li>" for c in sheet.conventions)
            + "</ul>"
            + figure_html("flank_sheet/kchart.png", "Profile and lead charts (K-chart layout)"
                          " with the tolerance band")
            + figure_html("flank_sheet/topography.png", "Flank topography"))
    b.add(sid, title, body)
