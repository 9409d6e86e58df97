"""Section 18, misalignment (the paper has none): the load distribution along the
face and the face load factor K_Hβ = max / mean line load of the LTCA
(:mod:`gear_twin.core.contact.misalignment`) against ISO 6336-1 method C
(:mod:`gear_twin.core.contact.iso_khb`) for mesh misalignments f_ma, with and without a
lead slope correction C_β = −f_ma; the contact pattern (largest Hertz pressure over the
mesh cycle on the pinion flank); and the robust objective (Eq. 34 over the ``tolerance``
distribution, :mod:`gear_twin.core.optimize.robust`) of the schemes shown."""
from __future__ import annotations

import numpy as np

from gear_twin.core.contact import Misalignment, contact_pattern, iso_khb_method_c
from gear_twin.core.flank import Modification
from gear_twin.core.optimize import RobustObjective
from gear_twin.report.figures import legend_below, pyplot
from gear_twin.report.html import figure_html, html_table
from gear_twin.units import MM, UM, to_um

#: pinion torque (N·m) of the load distributions and of the contact pattern
LOAD = 400.0
#: mesh misalignments shown (m over the face)
F_MA = (0.0, 10e-6, 20e-6)
#: the schemes whose robust objective is listed (those present)
ROBUST_SCHEMES = ("unmodified", "paper_scheme4", "ours_full")


def _mod(b, name: str, lead: float = 0.0) -> Modification:
    m = b.pair.modification(b.schemes[name])
    return Modification(m.a, m.b, lead)


def add_section(b) -> None:
    """Load distribution per f_ma (with / without correction), K_Hβ table, pattern,
    robust objective table."""
    plt = pyplot()
    name = "ours_full" if "ours_full" in b.schemes else "unmodified"
    label = b.schemes[name].label
    comp = b.pair.compliance
    fig, (ax, axp) = plt.subplots(1, 2, figsize=(13, 5.0))
    rows, out = [], {"load_Nm": LOAD, "scheme": name, "cases": []}
    for f in F_MA:
        for corr in ((0.0, -f) if f else (0.0,)):
            mis = Misalignment(f_ma=f)
            r = b.pair.ltca(_mod(b, name, corr), [LOAD], misalignment=mis)[0]
            fl = r.face_load
            iso = iso_khb_method_c(b.geo, LOAD, f_ma=f + corr)
            tag = f"f_ma {to_um(f):g} µm" + (f", C_β {to_um(corr):g} µm" if corr else "")
            ax.plot(fl.face / MM, fl.line_load * MM, label=f"{tag}: K_Hβ {fl.khb:.2f}",
                    ls="--" if corr else "-")
            rows.append([to_um(f), to_um(corr), fl.khb, iso.khb, iso.khb_no_running_in,
                         fl.khb / iso.khb])
            out["cases"].append({"f_ma_um": to_um(f), "lead_slope_um": to_um(corr),
                                 "khb_ltca": fl.khb, "iso": iso.to_dict(),
                                 "line_load_N_per_mm": (fl.line_load * MM).tolist()})
    ax.set_xlabel("face position z (mm from mid-face)")
    ax.set_ylabel("cycle-mean line load (N/mm, normal)")
    ax.set_title(f"{label}, {LOAD:g} N·m", fontsize=10)
    ax.grid(alpha=0.3)
    legend_below(ax, title="load distribution along the face", title_fontsize=7.5)
    worst = Misalignment(f_ma=F_MA[-1])
    pat = contact_pattern(b.pair.ltca(_mod(b, name), [LOAD], misalignment=worst)[0], comp)
    p = np.array(pat["max_pressure_MPa"])
    half = b.geo.common_face_width / 2 / MM
    im = axp.imshow(p, origin="lower", aspect="auto", cmap="viridis",
                    extent=(-half, half, pat["radius_mm"][0], pat["radius_mm"][-1]))
    fig.colorbar(im, ax=axp, label="largest Hertz pressure over the cycle (MPa)")
    axp.set_xlabel("face position z (mm)")
    axp.set_ylabel("pinion radius (mm)")
    axp.set_title(f"contact pattern, f_ma {to_um(F_MA[-1]):g} µm", fontsize=10)
    fig.tight_layout()
    f = b.save(fig, "misalignment")
    out["contact_pattern"] = pat
    robust_rows = _robust(b, out)
    b.numbers["misalignment"] = out
    tol = b.cfg.tolerance
    b.add("misalignment", "18. Misalignment, K_Hβ and the robust objective",
          figure_html(f, "Left: cycle-mean line load along the face (f_ma > 0 opens the gap "
                         "at z = +b/2; dashed: with the lead slope correction C_β = −f_ma). "
                         "Right: the contact pattern on the pinion flank.") +
          html_table(["f_ma (µm)", "C_β (µm)", "K_Hβ LTCA", "K_Hβ ISO 6336-1 C",
                      "ISO, no running-in", "LTCA / ISO"], rows, 3) +
          f"<p>Robust objective: Eq. 34 averaged over {tol.points} nodes of f_ma uniform in "
          f"[{to_um(tol.f_ma_range[0]):g}, {to_um(tol.f_ma_range[1]):g}] µm and the "
          f"amounts within ±{tol.scale:g}× the ISO 1328-1 grade {tol.iso1328_grade} "
          f"tolerances (mean, 90th percentile over the nodes).</p>" +
          html_table(["scheme", "nominal (m/s²)", "robust mean (m/s²)", "p90 (m/s²)",
                      "std (m/s²)"], robust_rows, 2))


def _robust(b, out: dict) -> list:
    rob = RobustObjective(b.ctx, n_points=min(b.cfg.tolerance.points, 5) if b.quick
                          else None)
    rows = []
    out["robust"] = {}
    for name in ROBUST_SCHEMES:
        if name not in b.schemes:
            continue
        r = rob.evaluate(b.pair.modification(b.schemes[name]))
        rows.append([b.schemes[name].label, r.nominal.objective, r.mean, r.p90, r.std])
        out["robust"][name] = r.to_dict()
    out["tolerances_um"] = {k: v / UM for k, v in rob.tolerances.items()}
    return rows
