"""Section 13, the harmonic decomposition of X (:mod:`gear_twin.core.dynamics.decomposition`):
for the unmodified pair and our full-range optimum at the lowest, middle and highest
working load (first working speed), the share of X² per mesh harmonic (bars) and the
dominant harmonics with their frequency and amplification over the quasi-static TE."""
from __future__ import annotations

import html

import numpy as np

from gear_twin.core.dynamics import decompose
from gear_twin.report.figures import legend_below, pyplot, scheme_color
from gear_twin.report.html import figure_html, html_table

TITLE = "Harmonic decomposition of the RMS acceleration"
#: mesh harmonics drawn in the bar chart
SHOWN = 12


def add_section(b) -> None:
    """Decompose the steady states and draw the shares."""
    plt = pyplot()
    loads = sorted(b.cfg.operating.loads)
    loads = sorted({loads[0], loads[len(loads) // 2], loads[-1]})
    speed = float(b.cfg.operating.speeds_rpm[0])
    names = [n for n in ("unmodified", "ours_full") if n in b.schemes]
    fig, axes = plt.subplots(1, len(loads), figsize=(11, 4.6), sharey=True, squeeze=False)
    rows, out = [], {}
    width = 0.8 / max(len(names), 1)
    for j, T in enumerate(loads):
        ax = axes[0, j]
        for k, n in enumerate(names):
            mod = b.pair.modification(b.schemes[n])
            curve = b.ctx.provider.curves(mod, [T])[0]
            d = decompose(b.model.steady_state(curve, T, speed))
            out[f"{n}@{T:g}"] = d.to_dict()
            m = min(SHOWN, d.order.size)
            ax.bar(d.order[:m] + (k - (len(names) - 1) / 2) * width, 100 * d.share[:m], width,
                   color="black" if n == "unmodified" else scheme_color(n),
                   label=b.schemes[n].label)
            for h in d.dominant(3):
                i = h - 1
                amp = d.amplification[i]
                rows.append([html.escape(b.schemes[n].label), f"{T:g}", f"h{h}",
                             float(d.frequency_Hz[i]), 100 * float(d.share[i]),
                             None if not np.isfinite(amp) else float(amp),
                             d.rms_accel_m_s2])
        ax.set_title(f"{T:g} N·m, {speed:g} rpm", fontsize=9)
        ax.set_xlabel("mesh harmonic n")
        if j == 0:
            ax.set_ylabel("share of X² (%)")
    legend_below(axes[0, len(loads) // 2], ncol=len(names))
    fig.tight_layout()
    f = b.save(fig, "decomposition")
    b.numbers["decomposition"] = out
    body = ("<p>X² = Σ X_n² over the mesh harmonics n (Parseval); the share of harmonic n "
            "is X_n²/X², its amplification |Y_n|/|e_n| the dynamic approach over the "
            "quasi-static TE F̄/k_m of the same harmonic. The band-limited objective "
            "(<code>objective.mesh_harmonics</code>, <code>--mesh-harmonics</code>) keeps "
            "harmonics 1..N only.</p>"
            + figure_html(f, "Share of X² per mesh harmonic")
            + html_table(["scheme", "load (N·m)", "harmonic", "frequency (Hz)",
                          "share of X² (%)", "amplification", "X (m/s²)"], rows, 4))
    b.add("decomposition", TITLE, body)
