"""``gear-twin dynamics``: periodic response of the 12-DOF model at one torque and speed.

Harmonic balance (Eqs. 1-20, :meth:`gear_twin.core.dynamics.model.DynamicModel.steady_state`) on the
TVMS of the chosen modification at that torque; prints the RMS acceleration along the
line of action (Eq. 35), the dynamic factor and the curves over one mesh period, and the
harmonic decomposition of X (share of X² and amplification per mesh harmonic,
:mod:`gear_twin.core.dynamics.decomposition`). ``--mesh-harmonics N`` band-limits X to the
harmonics 1..N (the decomposition always shows all).
``--verify`` also runs the transient reference (``solve_ivp``) and reports the difference.
"""
from __future__ import annotations

import argparse
import math
import time

from gear_twin.cli import options
from gear_twin.cli.main import emit
from gear_twin.errors import GearTwinError
from gear_twin.units import to_um

#: most samples of the response curves per mesh period (--points; 16 x the most harmonics)
MAX_CURVE_POINTS = 8192

#: the core's quantities -> this command's options (the TVMS fit names the torque)
QUANTITY_OPTIONS = {"torque": "--torque"}
HELP = "12-DOF periodic response (harmonic balance) at one torque and speed"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--torque", type=float, default=250.0, metavar="NM",
                        help="pinion torque N m (default 250)")
    parser.add_argument("--speed-rpm", type=float, default=None, metavar="RPM",
                        help="pinion speed rpm (default: the first operating.speeds_rpm, 5000)")
    options.add_modification_arguments(parser)
    options.add_stiffness_arg(parser)
    options.add_mesh_harmonics_arg(parser)
    parser.add_argument("--points", type=int, default=None, metavar="M",
                        help="samples of the curves per mesh period (default 4 x harmonics)")
    parser.add_argument("--verify", action="store_true",
                        help="also integrate the transient reference (solve_ivp) to the "
                             "periodic state and report the RMS difference")


def _amp(a) -> str:
    return "-" if a is None else f"{a:.3g}"


def _table(d: dict) -> str:
    rows = [("torque (N m)", f"{d['torque_Nm']:g}"), ("speed (rpm)", f"{d['speed_rpm']:g}"),
            ("modification", f"{d['modification'].get('source', '')} "
                             f"(a {d['modification']['a']:.5g} 1/mm, "
                             f"b {d['modification']['b']:.5g})"),
            ("mesh frequency (Hz)", f"{d['mesh_frequency_Hz']:.2f}"),
            ("mean mesh stiffness (N/m)", f"{d['mean_stiffness_N_per_m']:.4e}"),
            ("static mesh force (N)", f"{d['static_force_N']:.2f}"),
            ("mean LOA displacement (um)", f"{to_um(d['mean_loa_disp_m']):.4f}"),
            ("LOA displacement ptp (um)", f"{to_um(d['loa_disp_ptp_m']):.4f}"),
            ("RMS acceleration X (m/s^2)", f"{d['rms_accel_m_s2']:.5g}"),
            ("dynamic factor", f"{d['dynamic_factor']:.5f}"),
            ("X harmonics kept", "all" if d["mesh_harmonics"] is None
             else f"1..{d['mesh_harmonics']}"),
            ("largest shares of X^2", ", ".join(
                f"h{n} {100 * d['decomposition']['harmonics'][n - 1]['share']:.1f} % "
                f"(x{_amp(d['decomposition']['harmonics'][n - 1]['amplification'])})"
                for n in d["decomposition"]["dominant_harmonics"])),
            ("elapsed (s)", f"{d['elapsed_s']:.4f}")]
    if "transient" in d:
        t = d["transient"]
        rows.append(("transient RMS (m/s^2)", f"{t['rms_accel_m_s2']:.5g} "
                     f"(rel. diff {t['relative_difference']:.2e}, {t['periods']} periods, "
                     f"{t['elapsed_s']:.2f} s)"))
    return "\n".join(f"{k:<30} {v}" for k, v in rows)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from gear_twin.config import MAX_SPEED_RPM, MAX_TORQUE_NM, load_config
    from gear_twin.core import checked
    from gear_twin.core.dynamics import decompose, integrate_to_periodic
    from gear_twin.core.optimize import Condition
    cfg = options.config_with_band(args, checked(load_config(args.config)))
    speed = float(args.speed_rpm if args.speed_rpm is not None else cfg.operating.speeds_rpm[0])
    for opt, v, hi, unit in (("--torque", args.torque, MAX_TORQUE_NM, "N m"),
                             ("--speed-rpm", speed, MAX_SPEED_RPM, "rpm")):
        if not (v > 0 and math.isfinite(v)):
            raise GearTwinError(f"{opt} {v:g}: must be a positive finite number")
        if v > hi:   # the config's bound of operating.loads_Nm / speeds_rpm
            raise GearTwinError(f"{opt} {v:g}: must be in (0, {hi:g}] {unit}")
    if args.points is not None and not 2 <= args.points <= MAX_CURVE_POINTS:
        raise GearTwinError(f"--points {args.points}: must be in [2, {MAX_CURVE_POINTS}]")
    ctx = options.context_from_args(args, cfg, (Condition(float(args.torque), speed, 1.0),))
    mod, label = options.resolve_modification(args, ctx.pair)
    t0 = time.perf_counter()
    with np.errstate(all="ignore"):   # a non-finite result is refused by emit
        curve = ctx.provider.curves(mod, [float(args.torque)])[0]
        ss = ctx.model.steady_state(curve, float(args.torque), speed,
                                    receptance=ctx.receptances[speed], points=args.points)
    elapsed = time.perf_counter() - t0
    out = {"config": cfg.source, "stiffness": ctx.provider.name,
           "helix_projection": cfg.dynamics.helix_projection,
           "harmonics": cfg.dynamics.harmonics,
           "mesh_harmonics": cfg.objective.mesh_harmonics,
           "modification": {"source": label, "a": mod.a, "b": mod.b},
           "mean_stiffness_N_per_m": float(curve.mean()),
           "tvms_N_per_m": curve}
    out.update(ss.to_dict(curves=True))
    out["decomposition"] = decompose(ss).to_dict()
    out["elapsed_s"] = elapsed
    if args.verify:
        t1 = time.perf_counter()
        tr = integrate_to_periodic(ctx.model, curve, float(args.torque), speed, points=args.points)
        out["transient"] = {"rms_accel_m_s2": tr["rms_accel_m_s2"],
                            "relative_difference": tr["rms_accel_m_s2"] / ss.rms_discrete() - 1
                            if ss.rms_discrete() > 0 else 0.0,
                            "periods": tr["periods"], "converged": tr["converged"],
                            "elapsed_s": time.perf_counter() - t1}
    emit(args, out, _table(out), finite=f"--torque {args.torque:g} --speed-rpm {speed:g}")
    return 0
