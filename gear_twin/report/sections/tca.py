"""Section 3, TCA: the geometric (unloaded) transmission error over one mesh cycle per
scheme, from :func:`gear_twin.core.flank.tca.run_tca` (a coarse grid of 24 positions ×
12 points per line in quick mode, the config's LTCA discretisation otherwise)."""
from __future__ import annotations

import numpy as np

from gear_twin.core.flank import run_tca
from gear_twin.report.figures import legend_below, line_style, pyplot
from gear_twin.report.html import figure_html, html_table

#: TCA grid of quick mode: positions per mesh cycle, points per contact line
QUICK_GRID = (24, 12)


def add_section(b) -> None:
    """TE curves of every scheme shown, their ptp and mean."""
    plt = pyplot()
    n, per_line = QUICK_GRID if b.quick else (b.cfg.ltca.positions_per_mesh_cycle,
                                              b.cfg.ltca.points_per_contact_line)
    fig, ax = plt.subplots(figsize=(9, 5.6))
    rows = []
    out = {}
    for s in b.schemes.values():
        r = run_tca(b.geo, b.pair.modification(s), b.cfg.modification, n_positions=n,
                    points_per_line=per_line)
        ph = np.append(r.phases, 1.0)
        te = np.append(r.te_arcsec, r.te_arcsec[0])
        ax.plot(ph, te, label=f"{s.label}: ptp {r.te_ptp_arcsec:.2f}″", **line_style(s.name))
        rows.append([s.label, r.te_ptp_arcsec, float(np.mean(r.te_arcsec))])
        out[s.name] = {"te_ptp_arcsec": r.te_ptp_arcsec,
                       "te_mean_arcsec": float(np.mean(r.te_arcsec))}
    ax.set_xlabel("mesh phase (fraction of a mesh cycle)")
    ax.set_ylabel("geometric TE (arcsec of the gear, lag > 0)")
    ax.set_title("Unloaded TCA: geometric transmission error over one mesh cycle")
    ax.set_xlim(0, 1)
    ax.grid(alpha=0.3)
    legend_below(ax, ncol=2)
    fig.tight_layout()
    f = b.save(fig, "tca_te")
    b.numbers["tca"] = out
    b.add("tca", "3. TCA: geometric transmission error",
          figure_html(f, "Geometric TE (no load) of each scheme over one mesh cycle; dashed: "
                         "the paper's printed coefficients, solid: unmodified and our GA "
                         "optima.") +
          html_table(["scheme", "TE ptp (arcsec)", "TE mean (arcsec)"], rows, 3))
