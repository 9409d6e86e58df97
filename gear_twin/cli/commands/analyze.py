"""``gear-twin analyze``: LTE, order spectrum, RMS acceleration and segments of a bag.

Each bag is read through the contract (:func:`gear_twin.io.bag.contract.read_bag_data`):
an unfinished bag is refused with what to do (``--recover`` reads its complete chunks), a
bag marked partial (an interrupted import) is analysed with a warning, and a bag whose
``gear_twin.teeth`` metadata is not two positive numbers needs ``--teeth``.
"""
from __future__ import annotations

import argparse

from gear_twin.cli.checks import plot_path, teeth_pair
from gear_twin.cli.main import emit
from gear_twin.errors import GearTwinError
from gear_twin.runtime.progress import progress

HELP = ("analyse a recorded or imported bag: LTE peak-to-peak per mesh cycle / revolution, "
        "order spectrum, RMS acceleration, per drive segment")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", metavar="BAG", nargs="+", help="rosbag2 directory (MCAP)")
    parser.add_argument("--joints", metavar="PINION,GEAR", default=None,
                        help="the gratings' (pinion, gear) joint names in the bag "
                             "(default: the recorder's metadata, else pinion,gear)")
    parser.add_argument("--settle", type=float, default=0.1, metavar="FRACTION",
                        help="leading fraction of each segment skipped as transient "
                             "(default 0.1)")
    parser.add_argument("--teeth", nargs=2, type=int, metavar=("Z1", "Z2"), default=None,
                        help="tooth numbers (default: the bag's metadata, else the config)")
    parser.add_argument("--spectrum", action="store_true",
                        help="include the FFT order spectrum (up to 6x the mesh order) in "
                             "the JSON")
    parser.add_argument("--no-segments", action="store_true",
                        help="analyse the whole bag as one segment")
    parser.add_argument("--recover", action="store_true",
                        help="analyse the complete chunks of a truncated / unfinished bag "
                             "(with a warning) instead of refusing it")
    parser.add_argument("--plot", metavar="FILE.png", default=None,
                        help="plot the LTE and its order spectrum (first bag, longest "
                             "segment)")


def _f(v, fmt="{:.3f}"):
    return "-" if v is None else fmt.format(v)


def table_for(res: dict) -> str:
    """A readable per-segment table of :func:`gear_twin.analysis.analyze.analyze_bag`'s result."""
    lines = [f"bag {res['bag']}  (z1/z2 = {res['teeth'][0]}/{res['teeth'][1]}, "
             f"{res['t_end_s'] - res['t_start_s']:.3f} s, topics: "
             + ", ".join(f"{k} {v}" for k, v in sorted(res["topics"].items())) + ")"]
    hdr = (f"{'seg':>3} {'t0 s':>9} {'t1 s':>9} {'torque':>8} {'speed':>8} {'scheme':>12} "
           f"{'LTE ptp':>8} {'sync':>7} {'rev1':>7} {'rev2':>7} {'mesh1':>7} "
           f"{'RMS acc':>9}")
    lines += [hdr, f"{'':>3} {'':>9} {'':>9} {'N m':>8} {'rpm':>8} {'':>12} "
                   f"{'arcsec':>8} {'arcsec':>7} {'arcsec':>7} {'arcsec':>7} {'arcsec':>7} "
                   f"{'m/s^2':>9}"]
    for s in res["segments"]:
        lte = s.get("lte") or {}
        rev1 = (lte.get("ptp_pinion_rev_arcsec") or {}).get("mean")
        rev2 = (lte.get("ptp_gear_rev_arcsec") or {}).get("mean")
        mesh1 = next((o["amplitude_arcsec"] for o in lte.get("orders", [])
                      if o["name"] == "mesh x1"), None)
        lines.append(f"{s['index']:>3} {s['t_start_s']:>9.3f} {s['t_end_s']:>9.3f} "
                     f"{_f(s['torque_Nm'], '{:.1f}'):>8} {_f(s['speed_rpm'], '{:.1f}'):>8} "
                     f"{(s['scheme'] or '-')[:12]:>12} {_f(lte.get('ptp_arcsec')):>8} "
                     f"{_f(lte.get('ptp_sync_average_arcsec')):>7} {_f(rev1):>7} "
                     f"{_f(rev2):>7} {_f(mesh1):>7} "
                     f"{_f(s.get('rms_accel_m_s2'), '{:.4f}'):>9}")
    lines.append("LTE ptp: mean per-mesh-cycle peak-to-peak (arcsec of the gear); sync: of "
                 "the mesh-synchronous average; rev1/rev2: per pinion / gear revolution; "
                 "mesh1: mesh-order amplitude")
    if res.get("run_up"):
        lines += runup_lines(res["run_up"])
    for w in res.get("warnings", []):
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def runup_lines(ru: dict, every: int = 8) -> list[str]:
    """The run-up's order tracking: mesh-order amplitudes of ÿ (twin / core) at every
    ``every``-th window and the agreement (key ``run_up`` of the JSON)."""
    acc, ref = ru["acceleration_m_s2"], ru.get("core_acceleration_m_s2")
    orders = ru["mesh_orders"]
    out = [f"run-up ({ru['run'].get('scheme', '?')}, {ru['run'].get('torque_Nm', '?')} N m): "
           f"mesh orders of the LOA acceleration (m/s^2, peak), twin / core, windows of "
           f"{acc['revolutions_per_window']} revolutions",
           f"{'rpm':>7} " + " ".join(f"{'m' + str(o):>13}" for o in orders)]
    for i in range(0, len(acc["speed_rpm"]), every):
        cells = [f"{a:6.2f}/{r:6.2f}" if ref else f"{a:13.2f}"
                 for a, r in zip(acc["amplitudes"][i], (ref or acc["amplitudes"])[i])]
        out.append(f"{acc['speed_rpm'][i]:7.0f} " + " ".join(f"{c:>13}" for c in cells))
    ag = ru.get("agreement")
    if ag:
        out.append(f"agreement: {100 * ag['within_large_orders']:.1f} % of the orders >= 10 % "
                   f"of their window's largest within {100 * ag['tolerance']:g} % of the core "
                   f"(all orders {100 * ag['within_all']:.1f} %); largest difference "
                   f"{100 * ag['max_diff_of_largest_order']:.2f} % of a window's largest "
                   f"order")
    lg = ru.get("lte_agreement")
    if lg:
        out.append(f"LTE from the gratings: {100 * lg['within_large_orders']:.1f} % of the "
                   f"large orders within {100 * lg['tolerance']:g} % of the core; largest "
                   f"difference {100 * lg['max_diff_of_largest_order']:.2f} % of a window's "
                   f"largest order")
    return out


