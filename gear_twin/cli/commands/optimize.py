"""``gear-twin optimize``: genetic algorithm over the modification (Eq. 34 objective).

Searches the physical box ``modification.bounds`` (tip relief, crown in um) for the least
weighted mean RMS acceleration along the line of action over the working conditions
(``--loads`` x ``--speeds-rpm`` with ``--weights``; default: the paper's 7 loads at
5000 rpm). Fitness evaluations run on a local process pool (``--workers``, default all
cores), serially (``--workers 1``) or on a Dask cluster (``--scheduler tcp://HOST:PORT``);
the same ``--seed`` gives the same answer on every back end. Progress goes to stderr.

``--objectives rms,pressure,lte,khb`` (two or more of them) runs NSGA-II instead
(:mod:`gear_twin.core.optimize.pareto`) and prints the Pareto front with its knee;
``--mesh-harmonics N`` band-limits the RMS acceleration to the mesh harmonics 1..N.
``--lead-slope-bounds-um LO,HI`` adds the lead slope correction as a third design
variable; ``--robust`` minimises the mean of Eq. 34 over the misalignment / ISO 1328
tolerance distribution (``tolerance`` section; :mod:`gear_twin.core.optimize.robust`) and
reports the best design's mean, 90th percentile and nominal value.

The GA's best distinct candidates (``verification.candidates``, default 20) are then
re-evaluated on a finer grid (and with the FE compliance when its cache exists,
:mod:`gear_twin.core.optimize.verification`); the reported optimum is the best after
verification, printed with its discretisation error next to its value on the GA's grid
and the GA's own best. Candidates equivalent to it (closer than their uncertainty, or in
every amount than ``--tie-tolerance-um`` / the ISO 1328 tolerances) are named and the tie
is broken by the robust mean, then the p90, then the smaller modification.
"""
from __future__ import annotations

import argparse

from gear_twin.cli import checks, options
from gear_twin.cli.main import emit
from gear_twin.limits import OBJECTIVE_NAMES
from gear_twin.units import to_um

HELP = "genetic algorithm over the modification (full working range, Eq. 34)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_conditions_args(parser)
    options.add_ga_args(parser)
    options.add_backend_args(parser)
    options.add_stiffness_arg(parser)
    options.add_mesh_harmonics_arg(parser)
    options.add_verification_args(parser)
    parser.add_argument("--objectives", metavar="LIST", default=None,
                        help="multi-objective NSGA-II over two or more of "
                             f"{', '.join(OBJECTIVE_NAMES)} (default: rms alone, the GA)")
    options.add_misalignment_args(parser, robust=True)
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _table(d: dict) -> str:
    b = d["best"]
    lines = [f"best modification: a = {b['a']:.5g} 1/mm, b = {b['b']:.5g} 1/"
             f"{d['axial_length_unit']}  (tip relief {b['tip_relief_um']:.2f} um, "
             f"crown {b['crown_um']:.2f} um, lead slope {b['lead_slope_um']:.2f} um)",
             f"objective (Eq. 34{', robust mean' if d.get('robust') else ''}): "
             f"{d['objective_m_s2']:.5g} m/s^2" + _error(d)]
    lines += _verification_lines(d)
    rob = d.get("robust")
    if rob:
        lines.append(f"robust over {len(rob['points'])} points: mean "
                     f"{rob['robust_mean_m_s2']:.5g}, p90 {rob['robust_p90_m_s2']:.5g}, "
                     f"std {rob['robust_std_m_s2']:.3g}, nominal {rob['nominal_m_s2']:.5g}"
                     f" m/s^2")
    lines += [
             f"{'torque N m':>12} {'speed rpm':>10} {'weight':>8} {'RMS m/s^2':>12}"]
    for c, x in zip(d["conditions"], d["per_load_rms_m_s2"]):
        lines.append(f"{c['torque_Nm']:>12g} {c['speed_rpm']:>10g} {c['weight']:>8.4f} "
                     f"{x:>12.5g}")
    lines.append(f"{d['evaluations']} evaluations, {d['generations']} generations x "
                 f"{d['population']}, seed {d['seed']}, {d['backend']} ({d['workers']} "
                 f"workers), {d['elapsed_s']:.1f} s")
    return "\n".join(lines)


def _error(d: dict) -> str:
    if d.get("objective_error_m_s2") is None:
        return ""
    return f" +- {d['objective_error_m_s2']:.2g} (discretisation)"


