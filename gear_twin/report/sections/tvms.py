"""Section 5, TVMS curves (paper Figs. 17–19): the time-varying mesh stiffness of the
three-load fit (Eq. 23, :meth:`gear_twin.core.pair.GearPair.tvms`) over one mesh cycle at
the loads of Figs. 17–19, shown in N/µm (normal direction)."""
from __future__ import annotations

import numpy as np

from gear_twin.report.figures import legend_below, line_style, pyplot
from gear_twin.report.html import figure_html, html_table
from gear_twin.report.sections.schemes import FIG_LOADS, schemes_at_load
from gear_twin.units import UM


def add_section(b) -> None:
    """One panel per load; mean, ptp and ripple (ptp / mean) per (load, scheme)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 5.2))
    rows, out = [], {}
    for ax, T, figno in zip(axes, FIG_LOADS, (17, 18, 19)):
        for s in schemes_at_load(b, T):
            model = b.pair.tvms(s)
            k = model.stiffness(T) * UM         # N/m × (m per µm) = N/µm
            ph = np.append(model.phases, 1.0)
            ax.plot(ph, np.append(k, k[0]),
                    label=f"{s.label}: mean {k.mean():.0f}, ptp {np.ptp(k):.0f}",
                    **line_style(s.name))
            rows.append([f"{T:g}", s.label, float(k.mean()), float(np.ptp(k)),
                         float(np.ptp(k) / k.mean())])
            out.setdefault(f"{T:g}", {})[s.name] = {"mean_N_per_um": float(k.mean()),
                                                    "ptp_N_per_um": float(np.ptp(k))}
        ax.set_title(f"Fig. {figno} analogue: {T:g} N·m", fontsize=10)
        ax.set_xlabel("mesh phase (fraction of a mesh cycle)")
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
        legend_below(ax, title="mesh stiffness (N/µm)", title_fontsize=7.5)
    axes[0].set_ylabel("mesh stiffness k_m (N/µm, normal direction)")
    fig.suptitle(f"TVMS from the three-load fit (Eq. 23, loads "
                 f"{', '.join(f'{x:g}' for x in b.cfg.ltca.fit_loads)} N·m; "
                 f"{b.cfg.ltca.stiffness_definition} stiffness)", fontsize=11)
    fig.tight_layout()
    f = b.save(fig, "tvms")
    b.numbers["tvms"] = out
    b.add("tvms", "5. TVMS curves (paper Figs. 17–19)",
          figure_html(f, "Time-varying mesh stiffness over one mesh cycle at the loads of "
                         "Figs. 17–19 (the paper's claim: modification lowers the ripple "
                         "and raises the mean).") +
          html_table(["load (N·m)", "scheme", "mean (N/µm)", "ptp (N/µm)", "ptp / mean"],
                     rows, 2))
