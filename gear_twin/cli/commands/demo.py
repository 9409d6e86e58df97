"""``gear-twin demo`` (``make demo``): the main job on the embedded default.

The pipeline (:func:`gear_twin.pipeline.demo.run_demo`): the GA for the full working range
and the single loads (Table 3 / Table 4 analogues), the sweep and the LTE experiment on
the twin (recorded), the synthetic example log as a "measured" bag, the analysis of the
bags and the report. Progress on stderr, a summary table (or ``--json``) on stdout at the
end. The ROS steps need DDS discovery on this host only: ``make demo`` runs the command
inside a loopback-only network namespace.
"""
from __future__ import annotations

import argparse
import math

from gear_twin.cli import checks
from gear_twin.cli.main import emit

HELP = ("the main job: full-range optimisation, the twin's sweep and LTE experiment "
        "(recorded), analysis and the report")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", default="reports/demo",
                        help="report folder (default reports/demo)")
    parser.add_argument("--bags", metavar="DIR", default="bags",
                        help="folder for the recordings (default bags/; the demo's bags "
                             "demo-* are replaced)")
    parser.add_argument("--quick", action="store_true",
                        help="small GA, 3 loads on the twin, quick report (about a minute)")
    parser.add_argument("--no-ros", action="store_true",
                        help="skip the twin (steps 3-4): core and report only")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="evaluator processes (default: the number of cores)")


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.pipeline import run_demo
    checks.workers_option("--workers", args.workers)
    cfg = checked(load_config(args.config))
    result = run_demo(cfg, config=args.config, out_dir=args.out, bags_dir=args.bags,
                      quick=bool(args.quick), ros=not args.no_ros, workers=args.workers)
    data = result.to_dict()
    t4 = {r.name: r.to_dict() for r in result.schemes.table4}
    emit(args, data, _summary_table(data, t4, cfg, result.elapsed_s))
    return 0


#: short labels of the steps for the summary line (by the start of the step's name)
_SHORT_STEP_NAMES = (("checking", "checks"), ("optimisation", "GA"),
                     ("the sweep", "twin sweep"), ("the LTE", "LTE experiment"),
                     ("the synthetic", "example log import"), ("analysis", "analysis"),
                     ("the report", "report"))


def _short_step_name(name: str) -> str:
    for prefix, short in _SHORT_STEP_NAMES:
        if name.startswith(prefix):
            return short
    return name.split(":")[0].split(" (")[0]


def _f(v, fmt="{:.4g}"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _summary_table(s: dict, t4: dict, cfg, total: float) -> str:
    lines = [f"gear-twin demo: done in {total:.0f} s", ""] + list(s.get("answer") or [])
    if s.get("answer"):
        lines.append("")
    lines.append(f"report   {s.get('report') or '-'}")
    for k, v in s.get("bags", {}).items():
        lines.append(f"bag      {v}   ({k.replace('_', ' ')})")
    for k, v in s.get("skipped", {}).items():
        lines.append(f"SKIPPED  {k}: {v}")
    ref = cfg.paper_reference.get("table4_rms_m_s2", {})
    avg = ref.get("average", {})
    lines += ["", f"Table 4 analogue: average RMS acceleration along the LOA over "
                  f"{min(cfg.operating.loads):g}-{max(cfg.operating.loads):g} N m at "
                  f"{cfg.operating.speeds_rpm[0]:g} rpm (m/s^2)",
              f"{'scheme':<34} {'tip/crown um':>13} {'our model':>10} {'+-':>6} "
              f"{'GA grid':>8} {'paper':>9}"]
    order = ["ours_full", "ours_100", "ours_300", "ours_400"] + \
        [f"paper_{x.name}" for x in cfg.schemes] + ["unmodified"]
    for n in order:
        r = t4.get(n)
        if not r:
            continue
        pkey = n.replace("paper_", "") if n.startswith("paper_") or n == "unmodified" else None
        label = {"ours_full": "Ours, full range (GA)", "ours_100": "Ours, 100 N m",
                 "ours_300": "Ours, 300 N m", "ours_400": "Ours, 400 N m",
                 "unmodified": "Unmodified"}.get(n, f"Paper scheme {n[-1]} (printed a, b)")
        tc = f"{_f(r.get('tip_relief_um'), '{:.1f}')}/{_f(r.get('crown_um'), '{:.1f}')}"
        lines.append(f"{label:<34} {tc:>13} {_f(r['average_m_s2']):>10} "
                     f"{_f(r.get('average_error_m_s2'), '{:.2g}'):>6} "
                     f"{_f(r.get('average_ga_grid_m_s2')):>8} "
                     f"{_f(avg.get(pkey)) if pkey else '':>9}")
    claim = (s.get("ga") or {}).get("claim") or {}
    if claim.get("summary") and not s.get("answer"):
        lines.append(f"verdict: {claim['verdict']}. {claim['summary']}")
    elif claim.get("holds") is not None and not claim.get("summary"):
        lines.append(f"paper's claim on our schemes (full-range optimum lowest average, "
                     f"single-load optima win only near their load): "
                     f"{'holds' if claim['holds'] else 'does NOT hold'}")
    tw = s.get("twin_sweep")
    if tw:
        lines.append(f"twin sweep: {tw['rows']} rows, graph vs core RMS within "
                     f"{100 * (tw['max_abs_rel_diff'] or 0):.3f} %, "
                     f"{tw['recorded_messages']} messages recorded, "
                     f"{'nothing lost' if not tw['lost'] else 'LOST ' + str(tw['lost'])}")
    tl = s.get("twin_lte")
    if tl:
        p = tl.get("paper", {})
        lines.append(f"LTE experiment: twin estimator {_f(tl['estimator_ptp_arcsec'])}\", "
                     f"bag analysis {_f(tl['analysis_ptp_arcsec'])}\", core LTCA "
                     f"{_f(tl['ltca_ptp_arcsec'])}\"  (paper: {p.get('simulated')}\" "
                     f"simulated, {p.get('measured')}\" measured)")
    mv = s.get("measured_vs_simulated")
    if mv:
        lines.append(f"compare (SYNTHETIC example log vs twin): ptp per mesh cycle "
                     f"{_f(mv['measured']['ptp_arcsec'])}\" vs "
                     f"{_f(mv['simulated']['ptp_arcsec'])}\" "
                     f"({100 * (mv['relative']['ptp_arcsec'] or 0):+.1f} %)")
    t = s.get("timings_s", {})
    if t:
        lines.append("time per step: " + ", ".join(
            f"{_short_step_name(k)} {v:.0f} s" for k, v in t.items()))
    return "\n".join(lines)
