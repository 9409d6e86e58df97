"""Section 8, the objective (Eq. 34) over the (tip relief, crown) plane: a grid over the
GA's physical search box (``modification.tip_relief_bounds`` × ``crown_bounds``; 6 × 5 in
quick mode, 16 × 13 otherwise) evaluated through
:class:`gear_twin.core.optimize.evaluator.Evaluator`, with the grid minimum, our GA optima
(circles) and the paper's printed coefficients converted to physical amounts (squares)
marked. A scheme outside the box is drawn at its edge and says so."""
from __future__ import annotations

import time

import numpy as np

from gear_twin.core.flank import PhysicalModification
from gear_twin.report.figures import legend_below, pyplot, scheme_color
from gear_twin.report.html import figure_html
from gear_twin.report.sections.schemes import physical_um
from gear_twin.units import to_um

#: grid (tip relief × crown points) of quick mode and of the full report
QUICK_GRID = (6, 5)
FULL_GRID = (16, 13)
#: slack (µm) of the inside-the-box test of a marked scheme
EDGE_TOL_UM = 1e-9


def add_section(b, evaluator=None) -> None:
    """Evaluate the grid (on ``evaluator`` or the builder's own) and draw the map."""
    plt = pyplot()
    (t_lo, t_hi) = b.cfg.modification.tip_relief_bounds
    (c_lo, c_hi) = b.cfg.modification.crown_bounds
    nt, nc = QUICK_GRID if b.quick else FULL_GRID
    tips = np.linspace(t_lo, t_hi, nt)
    crowns = np.linspace(c_lo, c_hi, nc)
    cands = [PhysicalModification(float(t), float(c)) for c in crowns for t in tips]
    with b.evaluator(evaluator) as ev:
        t0 = time.perf_counter()
        b.say(f"objective map: {len(cands)} evaluations on the {ev.backend} back end "
              f"({ev.workers} worker(s))")
        res = ev.map(cands)
        dt = time.perf_counter() - t0
        backend, workers = ev.backend, ev.workers
    F = np.array([r.objective for r in res]).reshape(nc, nt)
    fig, ax = plt.subplots(figsize=(9.5, 7.6))
    T, C = np.meshgrid(to_um(tips), to_um(crowns))
    pcm = ax.contourf(T, C, F, levels=20, cmap="viridis")
    ax.contour(T, C, F, levels=10, colors="white", linewidths=0.4, alpha=0.6)
    cb = fig.colorbar(pcm, ax=ax)
    cb.set_label("objective Eq. 34: mean RMS acceleration over the loads (m/s²)")
    i = int(np.argmin(F))
    ax.plot(T.ravel()[i], C.ravel()[i], "X", color="white", mec="black", ms=11,
            clip_on=False,
            label=f"grid minimum {F.ravel()[i]:.2f} m/s² at {T.ravel()[i]:.1f} / "
                  f"{C.ravel()[i]:.1f} µm")
    box_t = (to_um(t_lo), to_um(t_hi))
    box_c = (to_um(c_lo), to_um(c_hi))
    for n, s in b.schemes.items():
        tip, crown = physical_um(b, s)
        if tip is None or crown is None or n == "unmodified":
            continue
        marker = "o" if n.startswith("ours") else "s"
        inside = (box_t[0] - EDGE_TOL_UM <= tip <= box_t[1] + EDGE_TOL_UM and
                  box_c[0] - EDGE_TOL_UM <= crown <= box_c[1] + EDGE_TOL_UM)
        x = min(max(tip, box_t[0]), box_t[1])
        y = min(max(crown, box_c[0]), box_c[1])
        ax.plot(x, y, marker, color=scheme_color(n), mec="white",
                ms=9 if n == "ours_full" else 7, clip_on=False,
                label=f"{s.label}: {tip:.1f} / {crown:.1f} µm" +
                ("" if inside else " (outside the box: drawn at its edge)"))
    ax.set_xlabel("tip relief of the pinion (µm)")
    ax.set_ylabel("crown at the pinion face ends (µm)")
    ax.set_title(f"Objective over the GA's search box ({nt}×{nc} grid); markers: tip "
                 f"relief / crown", fontsize=10)
    legend_below(ax, ncol=2, fontsize=7)
    fig.tight_layout()
    f = b.save(fig, "objective_map")
    b.numbers["objective_map"] = {"tip_relief_um": (to_um(tips)).tolist(),
                                  "crown_um": (to_um(crowns)).tolist(),
                                  "objective_m_s2": F.tolist(),
                                  "grid_min": {"tip_relief_um": float(T.ravel()[i]),
                                               "crown_um": float(C.ravel()[i]),
                                               "objective_m_s2": float(F.ravel()[i])},
                                  "evaluations": len(cands), "elapsed_s": dt,
                                  "backend": backend, "workers": workers}
    b.add("map", "8. The objective over the (tip relief, crown) plane",
          figure_html(f, f"Eq. 34 over the working range on a {nt}×{nc} grid of the GA's "
                         f"search box ({len(cands)} evaluations, {dt:.1f} s on the "
                         f"{backend} evaluator). Circles: our GA optima; squares: the "
                         f"paper's printed coefficients converted to physical amounts."))

