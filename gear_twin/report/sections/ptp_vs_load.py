"""Section 9, peak-to-peak LTE vs load: the LTCA ptp of the loaded transmission error
over a mesh cycle (:meth:`gear_twin.core.pair.GearPair.ltca`) per scheme from 50 to
450 N·m in 25 N·m steps (100, 200, 300, 400 N·m in quick mode), the optimisation's
working range shaded (Section 3.2)."""
from __future__ import annotations

import numpy as np

from gear_twin.report.figures import legend_below, line_style, pyplot
from gear_twin.report.html import figure_html, html_table
from gear_twin.report.sections.schemes import FIG_LOADS, ours_shown

#: loads of the curve (N·m): quick mode, and the full report's range and step
QUICK_LOADS = (100.0, 200.0, 300.0, 400.0)
FULL_RANGE = (50.0, 451.0, 25.0)


def add_section(b) -> None:
    """The ptp curves and a table at the loads of Figs. 14-16."""
    plt = pyplot()
    loads = list(QUICK_LOADS) if b.quick else [float(x) for x in np.arange(*FULL_RANGE)]
    names = ["unmodified"] + [f"paper_{s.name}" for s in b.cfg.schemes] + ours_shown(b)
    fig, ax = plt.subplots(figsize=(9, 6.2))
    out = {}
    for n in names:
        rs = b.pair.ltca(b.schemes[n], loads)
        ptp = [r.lte_ptp_arcsec for r in rs]
        ax.plot(loads, ptp, marker="o", ms=3, label=b.schemes[n].label, **line_style(n))
        out[n] = ptp
    lo, hi = min(b.cfg.operating.loads), max(b.cfg.operating.loads)
    ax.axvspan(lo, hi, color="0.9", zorder=0, label="working range (Section 3.2)")
    ax.set_xlabel("pinion torque (N·m)")
    ax.set_ylabel("LTE peak-to-peak over a mesh cycle (arcsec of the gear)")
    ax.set_title("Peak-to-peak LTE vs load (LTCA)")
    ax.grid(alpha=0.3)
    legend_below(ax, ncol=2)
    fig.tight_layout()
    f = b.save(fig, "ptp_vs_load")
    b.numbers["ptp_vs_load"] = {"loads_Nm": loads, "ptp_arcsec": out}
    shown = [T for T in FIG_LOADS if T in loads]
    rows = [[b.schemes[n].label] + [out[n][loads.index(T)] for T in shown] for n in names]
    b.add("ptp", "9. Peak-to-peak LTE vs load",
          figure_html(f, "LTCA peak-to-peak LTE per scheme over the loads; the shaded band is "
                         "the working range of the optimisation.") +
          html_table(["scheme"] + [f"{T:g} N·m (arcsec)" for T in shown], rows, 3))
