"""``gear-twin report``: the HTML report with figures (Table 3 / 4 analogues, Figs. 11-26)."""
from __future__ import annotations

import argparse
import os

from gear_twin.cli import checks
from gear_twin.cli.main import emit
from gear_twin.runtime.progress import progress

HELP = ("HTML report with PNG figures: geometry, TCA, LTE, TVMS, LOA acceleration, "
        "Table 3/4 analogues, objective map, measured vs simulated")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", default="reports/latest",
                        help="output folder (index.html, report.json, fig_*.png; default "
                             "reports/latest)")
    parser.add_argument("--measured", metavar="BAG", default=None,
                        help="a measured bag (gear-twin import-csv) for the measured-vs-"
                             "simulated section")
    parser.add_argument("--simulated", metavar="BAG", default=None,
                        help="the simulated bag to compare it with (default: the core "
                             "LTCA of the LTE-experiment scheme)")
    parser.add_argument("--quick", action="store_true",
                        help="coarse grids and a token GA (seconds instead of minutes)")
    parser.add_argument("--schemes-json", metavar="FILE", default=None,
                        help="reuse saved GA results instead of running the GAs: the demo's "
                             "<report folder>/schemes.json or `gear-twin schemes --json`")
    parser.add_argument("--no-pdf", action="store_true",
                        help="skip report.pdf (the page as a PDF, for filing; --quick never "
                             "writes it)")
    parser.add_argument("--no-ga", action="store_true",
                        help="skip the GA (no Table 3 analogue; the paper's schemes only)")
    parser.add_argument("--backend", choices=("serial", "pool", "dask"), default=None,
                        help="evaluator back end for the GA and the objective map "
                             "(default: pool, serial with --quick)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="process-pool size (default: the number of cores, at most 2 "
                             "unless given)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                        help="Dask scheduler for --backend dask")


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.core.optimize import EvaluationContext, Evaluator
    from gear_twin.report import POOL_WORKERS, build_report, read_schemes_json
    checks.workers_option("--workers", args.workers)
    cfg = checked(load_config(args.config))
    saved = None if args.schemes_json is None else read_schemes_json(args.schemes_json, cfg)
    evaluator = None
    backend = args.backend or ("serial" if args.quick else "pool")
    if backend != "serial" or args.workers:
        workers = args.workers or min(POOL_WORKERS, os.cpu_count() or 1)
        evaluator = Evaluator(EvaluationContext.from_config(cfg), backend=backend,
                              workers=workers, scheduler=args.scheduler)
    try:
        res = build_report(cfg, args.out, quick=args.quick, measured=args.measured,
                           simulated=args.simulated, evaluator=evaluator,
                           run_ga=not args.no_ga, progress=progress, pdf=False if args.no_pdf else None,
                           schemes_result=saved)
    finally:
        if evaluator is not None:
            evaluator.close()
    data = {"answer": res["answer"], "html": res["html"], "json": res["json"],
            "figures": res["figures"], "skipped": res["skipped"]}
    lines = list(res["answer"]) + ["", f"report     {res['html']}", f"numbers    {res['json']}",
             f"figures    {len(res['figures'])} PNG files in {args.out}"]
    lines += [f"skipped    {k}: {v}" for k, v in res["skipped"].items()]
    emit(args, data, "\n".join(lines))
    return 0
