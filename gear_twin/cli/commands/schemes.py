"""``gear-twin schemes``: the paper's Table 3 and Table 4, computed by our model.

Table 3 analogue: our GA optimum at 100, 300 and 400 N m and over the full working range
(four GA runs with the ``--pop/--generations/--seed`` settings). Table 4 analogue: the RMS
acceleration at the working loads and the average for those four schemes, the unmodified
pair and the paper's printed coefficients evaluated by our model, with the check of the
paper's claim. ``--skip-ga`` evaluates only the paper's schemes and the unmodified pair.

Every GA optimum is verified (its GA's best distinct candidates re-ranked on the fine grid
and the FE when cached), every Table 4 value is the verified one with its discretisation
error, and the claim's verdict is holds / fails / not resolved against the combined
uncertainty (``--tie-tolerance-um``: amounts closer than this are equivalent designs).
"""
from __future__ import annotations

import argparse

from gear_twin.cli import checks, options
from gear_twin.cli.main import emit

HELP = "Table 3 / Table 4 analogues computed by our model (GA optima + paper schemes)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_conditions_args(parser)
    options.add_ga_args(parser)
    options.add_backend_args(parser)
    options.add_stiffness_arg(parser)
    options.add_verification_args(parser)
    parser.add_argument("--skip-ga", action="store_true",
                        help="no GA runs: Table 4 for the paper's schemes and unmodified only")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _fmt(v, f="{:.4g}"):
    return "-" if v is None else f.format(v)


def _table(d: dict) -> str:
    lines = []
    if d["table3"]:
        lines.append("Table 3 analogue (our GA optima; b in 1/" + d["axial_length_unit"] + ")")
        lines.append(f"{'scheme':<12} {'a (1/mm)':>10} {'b':>10} {'tip um':>8} {'crown um':>9}"
                     f" {'objective':>10} {'+-':>6} {'GA best':>9}   paper a, b")
        for r in d["table3"]:
            p = r["paper"]
            lines.append(f"{r['name']:<12} {r['a']:>10.4g} {r['b']:>10.4g} "
                         f"{r['tip_relief_um']:>8.2f} {r['crown_um']:>9.2f} "
                         f"{r['objective_m_s2']:>10.4g} "
                         f"{_fmt(r.get('objective_error_m_s2'), '{:.2g}'):>6} "
                         f"{_fmt((r.get('ga_best') or {}).get('objective_m_s2')):>9}   "
                         + ("-" if p is None else f"{p['a']:.4g}, {p['b']:.4g}"))
        lines.append("")
    t4 = d["table4"]
    loads = t4[0]["loads_Nm"]
    lines.append("Table 4 analogue: RMS acceleration along the line of action (m/s^2)")
    lines.append(f"{'load N m':<10}" + "".join(f"{r['name'][:14]:>15}" for r in t4))
    for i, T in enumerate(loads):
        lines.append(f"{T:<10g}" + "".join(f"{r['rms_m_s2'][i]:>15.5g}" for r in t4))
    lines.append(f"{'average':<10}" + "".join(f"{r['average_m_s2']:>15.5g}" for r in t4))
    if all(r.get("average_error_m_s2") is not None for r in t4):
        lines.append(f"{'+- error':<10}" + "".join(f"{r['average_error_m_s2']:>15.2g}"
                                                     for r in t4))
        lines.append(f"{'GA grid':<10}" + "".join(f"{r['average_ga_grid_m_s2']:>15.5g}"
                                                    for r in t4))
    c = d.get("claim")
    if c and c.get("summary"):
        lines += ["", f"verdict: {c['verdict']}. {c['summary']}"]
    if c and c.get("holds") is not None:
        lines.append("")
        lines.append(f"claim: full-range optimum lowest average: {c['full_range_lowest_average']}"
                     f"; single-load optima win only near their load: "
                     f"{c['single_load_wins_only_near_own_load']}")
        lines.append("winner per load: " + ", ".join(f"{k}: {v}" for k, v in
                                                      c["winner_per_load"].items()))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import check_scheme, checked
    from gear_twin.core.optimize import schemes
    cfg = checked(load_config(args.config))
    checks.ga_settings(args, cfg)                  # sized before anything is built
    checks.workers_option("--workers", args.workers)
    conds = options.conditions_from_args(args, cfg)
    ctx = options.context_from_args(args, cfg, conds)
    for sch in cfg.schemes:   # every scheme is used: its limits on this pair, naming it
        check_scheme(cfg, ctx.geo, sch.name)
    ver = options.verifier_from_args(args, ctx)
    if args.skip_ga:
        res = schemes.run(ctx, None, skip_ga=True, verifier=ver)
    else:
        with options.evaluator_from_args(args, ctx) as ev:
            res = schemes.run(ctx, ev, population=args.pop, generations=args.generations,
                              seed=args.seed, progress=not args.quiet, verifier=ver)
    out = res.to_dict()
    out["config"] = cfg.source
    emit(args, out, _table(out), finite="the working conditions")
    return 0
