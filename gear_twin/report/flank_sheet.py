"""Writes the flank-modification sheet of a design: tables, K-charts, topography, CSV.

:func:`write_sheet` takes a :class:`~gear_twin.core.flank.sheet.FlankSheet` and writes to
an output folder

* ``sheet.json`` — every number of the sheet (the ``to_dict`` of the sheet);
* ``sheet.md`` — the sheet as a table a grinding or measuring department reads;
* ``kchart.png`` — per modified flank, the profile traces at three face positions and the
  lead traces at three diameters in the layout of a gear measuring machine's chart: the
  deviation (µm, plus material positive, i.e. −relief) across, roll length / face
  position along, the ISO 1328-1 evaluation range marked and the tolerance band of the
  grade (design ± F_α/2, ± F_β/2) drawn around the design trace;
* ``topography.png`` — the relief over roll angle × face width per flank;
* ``topography.csv`` — the topography grid and the charts in the relief CSV layout of
  :mod:`gear_twin.io.flank_csv` (readable back with ``gear-twin sheet --measured``).
"""
from __future__ import annotations

import json
from pathlib import Path

from gear_twin.core.flank import FlankSheet, diameter_of_roll, topography_grid
from gear_twin.io import write_rows
from gear_twin.units import to_deg, to_mm, to_um

FIELDS = (("tip_relief_um", "tip relief C_alpha,a (at the tip end of the active profile)",
           "um"),
          ("root_relief_um", "root relief C_alpha,f (at the start of the active profile)",
           "um"),
          ("relief_start_diameter_mm", "start of tip and root relief: diameter", "mm"),
          ("relief_start_roll_angle_deg", "start of tip and root relief: roll angle", "deg"),
          ("profile_crowning_um", "profile crowning C_alpha over L_alpha", "um"),
          ("profile_slope_um", "profile slope f_H_alpha,design over L_alpha", "um"),
          ("lead_crowning_um", "lead crowning C_beta over L_beta", "um"),
          ("lead_slope_um", "lead slope f_H_beta,design over L_beta", "um"),
          ("end_relief_um", "end relief C_I, C_II", "um"),
          ("tip_relief_n_um", "tip relief, normal to the flank", "um"),
          ("lead_crowning_n_um", "lead crowning, normal to the flank", "um"))


