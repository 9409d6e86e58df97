"""``gear-twin run-up``: RMS acceleration X and mesh-order amplitudes against speed.

For each modification (``--schemes``, default the one of the modification options) and
each load (``--loads``, default ``operating.loads_Nm``) the run-up of
:func:`gear_twin.core.dynamics.runup.run_up` over ``--speeds`` equidistant pinion speeds
from ``--speed-min-rpm`` to ``--speed-max-rpm`` (default 300 speeds, 500–16 000 rpm):
the TVMS once per load, the receptance once per speed, one harmonic-balance solve per
speed. Prints per run-up the peak X and its speed and the natural frequencies; ``--json``
gives every curve (X, the amplitudes of mesh orders ``--orders``) and ``--plot PREFIX``
writes ``PREFIX_runup.png`` and one Campbell chart per modification at the highest load
(``PREFIX_campbell_<scheme>.png``).
"""
from __future__ import annotations

import argparse
import time

from gear_twin.cli import checks, options
from gear_twin.cli.checks import plot_prefix
from gear_twin.cli.main import emit
from gear_twin.limits import DEFAULT_SPEED_COUNT, DEFAULT_SPEED_RANGE_RPM
from gear_twin.core.flank import Modification
from gear_twin.errors import GearTwinError
from gear_twin.runtime.progress import progress

HELP = "run-up: RMS acceleration and mesh-order amplitudes against speed (Campbell chart)"
#: quantities the core names -> this command's options
QUANTITY_OPTIONS = {"torque_Nm": "--loads", "speed_min_rpm": "--speed-min-rpm",
                    "speed_max_rpm": "--speed-max-rpm", "speed_count": "--speeds",
                    "orders": "--orders"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--loads", metavar="LIST", default=None,
                        help="pinion torques N m (default: operating.loads_Nm)")
    parser.add_argument("--speed-min-rpm", type=float, default=DEFAULT_SPEED_RANGE_RPM[0],
                        metavar="RPM", help="lowest pinion speed (default 500)")
    parser.add_argument("--speed-max-rpm", type=float, default=DEFAULT_SPEED_RANGE_RPM[1],
                        metavar="RPM", help="highest pinion speed (default 16000)")
    parser.add_argument("--speeds", type=int, default=DEFAULT_SPEED_COUNT, metavar="N",
                        help="number of equidistant speeds (default 300)")
    parser.add_argument("--orders", metavar="LIST", default="1:8:1",
                        help="mesh orders of the amplitudes / Campbell chart (default 1:8:1)")
    parser.add_argument("--schemes", metavar="NAMES", default=None,
                        help="comma-separated config schemes to compare (e.g. "
                             "unmodified,scheme4); default: the modification options")
    options.add_modification_arguments(parser)
    options.add_stiffness_arg(parser)
    parser.add_argument("--plot", metavar="PREFIX", default=None,
                        help="write PREFIX_runup.png and PREFIX_campbell_<name>.png")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _mods(args, ctx) -> list[tuple[str, Modification]]:
    if args.schemes is None:
        mod, label = options.resolve_modification(args, ctx.pair)
        return [(args.scheme or label, mod)]
    if args.scheme or args.a is not None or args.b is not None or \
            args.tip_relief_um is not None or args.crown_um is not None:
        raise GearTwinError("--schemes: give either --schemes or one modification option")
    names = [s.strip() for s in args.schemes.split(",") if s.strip()]
    if not names:
        raise GearTwinError(f"--schemes = {args.schemes!r}: needs at least one scheme name")
    known = [s.name for s in ctx.cfg.schemes] + ["unmodified"]
    for n in names:
        if n not in known:
            raise GearTwinError(f"--schemes = {args.schemes!r}: {n!r} is not defined; "
                                f"known: {', '.join(known)}")
    return [(n, Modification.from_scheme(ctx.cfg.scheme(n))) for n in names]


