"""``gear-twin sheet``: the flank-modification sheet of a design, and a measured flank back in.

The design is given like ``gear-twin tca`` (``--a/--b``, ``--tip-relief-um/--crown-um``,
``--scheme``; ``--lead-slope-um``), or with ``--design FILE``: the JSON of ``gear-twin
optimize --json`` (its ``best``: a, b, lead slope). Writes to ``--out DIR`` the sheet in
ISO 21771 / VDI 2607 terms (tip / root relief with their start, profile and lead crowning,
lead slope, end relief) for both pinion flanks, the profile and lead charts with the ISO
1328-1 tolerance band of ``tolerance.iso1328_grade`` (``kchart.png``), the topography
(``topography.png``, ``topography.csv``), ``sheet.md`` and ``sheet.json``
(:mod:`gear_twin.report.flank_sheet`).

With ``--measured CSV`` (the layout of ``topography.csv``: a topography grid, or a profile
and a lead trace) the design is also evaluated as measured: the LTCA and the Eq. 34
objective with the measured flank as the gap (:mod:`gear_twin.core.optimize.measured`),
printed beside the design's own. Example::

    gear-twin sheet --scheme scheme4 --out reports/sheet
    gear-twin sheet --tip-relief-um 5 --crown-um 30 --out /tmp/s --measured ground.csv
"""
from __future__ import annotations

import argparse
import json
import math
import os
import stat

from gear_twin.cli.main import emit
from gear_twin.cli.options import (
    add_misalignment_args,
    add_modification_arguments,
    resolve_modification,
    with_lead_slope,
)
from gear_twin.core.flank import Modification
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um, to_mm

