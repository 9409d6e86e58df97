"""Section 6, acceleration along the line of action (paper Figs. 20–26): Ÿ of Eq. 35 over
one mesh period at each working load, the periodic steady state of the dynamic model by
harmonic balance (:meth:`gear_twin.core.dynamics.model.DynamicModel.steady_state`) on the
pair's TVMS, at the first working speed. Two figures: our four GA schemes and the
paper's printed coefficients, each with the unmodified pair. Their RMS (Eq. 35) is the
Table 4 analogue (section 7)."""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gear_twin.report.figures import line_style, pyplot
from gear_twin.report.html import figure_html
from gear_twin.report.sections.schemes import ours_shown
from gear_twin.units import MS

#: panels per row (one cell more than the loads holds the legend)
PANELS_PER_ROW = 4
#: time samples of the steady state over one mesh period
POINTS = 192
#: the unmodified curve is clipped when its peak exceeds this many times the others'
CLIP_RATIO = 3.0


def accel_figure(b, names: Sequence[str], tag: str, title: str) -> tuple[str, dict]:
    """``fig_accel_<tag>.png`` of schemes ``names``; returns (file name, RMS per load and
    scheme in m/s²)."""
    plt = pyplot()
    loads = list(b.cfg.operating.loads)
    speed = b.cfg.operating.speeds_rpm[0]
    rec = b.model.receptance(speed)
    ncol = PANELS_PER_ROW
    nrow = math.ceil((len(loads) + 1) / ncol)      # one cell for the legend
    fig, axes = plt.subplots(nrow, ncol, figsize=(14, 3.2 * nrow), squeeze=False)
    out: dict = {}
    handles = []
    for i, T in enumerate(loads):
        ax = axes[i // ncol][i % ncol]
        peaks = {}
        for n in names:
            s = b.schemes[n]
            ss = b.model.steady_state(b.pair.tvms(s).mesh_stiffness(T), T, speed, receptance=rec,
                                      points=POINTS)
            t_ms = np.append(ss.time_s, ss.time_s[-1] + ss.time_s[1]) / MS
            a = np.append(ss.loa_accel_m_s2, ss.loa_accel_m_s2[0])
            h, = ax.plot(t_ms, a, label=s.label, **line_style(n))
            peaks[n] = float(np.max(np.abs(a)))
            if i == 0:
                handles.append(h)
            out.setdefault(f"{T:g}", {})[n] = ss.rms_accel_m_s2
        ptitle = f"Fig. {20 + i} analogue: {T:g} N·m"
        others = [v for k, v in peaks.items() if k != "unmodified"]
        if "unmodified" in peaks and others and peaks["unmodified"] > CLIP_RATIO * max(others):
            # the unmodified pair would flatten the modified ones: clip it, say so
            lim = 1.25 * max(others)
            ax.set_ylim(-lim, lim)
            ptitle += f"\n(unmodified clipped: peak ±{peaks['unmodified']:.0f} m/s²)"
        ax.set_title(ptitle, fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        if i % ncol == 0:
            ax.set_ylabel("LOA acceleration (m/s²)", fontsize=8)
        ax.set_xlabel("time in one mesh period (ms)", fontsize=8)
        ax.set_xlim(0, t_ms[-1])
    for j in range(len(loads), nrow * ncol):
        axes[j // ncol][j % ncol].axis("off")
    lax = axes[len(loads) // ncol][len(loads) % ncol]
    lax.legend(handles=handles, loc="center", fontsize=8.5, frameon=False,
               title="scheme (RMS per load: section 7)", title_fontsize=8.5)
    fig.suptitle(f"{title} — periodic steady state at {speed:g} rpm (harmonic balance)",
                 fontsize=11)
    fig.tight_layout()
    return b.save(fig, f"accel_{tag}"), out


def add_section(b) -> None:
    """The figure of our GA schemes (when there are) and of the paper's coefficients."""
    body = ""
    ours = ours_shown(b)
    res = {}
    if ours:
        f, res["ours"] = accel_figure(b, ours + ["unmodified"], "ours",
                                      "Our four GA schemes and the unmodified pair")
        body += figure_html(f, "Acceleration along the line of action (Ÿ of Eq. 35) over one "
                               "mesh period, per working load: our four GA schemes and the "
                               "unmodified pair (clipped where it would flatten the others; "
                               "its peak is in the panel title); the RMS values (Eq. 35) are "
                               "in section 7.")
    paper = [f"paper_{s.name}" for s in b.cfg.schemes]
    f, res["paper"] = accel_figure(b, paper + ["unmodified"], "paper",
                                   "The paper's printed Table 3 coefficients under our model")
    body += figure_html(f, "The same for the paper's printed coefficients (b read per "
                           f"{b.cfg.modification.axial_length_unit}).")
    b.numbers["accel_rms"] = res
    b.add("accel", "6. Acceleration along the line of action (paper Figs. 20–26)", body)
