"""``gear-twin duty-cycle``: a vehicle speed trace -> torque x speed map -> Eq. 34 weights.

The config's vehicle (``vehicle:``) on a speed trace (``--trace``: the shipped
``wltp_class3b`` or a CSV with ``time_s`` and ``speed_km_h`` / ``speed_m_s``; default
``duty_cycle.trace``) gives the pinion torque and speed at every sample
(:mod:`gear_twin.core.duty.vehicle`); the drive time is binned over torque x speed
(``--torque-bin-nm``, ``--speed-bin-rpm``) and the bins holding at least ``--min-weight``
of it become the working conditions of the objective (Eq. 34), weighted by their time.
The objective over that map is printed for the unmodified pair, the config's schemes and
the design of the modification options, each with its uncertainty (TVMS fit against a
direct LTCA, bins against half-width bins; ``--no-uncertainty`` skips it, ~1 s a design); ``--optimize`` runs the GA over the map
(``--pop/--generations/--seed``, ``--workers/--scheduler``). ``--plot PREFIX`` writes the
histogram and the design's X over the torque x speed plane (the GA optimum with
``--optimize``). A trace with a NaN, a negative speed or a time that does not increase,
or one the motor cannot drive, is refused with the cause and the first bad row.
"""
from __future__ import annotations

import argparse

from gear_twin.cli import options
from gear_twin.cli.checks import plot_prefix
from gear_twin.cli.main import emit
from gear_twin.core.flank import Modification
from gear_twin.runtime.progress import progress

HELP = "duty cycle: vehicle speed trace -> torque x speed histogram, Eq. 34 weights, GA"
#: quantities the core names -> this command's options
QUANTITY_OPTIONS = {"torque_bin_Nm": "--torque-bin-nm", "speed_bin_rpm": "--speed-bin-rpm",
                    "min_weight": "--min-weight", "trace": "--trace"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trace", metavar="NAME|CSV", default=None,
                        help="speed trace: wltp_class3b (shipped) or a CSV file "
                             "(default: duty_cycle.trace)")
    parser.add_argument("--torque-bin-nm", type=float, default=None, metavar="NM",
                        help="torque bin width (default: duty_cycle.torque_bin_Nm)")
    parser.add_argument("--speed-bin-rpm", type=float, default=None, metavar="RPM",
                        help="speed bin width (default: duty_cycle.speed_bin_rpm)")
    parser.add_argument("--min-weight", type=float, default=None, metavar="W",
                        help="drop bins below this share of the drive time "
                             "(default: duty_cycle.min_weight)")
    options.add_modification_arguments(parser)
    options.add_stiffness_arg(parser)
    parser.add_argument("--no-uncertainty", action="store_true",
                        help="skip the uncertainty of the objective (direct LTCA and "
                             "half-width bins)")
    parser.add_argument("--optimize", action="store_true",
                        help="run the GA over the duty-cycle map")
    options.add_ga_args(parser)
    options.add_backend_args(parser)
    parser.add_argument("--plot", metavar="PREFIX", default=None,
                        help="write PREFIX_histogram.png and PREFIX_xmap.png")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _given(args) -> bool:
    return any(v is not None for v in (args.a, args.b, args.tip_relief_um, args.crown_um,
                                       args.scheme))


def _with_u(e: dict) -> str:
    """``X ± u m/s^2 (fit δ, bins δ)`` or ``X m/s^2``."""
    if "uncertainty_m_s2" not in e:
        return f"{e['objective_m_s2']:.5g} m/s^2"
    return (f"{e['objective_m_s2']:.5g} ± {e['uncertainty_m_s2']:.2g} m/s^2 (fit "
            f"{e['fit_error_m_s2']:+.2g}, bins {e['binning_error_m_s2']:+.2g})")