def _verification_lines(d: dict) -> list[str]:
    v = d.get("verification")
    if not v:
        return []
    s, b, g = v["settings"], v["best"], v["ga_best"]
    fg, gg = s["fine_grid"], s["ga_grid"]
    grid = (f"{fg['positions_per_mesh_cycle']} x {fg['points_per_contact_line']}"
            + (" + FE" if s["fe"] else ""))
    lines = [f"verified: {len(v['candidates'])} distinct GA candidates re-evaluated on "
             f"{grid} (GA grid {gg['positions_per_mesh_cycle']} x "
             f"{gg['points_per_contact_line']}; FE: {s['fe_status']}) in "
             f"{v['elapsed_s']:.1f} s",
             f"  reported optimum: {b['objective']['value_m_s2']:.5g} m/s^2 verified, "
             f"{b['objective']['ga_grid_m_s2']:.5g} on the GA grid (GA rank {b['ga_rank']})",
             f"  the GA's best (tip relief {g['tip_relief_um']:.2f} um, crown "
             f"{g['crown_um']:.2f} um): {g['objective']['value_m_s2']:.5g} m/s^2 verified "
             f"(rank {g['rank']}), {g['objective']['ga_grid_m_s2']:.5g} on the GA grid"]
    if v["equivalent_ranks"]:
        tol = s["tie_tolerance_um"]
        lines.append(f"  equivalent to the best verified: ranks {v['equivalent_ranks']} "
                     f"(tie tolerance {tol['source']}: tip relief {tol['tip_relief']:.3g}, "
                     f"crown {tol['crown']:.3g} um, or within the uncertainty)")
        for c in v["comparisons"]:
            if c["outcome"] == "tied":
                lines.append(f"  tie {c['first']} / {c['second']}: {c['preferred']} "
                             f"preferred by {c['tie_break']}")
    return lines


def _front_table(d: dict) -> str:
    from gear_twin.core.optimize import OBJECTIVES
    keys = [OBJECTIVES[n][0] for n in d["objectives"]]
    lines = [f"Pareto front (NSGA-II, {len(d['front'])} non-dominated of {d['evaluations']} "
             f"evaluations, {d['population']} x {d['generations']}, seed {d['seed']}, "
             f"{d['backend']} ({d['workers']} workers), {d['elapsed_s']:.1f} s)",
             f"{'tip um':>8} {'crown um':>9} " + " ".join(f"{k:>24}" for k in keys)]
    for i, p in enumerate(d["front"]):
        lines.append(f"{p['tip_relief_um']:>8.2f} {p['crown_um']:>9.2f} " +
                     " ".join(f"{p[k]:>24.5g}" for k in keys) +
                     ("   <- knee" if i == d["knee_index"] else ""))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.core.optimize import RobustObjective, optimize, optimize_pareto, parse_objectives
    cfg = options.config_with_misalignment_args(
        args, options.config_with_band(args, checked(load_config(args.config))))
    checks.ga_settings(args, cfg)                  # sized before anything is built
    checks.workers_option("--workers", args.workers)
    names = parse_objectives(args.objectives) if args.objectives is not None else ("rms",)
    conds = options.conditions_from_args(args, cfg)
    ctx = options.context_from_args(args, cfg, conds)
    robust = RobustObjective(ctx) if args.robust else None
    run_ctx = robust.context() if robust else ctx
    verifier = options.verifier_from_args(args, run_ctx) if names == ("rms",) else None
    if names != ("rms",):
        with options.evaluator_from_args(args, run_ctx) as ev:
            res = optimize_pareto(run_ctx, names, evaluator=ev, population=args.pop,
                                  generations=args.generations, seed=args.seed,
                                  progress=not args.quiet)
        out = res.to_dict()
        out.update({"config": cfg.source, "stiffness": ctx.provider.name,
                    "mesh_harmonics": cfg.objective.mesh_harmonics,
                    "rms_is_robust_mean": robust is not None})
        emit(args, out, _front_table(out))
        return 0
    with options.evaluator_from_args(args, run_ctx) as ev:
        res = optimize(run_ctx, evaluator=ev, population=args.pop,
                       generations=args.generations, seed=args.seed, progress=not args.quiet)
    res = res.verified(verifier)
    out = res.to_dict()
    if robust:      # the reported design once more on the fine grid, with its nominal
        out["robust"] = verifier.fine.robust.evaluate(
            res.verification.best.evaluation.physical).to_dict()
    out.update({"config": cfg.source, "stiffness": ctx.provider.name,
                "axial_length_unit": cfg.modification.axial_length_unit,
                "bounds_um": {"tip_relief": [to_um(v) for v in cfg.modification.tip_relief_bounds],
                              "crown": [to_um(v) for v in cfg.modification.crown_bounds],
                              "lead_slope": [to_um(v) for v in
                                             cfg.misalignment.lead_slope_bounds]},
                "misalignment": ctx.pair.misalignment.to_dict()})
    emit(args, out, _table(out), finite="the working conditions")
    return 0
