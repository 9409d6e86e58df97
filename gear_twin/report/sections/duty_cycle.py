"""Section 17, the duty cycle (no counterpart in the paper: it uses seven loads at one
speed): the config's vehicle on its speed trace (default WLTC class 3b) as a torque x
speed histogram, the Eq. 34 objective over that map for the unmodified pair, the paper's
schemes, our full-range optimum and a GA over the map (population × generations
``DUTY_GA`` = 16 × 10, so that the demo's report stays short;
``gear-twin duty-cycle --optimize`` runs the config's 40 × 40; token GA in quick mode), the
X of the full-range and duty-cycle designs over the torque x speed plane as heat maps
(:mod:`gear_twin.core.duty`, :mod:`gear_twin.core.optimize.duty_cycle`). Quick mode draws
the heat map of the full-range design only."""
from __future__ import annotations

import os

from gear_twin.core.flank import Modification
from gear_twin.core.optimize import (Evaluator, duty_context, duty_cycle_map, duty_cycle_points,
                                     duty_objective, evaluate_duty_cycle, finer_map, map_grid,
                                     optimize_duty_cycle, x_map)
from gear_twin.errors import GearTwinError
from gear_twin.report.html import figure_html, html_table
from gear_twin.report.map_figures import duty_histogram_figure, x_heatmap_figure
from gear_twin.report.paper_tables import QUICK_GA
from gear_twin.report.sections.modes import full_range_design
from gear_twin.units import KM, to_um

#: (population, generations) of the report's GA over the duty map (full mode)
DUTY_GA = (16, 10)


def add_section(b, pool_workers: int = 2) -> None:
    """Histogram, objective table, duty GA and the heat maps."""
    title = "17. Duty cycle: the torque × speed map"
    try:
        op = duty_cycle_points(b.cfg)
        dm = duty_cycle_map(b.cfg, points=op)
    except GearTwinError as exc:
        b.skip("duty", title, str(exc))
        return
    dctx = duty_context(b.ctx, dm)
    names = ["unmodified"] + [n for n in b.schemes if n != "unmodified"]
    full = full_range_design(b)
    fine = finer_map(b.cfg, dm, op)
    fctx = duty_context(b.ctx, fine)
    rows, objective = [], {}

    def row(label, mod, with_u: bool):
        if not with_u:
            ev = evaluate_duty_cycle(dctx, mod)
            rows.append([label, ev.objective, "–", "–", "–"])
            return {"objective_m_s2": ev.objective}
        d = duty_objective(dctx, mod, fine, fctx)
        rows.append([label, d.objective, d.uncertainty, d.direct_ltca, d.binning_error])
        return d.to_dict()

    for n in names:       # quick mode: the uncertainty of the full-range design only
        objective[n] = row(b.schemes[n].label, b.pair.modification(b.schemes[n]),
                           not b.quick or n == full)
    pop, gens = QUICK_GA if b.quick else DUTY_GA
    backend = "serial" if b.quick else "pool"
    with Evaluator(dctx, backend=backend, workers=None if b.quick else
                   min(pool_workers, os.cpu_count() or 1)) as ev:
        res = optimize_duty_cycle(dctx, evaluator=ev, population=pop, generations=gens,
                                  progress=False)
    best = res.best
    objective["duty_ga"] = row(
        f"GA over the map (population {res.population}, {res.generations} generations): "
        f"tip {to_um(best.physical.tip_relief):.1f} µm, crown "
        f"{to_um(best.physical.crown):.1f} µm", Modification(best.a, best.b), not b.quick)
    hist = b.save(duty_histogram_figure(dm, f"Duty cycle {op.trace.name}"), "duty_histogram")
    T, n = map_grid(dm, b.cfg.vehicle)
    maps = {full: x_map(dctx, b.pair.modification(b.schemes[full]), T, n, b.cfg.vehicle)}
    if not b.quick:
        maps["duty_ga"] = x_map(dctx, Modification(best.a, best.b), T, n, b.cfg.vehicle)
    labels = {full: b.schemes[full].label, "duty_ga": "GA optimum over the duty cycle"}
    figs = [b.save(x_heatmap_figure(xm, dm, f"X over torque × speed: {labels[k]}"),
                   f"duty_xmap_{k}") for k, xm in maps.items()]
    tr = op.trace
    b.numbers["duty_cycle"] = {"operating_points": op.to_dict(), "map": dm.to_dict(),
                               "fit_loads_Nm": list(dctx.cfg.ltca.fit_loads),
                               "objective_m_s2": objective, "ga": res.to_dict(),
                               "x_maps": {k: xm.to_dict() for k, xm in maps.items()}}
    b.add("duty", title,
          f"<p>Trace {tr.name}: {tr.duration_s:g} s, {tr.distance_m / KM:.3f} km; "
          f"pinion torque up to {op.torque_Nm.max():.1f} N·m, speed up to "
          f"{op.speed_rpm.max():.0f} rpm. {len(dm.conditions)} working conditions (bins "
          f"with at least {dm.min_weight:g} of the drive time, {dm.kept_share:.1%} of it); "
          f"braking {dm.time_share['braking']:.1%} and standstill "
          f"{dm.time_share['standstill']:.1%} of the time are not on the drive flank. "
          f"TVMS fitted at {', '.join(f'{x:.1f}' for x in dctx.cfg.ltca.fit_loads)} N·m "
          f"(the map's range).</p>" +
          figure_html(hist, "Share of the drive time per torque × speed bin; dots: the "
                            "working conditions of Eq. 34.") +
          html_table(["design", "Eq. 34 over the duty cycle (m/s²)", "± u (m/s²)",
                      "with a direct LTCA per torque (m/s²)",
                      "half-width bins − default (m/s²)"], rows, 4) +
          "<p>u = sqrt(δ_fit² + δ_bin²): δ_fit the objective minus its value with a direct "
          "LTCA at every condition torque (no three-load fit), δ_bin the change with "
          "half-width torque and speed bins.</p>" +
          "".join(figure_html(f, f"X of {labels[k]} over the duty cycle's torque × speed "
                                 f"plane (blank: beyond the motor's power); circles: the "
                                 f"duty-cycle conditions, area ∝ weight.")
                  for f, k in zip(figs, maps)))