def joint_names(value: str | None) -> tuple[str, str] | None:
    """``--joints NAME1,NAME2`` -> (pinion, gear); one-line error otherwise.

    >>> joint_names('input_encoder, output_encoder')
    ('input_encoder', 'output_encoder')
    """
    if value is None:
        return None
    names = tuple(n.strip() for n in value.split(","))
    if len(names) != 2 or not all(names) or names[0] == names[1]:
        raise GearTwinError(f"--joints = {value!r}: must be two different names "
                            f"PINION,GEAR (the bag's joint names of the gratings)")
    return names  # type: ignore[return-value]


def run(args: argparse.Namespace) -> int:

    from gear_twin.analysis import analyze_bag, plot_analysis
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.io.bag import TEETH_KEY, read_bag_data
    if not (0.0 <= args.settle < 1.0):
        raise GearTwinError(f"--settle {args.settle}: must be in [0, 1)")
    plot = plot_path("--plot", args.plot)
    teeth_pair("--teeth", args.teeth)
    joints = joint_names(args.joints)
    cfg = checked(load_config(args.config)) if args.config else None   # a run-up's core model
    results = []
    for bag in args.bags:
        progress(f"analyze: reading {bag}")
        data = read_bag_data(bag, recover=args.recover, joints=joints)
        if args.teeth is None and TEETH_KEY in data.custom and data.teeth is None:
            raise GearTwinError(f"bag {bag!r}: its metadata {TEETH_KEY} = "
                                f"{data.custom[TEETH_KEY]!r} is not two positive tooth "
                                f"numbers; pass --teeth Z1 Z2")
        results.append(analyze_bag(data, teeth=args.teeth, settle=args.settle,
                                   spectrum=args.spectrum or bool(args.plot),
                                   segments=not args.no_segments, recover=args.recover,
                                   cfg=cfg))
    if plot:
        plot = plot_analysis(args.bags[0], results[0], plot, settle=args.settle,
                             teeth=args.teeth)
        progress(f"analyze: plot written to {plot}")
        for r in results:
            r["plot"] = plot
    if not args.spectrum:
        for r in results:
            for s in r["segments"]:
                if s.get("lte"):
                    s["lte"].pop("spectrum", None)
    data = results[0] if len(results) == 1 else {"bags": results}
    emit(args, data, "\n\n".join(table_for(r) for r in results))
    return 0
