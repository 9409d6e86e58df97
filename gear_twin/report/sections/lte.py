"""Section 4, LTE curves at 100, 300, 400 N·m (paper Figs. 14–16): the loaded
transmission error over one mesh cycle from the pair's LTCA
(:meth:`gear_twin.core.pair.GearPair.ltca`), its mean removed so that the fluctuations
compare. Each load: unmodified, the paper's scheme for that load and our optimum for it."""
from __future__ import annotations

import numpy as np

from gear_twin.report.figures import legend_below, line_style, pyplot
from gear_twin.report.html import figure_html, html_table
from gear_twin.report.sections.schemes import FIG_LOADS, schemes_at_load


def add_section(b) -> None:
    """One panel per load; LTE ptp and mean per (load, scheme) in the table."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 5.2), sharey=False)
    rows, out = [], {}
    for ax, T, figno in zip(axes, FIG_LOADS, (14, 15, 16)):
        for s in schemes_at_load(b, T):
            r = b.pair.ltca(s, [T])[0]
            ph = np.append(r.phases, 1.0)
            lte = np.append(r.lte_arcsec, r.lte_arcsec[0]) - r.lte_mean_arcsec
            ax.plot(ph, lte, label=f"{s.label}: ptp {r.lte_ptp_arcsec:.2f}″, mean "
                                   f"{r.lte_mean_arcsec:.1f}″", **line_style(s.name))
            rows.append([f"{T:g}", s.label, r.lte_ptp_arcsec, r.lte_mean_arcsec,
                         float(np.ptp(r.lte_um))])
            out.setdefault(f"{T:g}", {})[s.name] = {"ptp_arcsec": r.lte_ptp_arcsec,
                                                    "mean_arcsec": r.lte_mean_arcsec}
        ax.set_title(f"Fig. {figno} analogue: {T:g} N·m", fontsize=10)
        ax.set_xlabel("mesh phase (fraction of a mesh cycle)")
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
        legend_below(ax)
    axes[0].set_ylabel("loaded TE − its mean (arcsec of the gear, lag > 0)")
    fig.suptitle("LTCA: loaded transmission error over a mesh cycle, unmodified vs "
                 "modified (mean removed; the means are in the legends)", fontsize=11)
    fig.tight_layout()
    f = b.save(fig, "lte_curves")
    b.numbers["lte_curves"] = out
    b.add("lte", "4. LTE curves at 100, 300, 400 N·m (paper Figs. 14–16)",
          figure_html(f, "Loaded TE over one mesh cycle, its mean (the elastic approach plus "
                         "the relief the load has to close) removed so that the fluctuations "
                         "compare. Each load: unmodified, the paper's scheme optimised for "
                         "that load (printed a, b; dashed) and our GA optimum for that load "
                         "(solid).") +
          html_table(["load (N·m)", "scheme", "LTE ptp (arcsec)", "LTE mean (arcsec)",
                      "LTE ptp (µm, transverse LOA)"], rows, 3))
