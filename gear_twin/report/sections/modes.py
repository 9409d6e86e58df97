"""Section 15, modes of the 12-DOF model (no counterpart in the paper): the natural
frequencies with the mesh frozen at the mean TVMS at 250 N·m for the unmodified pair and
the full-range design, the share of each mode's strain energy in the mesh, a modal damping
estimate and the dominant DOF (:mod:`gear_twin.core.dynamics.modes`)."""
from __future__ import annotations

from gear_twin.core.dynamics import modes_at_load
from gear_twin.report.html import figure_html, html_table
from gear_twin.report.map_figures import modes_figure

#: the torque (N·m) whose mean TVMS is the mesh stiffness of the modes
MODES_TORQUE_NM = 250.0


def full_range_design(b) -> str:
    """The name of the full-range design shown: our GA optimum, else the paper's scheme 4."""
    for n in ("ours_full", "paper_scheme4"):
        if n in b.schemes:
            return n
    return "unmodified"


def add_section(b) -> None:
    """The modes table of both designs and the chart of the full-range one."""
    names = ["unmodified", full_range_design(b)]
    res = {n: modes_at_load(b.ctx, b.pair.modification(b.schemes[n]), MODES_TORQUE_NM)
           for n in names}
    m = res[names[1]]
    f = b.save(modes_figure(m, f"Modes, {b.schemes[names[1]].label}, k̄_m at "
                               f"{MODES_TORQUE_NM:g} N·m"), "modes")
    rows = []
    for r, row in enumerate(m.rows()):
        u = res["unmodified"].rows()[r]
        rows.append([row["mode"], u["frequency_Hz"], u["mesh_energy_share"],
                     row["frequency_Hz"], row["mesh_energy_share"], row["damping_ratio"],
                     row["dominant_dof"]])
    b.numbers["modes"] = {n: res[n].to_dict() for n in names}
    b.add("modes", "15. Modes of the 12-DOF model",
          f"<p>Mean mesh stiffness at {MODES_TORQUE_NM:g} N·m: unmodified "
          f"{res['unmodified'].mesh_stiffness_N_per_m:.4g} N/m, "
          f"{b.schemes[names[1]].label} {m.mesh_stiffness_N_per_m:.4g} N/m. A mode with a "
          f"large mesh share is excited by the TVMS; the run-up peaks where a mesh order "
          f"meets it.</p>" +
          figure_html(f, "Natural frequencies (x) and the mesh share of the modal strain "
                         "energy (bar height), labelled with the dominant DOF.") +
          html_table(["mode", "unmodified f (Hz)", "mesh share", "design f (Hz)",
                      "mesh share", "ζ (design)", "dominant DOF"], rows, 4))
