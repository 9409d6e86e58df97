"""Section 10, measured vs simulated LTE (paper Section 3.1, Figs. 12–13): a measured bag
against a simulated one (the twin's recording) or, without one, against the pair's LTCA
of the LTE-experiment scheme at its torque (``lte_experiment``), aligned in the angle
domain by :mod:`gear_twin.analysis.compare`: ptp per mesh cycle, ptp of the synchronous
average and the mesh-order amplitudes, next to the paper's measured / simulated 6.9″ /
6.8″ (``paper_reference.lte_experiment_ptp_arcsec``)."""
from __future__ import annotations

import html
from pathlib import Path

from gear_twin.analysis import compare as cmp
from gear_twin.report.html import figure_html, format_percent, html_table

TITLE = "10. Measured vs simulated LTE (paper Section 3.1, Figs. 12–13)"
#: mesh orders shown in the table (mesh x1 … mesh x3)
MAX_ORDER = 3


def add_section(b, measured: str | Path | None, simulated: str | Path | None,
                note: str | None = None) -> None:
    """The comparison figure and table (skipped without a measured bag)."""
    if measured is None:
        b.skip("measured", TITLE, "no measured bag given (gear-twin report --measured BAG)")
        return

    exp = b.cfg.lte_experiment
    if simulated is not None:
        r = cmp.compare_bags(measured, simulated)
        labels = ("measured", "simulated (twin)")
        source = f"the twin recording <code>{html.escape(str(simulated))}</code>"
    else:
        s = b.schemes.get(f"paper_{exp.scheme}") or b.schemes["unmodified"]
        lt = b.pair.ltca(s, [exp.torque])[0]
        r = cmp.compare_with_curve(measured, lt.phases, lt.lte_arcsec)
        labels = ("measured", "LTCA (core)")
        source = (f"the core LTCA of {html.escape(s.label)} at {exp.torque:g} N·m (no "
                  f"simulated bag given)")
    f = cmp.plot_compare(r, b.out / "fig_measured_vs_simulated.png", labels=labels)
    b.figures["measured_vs_simulated"] = f
    m, sm, rel = r["measured"], r["simulated"], r["relative"]
    rows = [["ptp per mesh cycle (arcsec)", m["ptp_arcsec"], sm["ptp_arcsec"],
             r["difference"]["ptp_arcsec"], format_percent(rel["ptp_arcsec"])],
            ["ptp of the synchronous average (arcsec)", m["ptp_sync_average_arcsec"],
             sm["ptp_sync_average_arcsec"], r["difference"]["ptp_sync_average_arcsec"],
             format_percent(rel["ptp_sync_average_arcsec"])]]
    for o in r["orders"]:
        if o["name"].startswith("mesh x") and int(o["name"][-1]) <= MAX_ORDER:
            rows.append([f"amplitude {o['name']} (arcsec)", o["measured_arcsec"],
                         o["simulated_arcsec"], o["difference_arcsec"],
                         format_percent(o["relative"])])
    ref = b.cfg.paper_reference.get("lte_experiment_ptp_arcsec", {})
    rows.append(["paper: LTE amplitude (arcsec)", ref.get("measured"), ref.get("simulated"),
                 None, format_percent((ref["simulated"] - ref["measured"]) / ref["measured"])
                 if ref else "–"])
    b.numbers["measured_vs_simulated"] = cmp.without_curves(r)
    b.add("measured", TITLE,
          (f'<p class="note">{html.escape(note)}</p>' if note else "") +
          f"<p>Measured bag <code>{html.escape(str(measured))}</code> against {source}, "
          f"aligned in the angle domain (the simulated curve shifted "
          f"{r['alignment']['shift_deg_pinion']:+.2f} deg of pinion rotation).</p>" +
          figure_html(Path(f).name, "LTE of the two on a common pinion-angle grid, their "
                                    "mesh-synchronous averages and the order amplitudes.") +
          html_table(["quantity", "measured", "simulated", "difference", "relative"], rows, 3))
