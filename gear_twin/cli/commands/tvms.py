"""``gear-twin tvms``: time-varying mesh stiffness from the three-load fit (Eqs. 21-23).

Example::

    gear-twin tvms --loads 100:400:50 --json
    gear-twin tvms --loads 100,150,200,250,300,350,400 --fit-loads 100,250,400 \\
        --scheme scheme4 --definition tangent

LTCA at the three fit loads gives Z(P) = c1 + c2 P + c3 P^(2/3) per mesh position
(P = normal force, N); the stiffness at every requested load is evaluated from it and
compared with a direct LTCA at that load (``fit_error``; zero at the fit loads by
construction).
"""
from __future__ import annotations

import argparse
import time

from gear_twin.cli.main import emit
from gear_twin.cli.options import (
    add_grid_arguments,
    add_misalignment_args,
    add_modification_arguments,
    config_with_misalignment_args,
    integer_in,
    number_list,
    resolve_modification,
    with_lead_slope,
)
from gear_twin.errors import GearTwinError
from gear_twin.units import to_um

HELP = "time-varying mesh stiffness from the three-load LTCA fit (Eqs. 21-23)"
#: a requested load this close to a fit load (N m) is that fit load
SAME_LOAD_NM = 1e-9


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--loads", metavar="LIST", default="100:400:50",
                        help="pinion torques N m: a,b,c or start:stop:step "
                             "(default 100:400:50)")
    parser.add_argument("--fit-loads", metavar="LIST", default=None,
                        help="the three loads of the fit, N m (default: ltca.fit_loads_Nm)")
    parser.add_argument("--definition", choices=("secant", "tangent"), default=None,
                        help="secant K = P/Z (Eq. 21, default: ltca.stiffness_definition) "
                             "or tangent dP/dZ")
    parser.add_argument("--harmonics", type=int, default=8, metavar="H",
                        help="Fourier harmonics to print per load (default 8)")
    add_modification_arguments(parser)
    add_misalignment_args(parser, design=True)
    add_grid_arguments(parser)
    parser.add_argument("--no-check", action="store_true",
                        help="skip the direct LTCA at the requested loads (no fit error)")