def _table(d: dict) -> str:
    op, m = d["operating_points"], d["map"]
    tr = op["trace"]
    lines = [f"trace {tr['name']}: {tr['samples']} samples, {tr['duration_s']:g} s, "
             f"{tr['distance_km']:.3f} km, max {tr['max_speed_km_h']:.1f} km/h",
             f"pinion: max {op['max_torque_Nm']:.1f} N m, max {op['max_speed_rpm']:.0f} rpm, "
             f"max {op['max_power_kW']:.1f} kW; drive {op['drive_energy_kWh']:.3f} kWh, "
             f"regen {op['regen_energy_kWh']:.3f} kWh",
             "time share: " + ", ".join(f"{k} {v:.1%}" for k, v in m["time_share"].items()),
             f"{len(m['conditions'])} working conditions (bins >= {m['min_weight']:g} of the "
             f"drive time; they hold {m['kept_share']:.1%} of it)",
             f"{'torque N m':>11} {'speed rpm':>10} {'weight':>8}"]
    for c in m["conditions"]:
        lines.append(f"{c['torque_Nm']:>11.1f} {c['speed_rpm']:>10.0f} {c['weight']:>8.4f}")
    lines.append("duty-cycle objective (Eq. 34 over the map; TVMS fit at "
                 + ", ".join(f"{T:.1f}" for T in d["fit_loads_Nm"]) + " N m):")
    for e in d["designs"]:
        lines.append(f"  {e['name']:<20} {_with_u(e)}")
    if "optimum" in d:
        o = d["optimum"]
        lines.append(f"GA optimum: tip relief {o['best']['tip_relief_um']:.2f} um, crown "
                     f"{o['best']['crown_um']:.2f} um, objective {_with_u(o)} "
                     f"({o['evaluations']} evaluations, {o['elapsed_s']:.1f} s)")
    for f in d.get("plots", []):
        lines.append(f"plot: {f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.core.optimize import (duty_context, duty_cycle_map, duty_cycle_points,
                                         duty_objective, evaluate_duty_cycle, finer_map, map_grid,
                                         optimize_duty_cycle, x_map)
    from gear_twin.report import duty_histogram_figure, save_figure, x_heatmap_figure
    plot_prefix("--plot", args.plot)              # checked before any work
    cfg = checked(load_config(args.config))
    op = duty_cycle_points(cfg, args.trace)
    dmap = duty_cycle_map(cfg, torque_bin_Nm=args.torque_bin_nm,
                          speed_bin_rpm=args.speed_bin_rpm, min_weight=args.min_weight,
                          points=op)
    dctx = duty_context(options.context_from_args(args, cfg), dmap)
    designs = [("unmodified", Modification(0.0, 0.0))]
    designs += [(s.name, Modification.from_scheme(s)) for s in cfg.schemes]
    if _given(args):
        mod, label = options.resolve_modification(args, dctx.pair)
        designs.append((args.scheme or label, mod))
    fine = None if args.no_uncertainty or dctx.provider.name != "ltca" else \
        finer_map(cfg, dmap, op)
    fctx = duty_context(dctx, fine) if fine is not None else None

    def score(mod) -> dict:
        if fine is None:
            ev = evaluate_duty_cycle(dctx, mod)
            return {"objective_m_s2": ev.objective,
                    "per_condition_rms_m_s2": list(ev.per_condition_rms)}
        return duty_objective(dctx, mod, fine, fctx).to_dict()

    evals = []
    for i, (name, mod) in enumerate(designs):
        if not args.quiet and fine is not None:
            progress(f"duty-cycle: design {i + 1}/{len(designs)} with its uncertainty")
        evals.append({"name": name, "a": mod.a, "b": mod.b, **score(mod)})
    out = {"config": cfg.source, "stiffness": dctx.provider.name,
           "fit_loads_Nm": list(dctx.cfg.ltca.fit_loads),
           "operating_points": op.to_dict(), "map": dmap.to_dict(), "designs": evals}
    design = designs[-1][1]
    if args.optimize:
        with options.evaluator_from_args(args, dctx) as ev:
            res = optimize_duty_cycle(dctx, evaluator=ev, population=args.pop,
                                      generations=args.generations, seed=args.seed,
                                      progress=not args.quiet)
        design = Modification(res.best.a, res.best.b)
        out["optimum"] = {**res.to_dict(), **score(design)}
    if args.plot:
        T, n = map_grid(dmap, cfg.vehicle)
        xm = x_map(dctx, design, T, n, cfg.vehicle)
        out["x_map"] = xm.to_dict()
        out["plots"] = [
            str(save_figure(duty_histogram_figure(dmap, f"Duty cycle {op.trace.name}"),
                            f"{args.plot}_histogram.png")),
            str(save_figure(x_heatmap_figure(xm, dmap, "X of the design over the torque "
                                             "x speed plane"), f"{args.plot}_xmap.png"))]
    emit(args, out, _table(out))
    return 0
