"""``gear-twin ltca``: loaded tooth contact analysis at one pinion torque.

Example::

    gear-twin ltca --torque 100 --scheme scheme1 --json
    gear-twin ltca --torque 382 --positions 96 --points 32
    gear-twin ltca --torque 250 --tip-relief-um 20 --crown-um 8
    gear-twin ltca --torque 400 --f-ma-um 20 --lead-slope-um -20 --json

Prints the loaded transmission error (arcsec of the gear and µm along the transverse line
of action), the mesh stiffness K = F_n / Z (N/m, normal direction) with the ISO 6336-1
comparison, the maximum Hertz pressure, the load share per tooth pair and the edge / tip
contact flags; with misalignment (``--f-ma-um``, ``--f-hb-um``, ``--shaft-deflection``) and
a lead slope correction (``--lead-slope-um``) the gaps carry the lead term of
:mod:`gear_twin.core.contact.misalignment`. Always: the load distribution along the face
(``face_load``), the face load factor K_Hβ = max / mean line load against ISO 6336-1
method C (``khb_iso``, :mod:`gear_twin.core.contact.iso_khb`) and the contact pattern (largest
Hertz pressure per roll x face bin). Units are in the key names.
"""
from __future__ import annotations

import argparse
import math
import time

from gear_twin.cli.main import emit
from gear_twin.cli.options import (
    add_grid_arguments,
    add_misalignment_args,
    add_modification_arguments,
    config_with_misalignment_args,
    integer_in,
    positive_number,
    resolve_modification,
    with_lead_slope,
)
from gear_twin.units import to_um

#: the core's quantities -> this command's options (the TVMS fit names the torque)
QUANTITY_OPTIONS = {"torque": "--torque"}
HELP = "loaded tooth contact analysis at one torque (LTE, mesh stiffness, load share)"
#: the largest --torque accepted (N m)
MAX_TORQUE_NM = 1e6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--torque", type=float, required=True, metavar="NM",
                        help="pinion torque (N m), > 0")
    add_modification_arguments(parser)
    add_misalignment_args(parser, design=True)
    add_grid_arguments(parser)