def _table(d: dict) -> str:
    lines = [
        f"modification ({d['modification_source']}): a = {d['a']:.6g} 1/mm, "
        f"b = {d['b']:.6g} 1/{d['axial_length_unit']}",
        f"fit loads {d['fit_loads_Nm']} N m, {d['definition']} stiffness, "
        f"{d['positions']} positions x {d['points_per_line']} cells per line",
        "",
        f"{'load (N m)':>10} {'mean (N/m)':>12} {'ptp (N/m)':>12} {'max err':>8} "
        f"{'mean err':>9} {'ptp err':>8}",
    ]
    for r in d["per_load"]:
        e = r.get("fit_error") or {}
        fmt = (lambda k: f"{100 * e[k]:7.3f}%" if k in e else f"{'-':>8}")
        lines.append(f"{r['torque_Nm']:10.1f} {r['mesh_stiffness_mean_N_per_m']:12.4e} "
                     f"{r['mesh_stiffness_ptp_N_per_m']:12.4e} {fmt('max_rel_error')} "
                     f" {fmt('mean_rel_error')} {fmt('ptp_rel_error')}")
    lines.append(f"max fit error over the checked loads: "
                 f"{100 * d['max_fit_error']:.3f} %" if d["max_fit_error"] is not None
                 else "fit error not checked (--no-check)")
    lines.append(f"elapsed {d['elapsed_s']:.3f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from gear_twin.config import MIN_FIT_LOAD_NM, fit_loads_problem, load_config
    from gear_twin.core import GearPair, checked
    from gear_twin.core.contact import fit, fit_error
    t0 = time.perf_counter()
    loads = number_list("--loads", args.loads)
    cfg = config_with_misalignment_args(args, checked(load_config(args.config)))
    pair = GearPair(cfg)
    fit_loads = number_list("--fit-loads", args.fit_loads) if args.fit_loads \
        else list(cfg.ltca.fit_loads)
    if len(fit_loads) != 3 or len(set(fit_loads)) != 3:
        raise GearTwinError(f"--fit-loads = {args.fit_loads!r}: needs three different "
                            f"loads")
    if min(fit_loads) < MIN_FIT_LOAD_NM:
        raise GearTwinError(f"--fit-loads = {args.fit_loads!r}: every load must be >= "
                            f"{MIN_FIT_LOAD_NM:g} N m (the bound of ltca.fit_loads_Nm)")
    why = fit_loads_problem(fit_loads)
    if why:
        raise GearTwinError(f"--fit-loads = {args.fit_loads!r}: {why}")
    harmonics = integer_in("--harmonics", args.harmonics, 8, 0, 512)
    positions = integer_in("--positions", args.positions,
                           cfg.ltca.positions_per_mesh_cycle, 8, 512)
    points = integer_in("--points", args.points, cfg.ltca.points_per_contact_line, 4, 200)
    definition = args.definition or cfg.ltca.stiffness_definition
    mod, source = resolve_modification(args, pair)
    mod = with_lead_slope(args, mod)
    pair = pair.with_discretisation(positions, points)
    model = fit(pair.ltca(mod, sorted(fit_loads)), definition)
    checks = {}
    if not args.no_check:
        # the secant fit is exact at the fit loads; the tangent (a derivative) is not
        others = [t for t in loads if definition == "tangent"
                  or min(abs(t - f) for f in fit_loads) > SAME_LOAD_NM]
        if others:
            for e in fit_error(model, pair.compliance, pair.gaps(mod), others, definition):
                e.pop("ltca")
                checks[e["torque_Nm"]] = e
    per_load = []
    for t in loads:
        s = model.summary(t, definition)
        fc = model.fourier(t, harmonics, definition)
        entry = {
            "torque_Nm": t,
            "is_fit_load": any(abs(t - f) <= SAME_LOAD_NM for f in fit_loads),
            "mesh_stiffness_mean_N_per_m": s["mesh_stiffness_mean_N_per_m"],
            "mesh_stiffness_ptp_N_per_m": s["mesh_stiffness_ptp_N_per_m"],
            "mesh_stiffness_N_per_m": s["mesh_stiffness_N_per_m"],
            "deflection_um": (to_um(model.deflection(t))).tolist(),
            "fourier_abs_N_per_m": abs(fc).tolist(),
            "fourier_phase_rad": np.angle(fc).tolist(),
        }
        if t in checks:
            entry["fit_error"] = {k: v for k, v in checks[t].items() if k != "torque_Nm"}
        elif entry["is_fit_load"] and definition == "secant":
            entry["fit_error"] = {"max_rel_error": 0.0, "mean_rel_error": 0.0,
                                  "ptp_rel_error": 0.0, "note": "fit load (exact)"}
        per_load.append(entry)
    errs = [c["max_rel_error"] for c in checks.values()]
    data = {
        "config": cfg.source,
        "modification_source": source,
        "a": mod.a, "b": mod.b, "axial_length_unit": cfg.modification.axial_length_unit,
        **pair.to_physical(mod).as_um(),
        "misalignment": pair.misalignment.to_dict(),
        "positions": positions, "points_per_line": points,
        "fit_loads_Nm": sorted(fit_loads),
        "definition": definition,
        "P_unit": "normal force N (P = T / (r_b1 cos beta_b))",
        "coefficients": {"c1_m": model.coefficients[:, 0],
                         "c2_m_per_N": model.coefficients[:, 1],
                         "c3_m_per_N2_3": model.coefficients[:, 2]},
        "phases": model.phases,
        "per_load": per_load,
        "max_fit_error": max(errs) if errs else (None if args.no_check else 0.0),
        "elapsed_s": time.perf_counter() - t0,
    }
    emit(args, data, _table(data), finite=f"--loads {args.loads}")
    return 0
