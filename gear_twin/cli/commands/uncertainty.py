"""``gear-twin uncertainty``: the recommendation under the parameters the paper does not publish.

Takes our GA optima (the Table 3 analogue: ``--schemes-json FILE`` from ``gear-twin
schemes --json``, or four GA runs with ``--pop/--generations/--seed`` here) and
re-evaluates them (Eq. 34) with each unpublished parameter at the plausible values of
``uncertainty:`` in the config (Sainsot h_f, face coupling, slice direction, support
damping, tilt stiffness, mesh damping ξ, the printed vs the consistent torsion projection
of Eq. 13; :mod:`gear_twin.core.optimize.uncertainty`). Prints the recommended design's
objective per variant, its band, the tornado and "the claim holds under k of n variants";
``--plot FILE.png`` writes the tornado chart.
"""
from __future__ import annotations

import argparse

from gear_twin.cli import options
from gear_twin.cli.checks import plot_path
from gear_twin.cli.main import emit
from gear_twin.errors import DataError, GearTwinError
from gear_twin.limits import RECOMMENDED_VARIANT as RECOMMENDED
from gear_twin.limits import UNCERTAINTY_PARAMETERS as PARAMETERS

HELP = "the recommended design and the paper's claim under the unpublished parameters"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--schemes-json", metavar="FILE", default=None,
                        help="designs from `gear-twin schemes --json` (its table3 rows); "
                             "default: run the four GAs here")
    parser.add_argument("--parameters", metavar="LIST", default=None,
                        help=f"vary only these (default all: {', '.join(PARAMETERS)})")
    parser.add_argument("--recommended", default=RECOMMENDED, metavar="NAME",
                        help=f"the recommended design among the rows (default {RECOMMENDED})")
    parser.add_argument("--plot", metavar="FILE.png", default=None,
                        help="write the tornado chart to this PNG")
    options.add_conditions_args(parser)
    options.add_ga_args(parser)
    options.add_backend_args(parser)
    options.add_stiffness_arg(parser)
    options.add_mesh_harmonics_arg(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")

#: largest --schemes-json read (a schemes --json result is ~10 kB)
MAX_SCHEMES_JSON_BYTES = 16 << 20


def _rows_from_file(path: str) -> list:
    from gear_twin.runtime.securefile import load_json
    data = load_json(path, MAX_SCHEMES_JSON_BYTES, "--schemes-json")
    rows = data.get("table3") if isinstance(data, dict) else None
    if not rows:
        raise DataError(f"--schemes-json {path}: has no table3 rows (run `gear-twin schemes "
                        f"--json` without --skip-ga)")
    return rows


def _table(d: dict) -> str:
    lines = [d["statement"], "",
             f"{'variant':<58} {'recommended':>12} {'lowest':>10} {'claim':>6} {'margin':>8}"]
    for v in [d["nominal"]] + d["variants"]:
        lines.append(f"{v['label'][:58]:<58} {v['recommended_m_s2']:>12.4g} "
                     f"{v['lowest']:>10} {'holds' if v['claim_holds'] else 'fails':>6} "
                     f"{100 * v['margin']:>7.2f}%")
    lines += ["", "tornado (recommended design, m/s^2):"]
    for r in d["tornado"]:
        lines.append(f"  {r['label']:<32} {r['low_m_s2']:>9.4g} .. {r['high_m_s2']:<9.4g}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.core.optimize import designs_from_rows, schemes, uncertainty
    from gear_twin.report.sections import write_tornado
    plot = plot_path("--plot", args.plot)       # checked before any work
    cfg = options.config_with_band(args, checked(load_config(args.config)))
    params = None
    if args.parameters is not None:
        params = [p.strip() for p in args.parameters.split(",")]
        bad = [p for p in params if p not in PARAMETERS]
        if bad or not params:
            raise GearTwinError(f"--parameters {args.parameters!r}: unknown {bad[0]!r}; known: "
                                f"{', '.join(PARAMETERS)}" if bad else
                                f"--parameters: give one or more of {', '.join(PARAMETERS)}")
    conds = options.conditions_from_args(args, cfg)
    ctx = options.context_from_args(args, cfg, conds)
    if args.schemes_json:
        rows = _rows_from_file(args.schemes_json)
    else:
        with options.evaluator_from_args(args, ctx) as ev:
            rows = [r.to_dict() for r in schemes.table3(
                ctx, ev, population=args.pop, generations=args.generations, seed=args.seed,
                progress=not args.quiet)]
    designs = designs_from_rows(rows)
    if args.recommended not in designs:
        raise GearTwinError(f"--recommended {args.recommended}: not among the designs "
                            f"({', '.join(designs)})")
    res = uncertainty.study(ctx, designs, args.recommended, params, progress=not args.quiet)
    out = res.to_dict()
    out.update({"config": cfg.source, "stiffness": ctx.provider.name,
                "designs_source": args.schemes_json or "GA runs",
                "mesh_harmonics": cfg.objective.mesh_harmonics})
    if plot:
        out["plot"] = write_tornado(out, plot)
    emit(args, out, _table(out))
    return 0