def _table(d: dict) -> str:
    lines = [
        f"modification ({d['modification_source']}): a = {d['a']:.6g} 1/mm, "
        f"b = {d['b']:.6g} 1/{d['axial_length_unit']}",
        f"torque {d['torque_Nm']:g} N m -> normal force {d['normal_force_N']:.1f} N; "
        f"{d['positions']} positions x {d['points_per_line']} cells per line",
        f"LTE peak-to-peak {d['lte_ptp_arcsec']:.3f} arcsec ({d['lte_ptp_um']:.3f} um "
        f"along the transverse LOA), mean {d['lte_mean_arcsec']:.3f} arcsec",
        f"mesh stiffness (normal) mean {d['mesh_stiffness_mean_N_per_m']:.4e} N/m, "
        f"peak-to-peak {d['mesh_stiffness_ptp_N_per_m']:.4e} N/m",
        f"  transverse mean {d['mesh_stiffness_transverse_mean_N_per_m']:.4e} N/m vs "
        f"ISO 6336-1 c_gamma_alpha*b {d['iso6336_c_gamma_alpha_b_N_per_m']:.4e} N/m "
        f"(ratio {d['ratio_to_iso6336']:.3f})",
        f"max contact pressure {d['max_contact_pressure_MPa']:.0f} MPa; edge contact "
        f"{d['edge_contact']}; tip contact {d['tip_contact']} (pinion tip "
        f"{d['tip_contact_pinion']}, gear tip {d['tip_contact_gear']})",
        f"misalignment f_ma {d['misalignment']['f_ma_um']:g} um, f_Hb "
        f"{d['misalignment']['f_hb_um']:g} um, lead slope correction "
        f"{d['lead_slope_um']:g} um: K_Hbeta {d['khb']:.3f} (ISO 6336-1 method C "
        f"{d['khb_iso']['khb_iso']:.3f}, no running-in "
        f"{d['khb_iso']['khb_iso_no_running_in']:.3f}); peak line load at z = "
        f"{d['face_load']['peak_face_mm']:.1f} mm",
        f"elapsed {d['elapsed_s']:.3f} s",
        "",
        f"{'phase':>7} {'LTE (arcsec)':>13} {'K (N/m)':>12}  load share per pair "
        f"{d['load_share']['pair_ids']}",
    ]
    step = max(1, len(d["phases"]) // 48)
    for k in range(0, len(d["phases"]), step):
        share = " ".join(f"{x:5.3f}" for x in d["load_share"]["share"][k])
        lines.append(f"{d['phases'][k]:7.4f} {d['lte_arcsec'][k]:13.4f} "
                     f"{d['mesh_stiffness_N_per_m'][k]:12.4e}  {share}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from gear_twin.config import load_config
    from gear_twin.core import GearPair, checked
    from gear_twin.core.contact import contact_pattern, iso_khb_method_c
    t0 = time.perf_counter()
    torque = positive_number("--torque", args.torque, MAX_TORQUE_NM, "N m")
    cfg = config_with_misalignment_args(args, checked(load_config(args.config)))
    pair = GearPair(cfg)
    geo = pair.geo
    positions = integer_in("--positions", args.positions,
                           cfg.ltca.positions_per_mesh_cycle, 8, 512)
    points = integer_in("--points", args.points, cfg.ltca.points_per_contact_line, 4, 200)
    mod, source = resolve_modification(args, pair)
    mod = with_lead_slope(args, mod)
    pair = pair.with_discretisation(positions, points)
    with np.errstate(all="ignore"):   # a non-finite result is refused by emit
        res = pair.ltca(mod, [torque])[0]
    elapsed = time.perf_counter() - t0
    cb2 = math.cos(geo.base_helix_angle) ** 2
    iso = geo.iso6336().mesh_stiffness_alpha * geo.common_face_width * 1e9   # N/m
    s = res.summary()
    data = {
        "config": cfg.source,
        "modification_source": source,
        "a": mod.a, "b": mod.b, "axial_length_unit": cfg.modification.axial_length_unit,
        **pair.to_physical(mod).as_um(),
        "positions": positions, "points_per_line": points,
        **{k: v for k, v in s.items() if k != "kkt"},
        "phases": res.phases,
        "lte_arcsec": res.lte_arcsec,
        "lte_um": res.lte_um,
        "mesh_stiffness_N_per_m": res.stiffness,
        "mesh_stiffness_transverse_mean_N_per_m": float(res.stiffness.mean() * cb2),
        "iso6336_c_gamma_alpha_b_N_per_m": iso,
        "ratio_to_iso6336": float(res.stiffness.mean() * cb2 / iso),
        "load_share": {"pair_ids": res.pair_ids, "share": res.load_share},
        "kkt": s["kkt"],
        "misalignment": pair.misalignment.to_dict(),
        "lead_slope_total_um": to_um(pair.misalignment.slope(torque, mod.lead_slope)),
        "face_load": res.face_load.to_dict(),
        # ISO method C on the same slope: the shafts' tilt under load as f_sh (x 1.33 B1)
        "khb_iso": iso_khb_method_c(geo, torque, f_ma=pair.misalignment.slope(
            torque, mod.lead_slope) - pair.misalignment.shaft_per_Nm * torque,
            f_sh=pair.misalignment.shaft_per_Nm * torque).to_dict(),
        "contact_pattern": contact_pattern(res, pair.compliance),
        "elapsed_s": elapsed,
        "notes": {
            "lte": "normal approach Z; arcsec of the gear = Z / (r_b2 cos beta_b); "
                   "positive = gear lags",
            "stiffness": "K = F_n / Z (normal direction, Eq. 21 with P = F_n); transverse "
                         "= K cos^2(beta_b), the direction of ISO 6336-1 c_gamma_alpha",
        },
    }
    emit(args, data, _table(data), finite=f"--torque {torque:g}")
    return 0
