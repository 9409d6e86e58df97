"""``gear-twin fe-compliance``: the FE tooth compliance's cache — status, or ``--build``.

Example::

    gear-twin fe-compliance                 # cache status of both gears
    gear-twin fe-compliance --build         # build what is missing or stale (progress)
    gear-twin fe-compliance --build --force --refine 1.4 --cache /tmp/fe
    gear-twin fe-compliance --calibrate     # fit the slice parameters to the FE (builds it)

The influence matrices (docs/fe-compliance.md) are built once per geometry and FE
settings (section ``fe_mesh``) and kept in the cache folder (``--cache``, else
$GEAR_TWIN_CACHE, $XDG_CACHE_HOME/gear_twin or ~/.cache/gear_twin). After a build the
command compares the TVMS mean (unmodified, ``ltca.fit_loads_Nm``' middle load) of the FE
and the slice compliance. ``ltca.compliance: fe`` makes every LTCA use it.
``--calibrate`` fits the slice model's four free parameters (section
``slice_compliance``) to the FE TVMS of the config's pair
(:func:`gear_twin.core.slice_calibration.calibrate`) and prints them as a
``slice_compliance:`` block to paste into the config.
"""
from __future__ import annotations

import argparse
import dataclasses

from gear_twin.cli import checks
from gear_twin.cli.main import emit
from gear_twin.runtime.progress import progress

HELP = "FE tooth compliance (gmsh + scikit-fem): cache status, or --build it"
#: the core's quantity -> this command's option (one-line errors name the option)
QUANTITY_OPTIONS = {"refine": "--refine"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--build", action="store_true",
                        help="build the influence matrices that are missing or stale")
    parser.add_argument("--force", action="store_true",
                        help="with --build: rebuild even a valid cache file")
    parser.add_argument("--calibrate", action="store_true",
                        help="fit the slice_compliance parameters to the FE TVMS "
                             "(builds the FE if needed) and print them as config YAML")
    parser.add_argument("--refine", type=float, default=1.0, metavar="F",
                        help="divide the fe_mesh element sizes by F (default 1)")
    parser.add_argument("--cache", metavar="DIR", default=None,
                        help="cache folder (default $GEAR_TWIN_CACHE, "
                             "$XDG_CACHE_HOME/gear_twin or ~/.cache/gear_twin)")


def _table(d: dict) -> str:
    lines = [f"FE settings: {d['settings']}  refine {d['refine']:g}"]
    for g in d["gears"]:
        extra = ""
        if "n_dofs" in g:
            extra = (f", {int(g['n_dofs'])} dofs, {g['build_s']:.1f} s build, "
                     f"asymmetry {g['asymmetry']:.3f}, clipped {g['clipped']:.1e}, "
                     f"neighbour tooth {g['neighbour']:.3f}")
        lines.append(f"gear {g['gear']}: {g['status']} {g['path']}{extra}")
        if g.get("cause"):
            lines.append(f"  cause: {g['cause']}")
    if "tvms" in d:
        t = d["tvms"]
        lines.append(f"TVMS mean at {t['torque_Nm']:g} N m (unmodified): FE "
                     f"{t['fe_N_per_m']:.4g} N/m, slice {t['slice_N_per_m']:.4g} N/m "
                     f"(FE / slice {t['ratio']:.3f})")
    if "calibration" in d:
        c = d["calibration"]
        lines.append(f"slice calibration to the FE TVMS (mean and |h1..h8| at "
                     f"{', '.join(f'{t:g}' for t in c['loads_Nm'])} N m, unmodified; "
                     f"harmonics weighed by amplitude): rms residual "
                     f"{c['rms_before']:.3f} uncalibrated, {c['rms_config']:.3f} with this "
                     f"config, {c['rms_after']:.3f} fitted ({c['evaluations']} evaluations)")
        for name, e in c["errors"].items():
            lines.append(f"  {name}: rms error of the mean {e['mean_rms']:.2%}, of h1-h8 "
                         f"{e['harmonics_rms']:.2%} of the FE ripple, ripple / FE "
                         + " ".join(f"{r:.2f}" for r in e["ripple_ratio"]))
        lines.append("slice_compliance:")
        lines.append(f"  section: {c['section']}")
        for key, v in c["fitted"].items():
            bound = "  (at its bound)" if key in c["at_bound"] else ""
            lines.append(f"  {key}: {v:.3g}    # +- {c['std_error'][key]:.2g}{bound}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import GearGeometry, GearPair, calibrate, checked, slice_calibration
    from gear_twin.core.contact import options_of
    from gear_twin.core.contact.fe import cache_status, fe_compliance, gear_influence
    lo, hi = checks.REFINE_RANGE
    checks.bounded("--refine", args.refine, lo, hi, why="the tetrahedra grow as F^3")
    cfg = checked(load_config(args.config))
    cfg = dataclasses.replace(cfg, fe=dataclasses.replace(cfg.fe, compliance="fe"))
    geo = GearGeometry.from_config(cfg)
    settings = {k: v for k, v in dataclasses.asdict(cfg.fe).items() if k != "compliance"}
    data = {"settings": settings, "refine": args.refine, "gears": []}
    build = args.build or args.calibrate
    for k in (0, 1):
        if build:
            infl = gear_influence(geo, k, cfg.fe, args.refine, args.cache, progress,
                                  force=args.force)
            row = {"status": {"disk": "cached", "memory": "cached"}.get(infl.source,
                                                                       infl.source),
                   **{key: v for key, v in infl.to_dict().items() if key != "source"}}
        else:
            status, path, cause = cache_status(geo, k, cfg.fe, args.refine, args.cache)
            row = {"gear": k, "status": status, "path": path, "cause": cause}
        data["gears"].append(row)
    if build:
        T = cfg.ltca.fit_loads[1]
        comp = fe_compliance(geo, cfg.ltca.positions_per_mesh_cycle,
                             cfg.ltca.points_per_contact_line, cfg.fe, args.refine,
                             args.cache, progress)
        mod = cfg.scheme("unmodified")
        k_fe = GearPair(cfg, geo, comp).tvms(mod).stiffness(T).mean()
        slice_cfg = dataclasses.replace(cfg, fe=dataclasses.replace(cfg.fe,
                                                                    compliance="slice"))
        k_sl = GearPair(slice_cfg, geo).tvms(mod).stiffness(T).mean()
        data["tvms"] = {"torque_Nm": T, "fe_N_per_m": float(k_fe),
                        "slice_N_per_m": float(k_sl), "ratio": float(k_fe / k_sl)}
    if args.calibrate:
        progress("slice calibration: least squares on the TVMS mean and harmonics")
        res = calibrate(GearPair(cfg, geo, comp))
        data["calibration"] = {**{k: v for k, v in res.items() if k != "residuals"},
                               "loads_Nm": list(slice_calibration.LOADS),
                               "section": options_of(cfg.slice_compliance).section}
    emit(args, data, _table(data))
    return 0