def _table(d: dict) -> str:
    lines = [f"{d['speeds']} speeds {d['speed_min_rpm']:g}-{d['speed_max_rpm']:g} rpm, "
             f"mesh orders {d['orders'][0]}-{d['orders'][-1]}, {d['elapsed_s']:.2f} s",
             f"{'modification':<14} {'torque N m':>10} {'peak X m/s^2':>13} "
             f"{'at rpm':>8} {'f_mesh Hz':>10} {'order':>5} {'f_order Hz':>10} "
             f"{'nearest mode Hz':>16}"]
    for r in d["run_ups"]:
        p = r["peak"]
        lines.append(f"{r['name']:<14} {r['torque_Nm']:>10g} {p['rms_accel_m_s2']:>13.5g} "
                     f"{p['speed_rpm']:>8.0f} {p['mesh_frequency_Hz']:>10.1f} "
                     f"{p['dominant_order']:>5} {p['order_frequency_Hz']:>10.1f} "
                     f"{p['nearest_natural_frequency_Hz']:>16.1f}")
    for f in d.get("plots", []):
        lines.append(f"plot: {f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import MAX_SPEED_RPM, load_config
    from gear_twin.core import checked
    from gear_twin.core.dynamics import run_up_map, speed_grid
    from gear_twin.core.optimize import make_conditions
    from gear_twin.report import campbell_figure, runup_figure, save_figure
    plot_prefix("--plot", args.plot)              # checked before any work
    cfg = checked(load_config(args.config))
    loads = options.parse_list(args.loads, "--loads") if args.loads is not None \
        else list(cfg.operating.loads)
    make_conditions(loads, [1.0])                 # positive finite loads, or one line
    lo, hi = checks.RUNUP_SPEED_MIN_RPM, MAX_SPEED_RPM
    checks.bounded("--speed-min-rpm", args.speed_min_rpm, lo, hi, "rpm")
    checks.bounded("--speed-max-rpm", args.speed_max_rpm, lo, hi, "rpm")
    speeds = speed_grid(args.speed_min_rpm, args.speed_max_rpm, args.speeds)
    orders = [int(o) for o in options.parse_list(args.orders, "--orders", max_values=512)]
    if any(o != float(v) for o, v in zip(orders, options.parse_list(args.orders, "--orders"))):
        raise GearTwinError(f"--orders = {args.orders!r}: mesh orders are whole numbers")
    ctx = options.context_from_args(args, cfg, make_conditions(loads, [speeds[0]]))
    mods = _mods(args, ctx)
    checks.work_points("run-up points", {"--loads": len(loads), "--speeds": len(speeds),
                                         "--schemes": len(mods)}, checks.MAX_RUNUP_POINTS)
    t0 = time.perf_counter()
    say = None if args.quiet else \
        (lambda i, n: progress(f"run-up: {i}/{n} ({time.perf_counter() - t0:.1f} s)"))
    grid = run_up_map(ctx, [m for _, m in mods], loads, speeds, orders, progress=say)
    elapsed = time.perf_counter() - t0
    rows = []
    for (name, _), row in zip(mods, grid):
        for ru in row:
            rows.append({"name": name, **ru.to_dict()})
    out = {"config": cfg.source, "stiffness": ctx.provider.name, "speeds": len(speeds),
           "speed_min_rpm": float(speeds[0]), "speed_max_rpm": float(speeds[-1]),
           "orders": orders, "elapsed_s": elapsed, "run_ups": rows}
    checks.require_finite(rows, f"--loads {args.loads or 'operating.loads_Nm'} "
                                f"--speed-min-rpm {args.speed_min_rpm:g} "
                                f"--speed-max-rpm {args.speed_max_rpm:g}")
    if args.plot:
        curves = {f"{name} {ru.torque_Nm:g} N m": ru for (name, _), row in zip(mods, grid)
                  for ru in row}
        plots = [str(save_figure(runup_figure(curves, "Run-up: X against pinion speed"),
                                 f"{args.plot}_runup.png"))]
        for (name, _), row in zip(mods, grid):
            ru = row[-1]
            plots.append(str(save_figure(
                campbell_figure(ru, f"Campbell chart, {name}, {ru.torque_Nm:g} N m"),
                f"{args.plot}_campbell_{name}.png")))
        out["plots"] = plots
    emit(args, out, _table(out))
    return 0