def sheet_markdown(sheet: FlankSheet, title: str) -> str:
    """The sheet as Markdown: amounts per flank, ranges, tolerances, conventions."""
    flanks = [f.flank for f in sheet.flanks]
    lines = [f"# Flank modification sheet: {title}", "",
             "Pinion modified on the flanks below; the mating gear is unmodified.", "",
             "| quantity | unit | " + " | ".join(flanks) + " |",
             "|---|---|" + "---|" * len(flanks)]
    for key, label, unit in FIELDS:
        vals = [getattr(f, key) for f in sheet.flanks]
        lines.append(f"| {label} | {unit} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
    t = sheet.tolerances_um
    r = sheet.ranges
    lines += ["", f"ISO 1328-1:2013 grade {sheet.grade} (pinion; transverse, um): "
              f"f_Halpha {t['f_Halpha']:.1f}, f_falpha {t['f_falpha']:.1f}, "
              f"F_alpha {t['F_alpha']:.1f}, f_Hbeta {t['f_Hbeta']:.1f}, "
              f"f_fbeta {t['f_fbeta']:.1f}, F_beta {t['F_beta']:.1f}.", "",
              f"Evaluation ranges: L_alpha roll length {r['L_alpha_roll_mm'][0]:.3f}.."
              f"{r['L_alpha_roll_mm'][1]:.3f} mm (active profile "
              f"{r['active_profile_roll_mm'][0]:.3f}..{r['active_profile_roll_mm'][1]:.3f} mm,"
              f" diameters {r['active_profile_diameter_mm'][0]:.3f}.."
              f"{r['active_profile_diameter_mm'][1]:.3f} mm); L_beta face "
              f"{r['L_beta_face_mm'][0]:.2f}..{r['L_beta_face_mm'][1]:.2f} mm of "
              f"{r['face_width_mm']:.2f} mm.", "", "Conventions:", ""]
    lines += [f"- {c}" for c in sheet.conventions]
    return "\n".join(lines) + "\n"


def csv_rows(geo, mod, mcfg, sheet: FlankSheet) -> list[tuple]:
    """Rows (m) of the relief CSV: topography grid, then the charts, per flank."""
    rb = geo.base_radius[0]
    rows = []
    for f in sheet.flanks:
        s, z, t = topography_grid(geo, mod, mcfg, f.flank)
        for i, si in enumerate(s):
            for j, zj in enumerate(z):
                rows.append(("topography", f.flank, si, si / rb, float(diameter_of_roll(geo, si)),
                             zj, t[i, j]))
        for c in sheet.profile_charts[f.flank]:
            rows += [("profile", f.flank, si, si / rb, float(diameter_of_roll(geo, si)), c.at,
                      v) for si, v in zip(c.position, c.relief_t)]
        for c in sheet.lead_charts[f.flank]:
            rows += [("lead", f.flank, c.at, c.at / rb, float(diameter_of_roll(geo, c.at)), zj,
                      v) for zj, v in zip(c.position, c.relief_t)]
    return rows


def _band(ax, pos, dev, evaluation, half):
    m = (pos >= evaluation[0] - 1e-12) & (pos <= evaluation[1] + 1e-12)
    p = to_mm(pos[m])
    ax.fill_betweenx(p, dev[m] - half, dev[m] + half, color="tab:green", alpha=0.18,
                     lw=0, label="tolerance band")
    for e in evaluation:
        ax.axhline(to_mm(e), color="0.5", lw=0.6, ls=":")


def draw_kchart(sheet: FlankSheet, path: Path) -> None:
    """The K-chart figure (module doc)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(sheet.flanks)
    fig, axes = plt.subplots(n, 6, figsize=(13, 4.2 * n), squeeze=False, sharey=False)
    tol = sheet.tolerances_um
    for row, f in enumerate(sheet.flanks):
        for k, c in enumerate(sheet.profile_charts[f.flank]):
            ax = axes[row, k]
            dev = -to_um(c.relief_t)
            _band(ax, c.position, dev, c.evaluation, tol["F_alpha"] / 2)
            ax.plot(dev, to_mm(c.position), "k-", lw=1.2, label="design")
            ax.set_title(f"{f.flank} profile\nz = {to_mm(c.at):+.1f} mm", fontsize=8)
            ax.set_xlabel("deviation (um)", fontsize=8)
            if k == 0:
                ax.set_ylabel("roll length (mm), tip up", fontsize=8)
        for k, c in enumerate(sheet.lead_charts[f.flank]):
            ax = axes[row, 3 + k]
            dev = -to_um(c.relief_t)
            _band(ax, c.position, dev, c.evaluation, tol["F_beta"] / 2)
            ax.plot(dev, to_mm(c.position), "k-", lw=1.2, label="design")
            ax.set_title(f"{f.flank} lead\nroll {to_mm(c.at):.2f} mm", fontsize=8)
            ax.set_xlabel("deviation (um)", fontsize=8)
            if k == 0:
                ax.set_ylabel("face position (mm)", fontsize=8)
        for ax in axes[row]:
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Profile and lead charts of the designed pinion flanks (deviation = "
                 f"-relief, plus material positive; band: design +- F/2, ISO 1328-1 grade "
                 f"{sheet.grade}; dotted: evaluation range)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_topography(geo, mod, mcfg, sheet: FlankSheet, path: Path) -> None:
    """Relief over roll angle × face width per flank."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(sheet.flanks)
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.2), squeeze=False)
    rb = geo.base_radius[0]
    for ax, f in zip(axes[0], sheet.flanks):
        s, z, t = topography_grid(geo, mod, mcfg, f.flank)
        cs = ax.contourf(to_mm(z), to_deg(s / rb), to_um(t), levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="relief (um, + = material removed)")
        ax.set_xlabel("face position (mm)")
        ax.set_ylabel("roll angle (deg)")
        ax.set_title(f"{f.flank} flank topography")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_sheet(geo, mod, mcfg, sheet: FlankSheet, out_dir: Path, title: str,
                figures: bool = True) -> dict[str, str]:
    """Write the sheet's files to ``out_dir`` (created); returns {kind: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"json": out / "sheet.json", "markdown": out / "sheet.md",
             "csv": out / "topography.csv"}
    files["json"].write_text(json.dumps({"title": title, **sheet.to_dict()}, indent=2) + "\n")
    files["markdown"].write_text(sheet_markdown(sheet, title))
    write_rows(files["csv"], csv_rows(geo, mod, mcfg, sheet),
               [f"design: {title}", f"grade: ISO 1328-1 {sheet.grade}",
                "mating gear: unmodified"])
    if figures:
        files["kchart"] = out / "kchart.png"
        files["topography_png"] = out / "topography.png"
        draw_kchart(sheet, files["kchart"])
        draw_topography(geo, mod, mcfg, sheet, files["topography_png"])
    return {k: str(v) for k, v in files.items()}
