"""``gear-twin compare``: measured vs. simulated LTE (angle-domain alignment, differences)."""
from __future__ import annotations

import argparse

from gear_twin.cli.checks import plot_path, teeth_pair
from gear_twin.cli.main import emit
from gear_twin.errors import GearTwinError
from gear_twin.runtime.progress import progress

HELP = ("compare a measured and a simulated LTE: peak-to-peak and mesh-order amplitude "
        "differences after angle-domain alignment, overlay plot")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("measured", metavar="MEASURED", help="bag of the measured run "
                        "(e.g. from gear-twin import-csv)")
    parser.add_argument("simulated", metavar="SIMULATED", help="bag of the simulated run "
                        "(gear-twin rig --scenario lte-experiment)")
    parser.add_argument("--plot", metavar="FILE.png", default=None,
                        help="write the overlay plot")
    parser.add_argument("--segment-measured", type=int, default=None, metavar="N",
                        help="segment of the measured bag (default: the longest)")
    parser.add_argument("--segment-simulated", type=int, default=None, metavar="N",
                        help="segment of the simulated bag (default: the longest)")
    parser.add_argument("--settle", type=float, default=0.1, metavar="FRACTION",
                        help="leading fraction of each segment skipped (default 0.1)")
    parser.add_argument("--recover", action="store_true",
                        help="read an unfinished bag's complete chunks (as analyze --recover)")
    parser.add_argument("--teeth", nargs=2, type=int, metavar=("Z1", "Z2"), default=None,
                        help="tooth numbers (default: bag metadata, else the config)")


def _f(v, fmt="{:.3f}"):
    return "-" if v is None else fmt.format(v)


def _pct(v):
    return "-" if v is None else f"{100 * v:+.2f} %"


def table_for(r: dict) -> str:
    """Readable text of a :func:`gear_twin.analysis.compare.compare_bags` result."""
    m, s, d, rel = r["measured"], r["simulated"], r["difference"], r["relative"]
    lines = [f"measured   {r['measured_bag']}  (segment {m['segment']}, "
             f"{_f(m['torque_Nm'], '{:.1f}')} N m, {_f(m['speed_rpm'], '{:.2f}')} rpm, "
             f"{m['mesh_cycles']:.0f} mesh cycles)",
             f"simulated  {r['simulated_bag']}  (segment {s['segment']}, "
             f"{_f(s['torque_Nm'], '{:.1f}')} N m, {_f(s['speed_rpm'], '{:.2f}')} rpm, "
             f"{s['mesh_cycles']:.0f} mesh cycles)",
             f"alignment  simulated shifted {r['alignment']['shift_deg_pinion']:+.3f} deg of "
             f"pinion rotation (correlation {r['alignment']['correlation']:.3f}); rms "
             f"difference {r['alignment']['rms_difference_sync_average_arcsec']:.3f}″ "
             f"(synchronous averages)",
             "",
             f"{'LTE (arcsec of the gear)':<34} {'measured':>9} {'simulated':>9} "
             f"{'diff':>8} {'rel':>9}"]
    for key, label in (("ptp_arcsec", "ptp per mesh cycle (mean)"),
                       ("ptp_sync_average_arcsec", "ptp of the synchronous average"),
                       ("ptp_total_arcsec", "ptp of the whole window")):
        lines.append(f"{label:<34} {_f(m[key]):>9} {_f(s[key]):>9} {_f(d[key]):>8} "
                     f"{_pct(rel[key]):>9}")
    for o in r["orders"]:
        lines.append(f"{'amplitude ' + o['name']:<34} {_f(o['measured_arcsec']):>9} "
                     f"{_f(o['simulated_arcsec']):>9} {_f(o['difference_arcsec']):>8} "
                     f"{_pct(o['relative']):>9}")
    lines.append("paper, Section 3.1: 6.9″ simulated vs 6.8″ measured (+1.5 %)")
    if r.get("plot"):
        lines.append(f"plot       {r['plot']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:

    from gear_twin.analysis import compare_bags, plot_compare, without_curves
    if not (0.0 <= args.settle < 1.0):
        raise GearTwinError(f"--settle {args.settle}: must be in [0, 1)")
    plot = plot_path("--plot", args.plot)
    teeth_pair("--teeth", args.teeth)
    progress(f"compare: {args.measured} vs {args.simulated}")
    res = compare_bags(args.measured, args.simulated, segment_measured=args.segment_measured,
                       segment_simulated=args.segment_simulated, settle=args.settle,
                       teeth=args.teeth, recover=args.recover)
    if plot:
        res["plot"] = plot_compare(res, plot)
    data = without_curves(res)
    emit(args, data, table_for(data))
    return 0
