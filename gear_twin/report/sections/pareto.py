"""Section 12, the multi-objective optimum (:mod:`gear_twin.core.optimize.pareto`): NSGA-II
over the GA's physical box for the RMS acceleration (Eq. 34), the largest contact pressure
at the largest working torque and the LTE ptp at the LTE-experiment point; the Pareto
front in two projections with the knee and our scalar GA optimum marked. Budget: population
4 × 2 generations in quick mode, 24 × 15 otherwise (the CLI runs the full 40 × 40)."""
from __future__ import annotations

from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np

from gear_twin.core.optimize import OBJECTIVES, optimize_pareto, scalar_point
from gear_twin.report.figures import pyplot
from gear_twin.report.html import figure_html, html_table
from gear_twin.units import MPA

TITLE = "Pareto front: vibration against contact pressure and LTE"
OBJECTIVE_NAMES = ("rms", "pressure", "lte")
QUICK_BUDGET = (4, 2)
FULL_BUDGET = (24, 15)
#: display scale and label of each objective
DISPLAY = {"rms": (1.0, "RMS acceleration, Eq. 34 (m/s²)"),
           "pressure": (1.0 / MPA, "max contact pressure (MPa)"),
           "lte": (1.0, "LTE ptp at the LTE experiment (arcsec)")}


def front_figure(d: Mapping[str, Any], marks: Sequence[tuple[str, Sequence[float]]] = ()):
    """The front of a :class:`ParetoResult` JSON: the first objective against each other
    one, the knee and the ``marks`` (label, objective vector) drawn."""
    plt = pyplot()
    names = list(d["objectives"])
    keys = [OBJECTIVES[n][0] for n in names]
    F = np.array([[p[k] for k in keys] for p in d["front"]], float)
    knee = d["knee_index"]
    others = range(1, len(names)) if len(names) > 1 else [0]
    fig, axes = plt.subplots(1, len(others), figsize=(5.2 * len(others), 4.4), squeeze=False)
    sx, lx = DISPLAY[names[0]]
    for ax, j in zip(axes[0], others):
        sy, ly = DISPLAY[names[j]]
        ax.scatter(F[:, j] * sy, F[:, 0] * sx, s=10, color="C0", label="Pareto front")
        ax.plot(F[knee, j] * sy, F[knee, 0] * sx, "*", color="C3", ms=14, mec="black",
                label="knee")
        for lab, v in marks:
            ax.plot(v[j] * sy, v[0] * sx, "o", color="C2", mec="black", ms=8, label=lab)
        ax.set_xlabel(ly)
        ax.set_ylabel(lx)
        ax.legend(fontsize=7)
    fig.suptitle(f"NSGA-II: {len(F)} non-dominated of {d['evaluations']} evaluations "
                 f"({d['population']} × {d['generations']})", fontsize=9)
    fig.tight_layout()
    return fig


def add_section(b, evaluator=None) -> None:
    """Run NSGA-II on the builder's evaluator and draw the front."""
    pop, gens = QUICK_BUDGET if b.quick else FULL_BUDGET
    with b.evaluator(evaluator) as ev:
        res = optimize_pareto(b.ctx, OBJECTIVE_NAMES, evaluator=ev, population=pop,
                              generations=gens, progress=False)
    d = res.to_dict()
    marks = []
    if "ours_full" in b.schemes:
        v = scalar_point(b.ctx, res, b.pair.modification(b.schemes["ours_full"]))
        marks.append(("our GA optimum (Eq. 34 only)", v.tolist()))
        d["scalar_optimum"] = {OBJECTIVES[n][0]: float(x) for n, x in zip(res.objectives, v)}
    b.numbers["pareto"] = d
    f = b.save(front_figure(d, marks), "pareto")
    keys = [OBJECTIVES[n][0] for n in res.objectives]
    k = d["knee"]
    rows = [["knee", k["tip_relief_um"], k["crown_um"]] + [k[x] for x in keys]]
    for lab, v in marks:
        rows.append([lab, b.ga_rows["ours_full"]["tip_relief_um"],
                     b.ga_rows["ours_full"]["crown_um"]] + list(v))
    body = ("<p>All objectives minimised; the front is the non-dominated set of every "
            "candidate evaluated; the knee is the point farthest below the plane through the "
            "front's normalised extremes. The RMS objective is the plain Eq. 34 (the robust "
            "mean over misalignment replaces it when available).</p>"
            + figure_html(f, "Pareto front (projections on the RMS objective)")
            + html_table(["point", "tip relief (µm)", "crown (µm)"] +
                         [f"{n} ({OBJECTIVES[n][1]})" for n in res.objectives], rows, 4))
    b.add("pareto", TITLE, body)
