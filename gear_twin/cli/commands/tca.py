"""``gear-twin tca``: unloaded TCA (geometric transmission error, contact path).

The modification is given one of three ways (default: unmodified):

* ``--a A --b B``: the paper's coefficients (a in 1/mm, b in 1/axial unit of the config);
* ``--tip-relief-um R --crown-um C``: physical amounts (converted with
  :func:`gear_twin.core.flank.physical.from_physical`);
* ``--scheme NAME``: a Table 3 scheme of the config (``unmodified`` too).

Example::

    gear-twin tca --scheme scheme4 --json
    gear-twin tca --tip-relief-um 20 --crown-um 8 --positions 96
"""
from __future__ import annotations

import argparse

from gear_twin.cli.main import emit
from gear_twin.cli.options import (
    add_grid_arguments,
    add_modification_arguments,
    integer_in,
    resolve_modification,
)
from gear_twin.units import to_um

HELP = "unloaded tooth contact analysis: geometric transmission error and contact path"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_modification_arguments(parser)
    add_grid_arguments(parser)
    parser.add_argument("--flank", choices=("drive", "coast"), default="drive",
                        help="pinion flank in contact (default drive)")


def _table(d: dict) -> str:
    lines = [
        f"modification ({d['modification_source']}): a = {d['a']:.6g} 1/mm, "
        f"b = {d['b']:.6g} 1/{d['axial_length_unit']}",
        f"  tip relief {d['tip_relief_um']:.2f} um, root relief {d['root_relief_um']:.2f} um,"
        f" crown {d['crown_um']:.2f} um",
        f"flank {d['flank']}, {d['positions']} positions per mesh cycle, "
        f"{d['points_per_line']} cells per contact line",
        f"geometric TE peak-to-peak: {d['te_ptp_arcsec']:.4f} arcsec "
        f"(grid cells only: {d['te_cells_ptp_arcsec']:.4f})",
        "",
        f"{'phase':>7} {'TE (arcsec)':>12} {'approach (um)':>14} {'pairs':>6} "
        f"{'roll (mm)':>10} {'radius (mm)':>12} {'face (mm)':>10}",
    ]
    cp = d["contact_path"]
    by_phase: dict = {}
    for i, inside in enumerate(cp["in_contact"]):
        if inside:
            by_phase.setdefault(cp["position"][i], []).append(i)
    step = max(1, len(d["phases"]) // 48)
    for k in range(0, len(d["phases"]), step):
        pts = by_phase.get(k, [])
        first = pts[0] if pts else None
        roll = f"{cp['roll_mm'][first]:10.3f}" if first is not None else f"{'-':>10}"
        rad = f"{cp['radius_mm'][first]:12.3f}" if first is not None else f"{'-':>12}"
        face = f"{cp['face_mm'][first]:10.3f}" if first is not None else f"{'-':>10}"
        lines.append(f"{d['phases'][k]:7.4f} {d['te_arcsec'][k]:12.4f} "
                     f"{d['approach_um'][k]:14.4f} {len(pts):6d} {roll} {rad} {face}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from gear_twin.config import load_config
    from gear_twin.core import GearPair, checked
    from gear_twin.core.flank import run_tca
    cfg = checked(load_config(args.config))
    pair = GearPair(cfg)
    positions = integer_in("--positions", args.positions, cfg.ltca.positions_per_mesh_cycle,
                           4, 4096)
    points = integer_in("--points", args.points, cfg.ltca.points_per_contact_line, 2, 1000)
    mod, source = resolve_modification(args, pair)
    phys = pair.to_physical(mod)
    res = run_tca(pair.geo, mod, cfg.modification, positions, points, args.flank)
    path = res.contact_path()
    data = {
        "config": cfg.source,
        "modification_source": source,
        "a": mod.a, "b": mod.b, "axial_length_unit": cfg.modification.axial_length_unit,
        **phys.as_um(),
        "flank": args.flank,
        "positions": positions, "points_per_line": points,
        "te_ptp_arcsec": res.te_ptp_arcsec,
        "te_arcsec": res.te_arcsec,
        "te_cells_ptp_arcsec": float(np.ptp(res.te_cells_arcsec)),
        "te_cells_arcsec": res.te_cells_arcsec,
        "approach_um": to_um(res.approach),
        "phases": res.phases,
        "contact_path": {
            "tooth_cycle": path["tooth_cycle"],
            "position": path["position"],
            "pair": path["pair"],
            "roll_mm": path["roll"] * 1e3,
            "radius_mm": path["radius"] * 1e3,
            "face_mm": path["face"] * 1e3,
            "gap_um": to_um(path["gap"]),
            "in_contact": path["in_contact"],
        },
        "te_sign": "positive = gear lags its ideal position (Eq. 36 delta = -TE)",
    }
    emit(args, data, _table(data), finite="the modification and grid")
    return 0