HELP = "flank-modification sheet (ISO 21771 terms, K-charts, topography CSV); --measured"
#: largest --design JSON read (bytes)
MAX_DESIGN_BYTES = 1 << 20


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_modification_arguments(parser)
    add_misalignment_args(parser, design=True)
    parser.add_argument("--design", metavar="FILE", default=None,
                        help="the JSON of `gear-twin optimize --json` (its best design)")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument("--measured", metavar="CSV", default=None,
                        help="a measured topography or profile + lead chart (the layout of "
                             "topography.csv): evaluate the design as measured")
    parser.add_argument("--flank", choices=("drive", "coast"), default="drive",
                        help="flank of --measured (default drive)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def design_from_json(path: str) -> Modification:
    """The ``best`` design of an ``optimize --json`` file (one-line errors name --design)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise GearTwinError(f"--design = {path}: cannot be read ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise GearTwinError(f"--design = {path}: not a regular file")
        raw = fh.read(MAX_DESIGN_BYTES + 1)
    if len(raw) > MAX_DESIGN_BYTES:
        raise GearTwinError(f"--design = {path}: more than {MAX_DESIGN_BYTES} bytes")
    try:
        data = json.loads(raw)
    except (ValueError, RecursionError):
        raise GearTwinError(f"--design = {path}: not JSON (or nested too deep)") from None
    best = data.get("best") if isinstance(data, dict) else None
    if not isinstance(best, dict) or "a" not in best or "b" not in best:
        raise GearTwinError(f"--design = {path}: no 'best' with 'a' and 'b' (the output of "
                            f"`gear-twin optimize --json`)")
    vals = [best["a"], best["b"], best.get("lead_slope_um", 0.0) or 0.0]
    for key, v in zip(("best.a", "best.b", "best.lead_slope_um"), vals):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise GearTwinError(f"--design = {path}: {key} = {v!r}: must be a finite number")
    return Modification(float(vals[0]), float(vals[1]), from_um(float(vals[2])))


def _table(d: dict) -> str:
    lines = [f"flank modification sheet: {d['title']}  (ISO 1328-1 grade {d['grade']}; "
             f"transverse values, um)", f"{'':34}" + "".join(f"{f['flank']:>10}"
                                                             for f in d["flanks"])]
    for key, label in (("tip_relief_um", "tip relief C_alpha,a"),
                       ("root_relief_um", "root relief C_alpha,f"),
                       ("relief_start_diameter_mm", "relief start diameter (mm)"),
                       ("profile_crowning_um", "profile crowning C_alpha"),
                       ("lead_crowning_um", "lead crowning C_beta"),
                       ("lead_slope_um", "lead slope f_H_beta"),
                       ("end_relief_um", "end relief")):
        lines.append(f"{label:34}" + "".join(f"{f[key]:>10.2f}" for f in d["flanks"]))
    t = d["tolerances_um"]
    lines.append(f"tolerances: F_alpha {t['F_alpha']:.1f}, f_Halpha {t['f_Halpha']:.1f}, "
                 f"F_beta {t['F_beta']:.1f}, f_Hbeta {t['f_Hbeta']:.1f} um; mating gear "
                 f"unmodified")
    m = d.get("as_measured")
    if m:
        lines.append(f"as measured ({m['source']}): Eq. 34 objective {m['measured_m_s2']:.3f} "
                     f"m/s2 vs design {m['design_m_s2']:.3f} m/s2 ({100 * m['change']:+.2f} %);"
                     f" {100 * m['extrapolated_share']:.1f} % of the active flank "
                     f"extrapolated from the measured range")
    lines.append("files: " + ", ".join(d["files"].values()))
    return "\n".join(lines)


def _measured(args, pair, mod) -> dict:
    from gear_twin.core.flank import lead_evaluation_range, profile_evaluation_range
    from gear_twin.core.optimize import EvaluationContext, evaluate_as_measured
    from gear_twin.io import read_relief_csv, topography_from_table
    geo = pair.geo
    topo = topography_from_table(read_relief_csv(args.measured), args.flank,
                                 math.cos(geo.base_helix_angle))
    s_sap, s_tip = geo.path_of_contact
    b, m = geo.face_width[0], geo.normal_module
    miss = topo.covers(profile_evaluation_range(s_sap, s_tip),
                       lead_evaluation_range(b, m))
    if miss:
        raise GearTwinError(f"--measured = {args.measured}: {miss}")
    if topo.roll[0] < s_sap - m or topo.roll[-1] > s_tip + m or topo.face[0] < -b / 2 - m \
            or topo.face[-1] > b / 2 + m:
        raise GearTwinError(f"--measured = {args.measured}: roll_length_mm / face_mm reach "
                            f"beyond the pinion flank (active roll {to_mm(s_sap):.3f}.."
                            f"{to_mm(s_tip):.3f} mm, face +-{to_mm(b / 2):.2f} mm, one module "
                            f"of slack)")
    res = evaluate_as_measured(mod, EvaluationContext.from_config(pair.cfg, pair=pair), topo)
    return {"source": topo.source, "flank": args.flank, "design_m_s2": res.design.objective,
            "measured_m_s2": res.measured.objective, "change": res.change,
            "extrapolated_share": res.extrapolated,
            "per_condition_design_m_s2": list(res.design.per_condition_rms),
            "per_condition_measured_m_s2": list(res.measured.per_condition_rms),
            "max_measured_relief_um": topo.max_relief_um()}


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import GearPair, checked
    from gear_twin.core.flank import flank_sheet
    from gear_twin.report import write_sheet
    cfg = checked(load_config(args.config))
    pair = GearPair(cfg)
    if args.design is not None:
        if any(getattr(args, k) is not None for k in ("a", "b", "tip_relief_um", "crown_um",
                                                      "scheme")):
            raise GearTwinError("--design and a modification option: give the design one "
                                "way only")
        mod, title = design_from_json(args.design), f"design of {args.design}"
    else:
        mod, title = resolve_modification(args, pair)
    mod = with_lead_slope(args, mod)
    sheet = flank_sheet(pair.geo, mod, cfg.modification, cfg.tolerance.iso1328_grade)
    files = write_sheet(pair.geo, mod, cfg.modification, sheet, args.out, title,
                        figures=not args.no_figures)
    data = {"title": title, **sheet.to_dict(), "files": files}
    if args.measured is not None:
        data["as_measured"] = _measured(args, pair, mod)
    emit(args, data, _table(data), finite="gear-twin sheet")
    return 0


__all__ = ["add_arguments", "design_from_json", "run"]
