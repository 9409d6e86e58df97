#!/usr/bin/env python3
"""Regenerate the README figures under docs/figures/ (committed PNGs).

    python scripts/readme_figures.py                     # compute a report, then copy
    python scripts/readme_figures.py --from-report reports/demo   # copy from `make demo`
    make figures                                          # the same as the first line

The figures are the report's (:mod:`gear_twin.report.builder`; one module per section
under :mod:`gear_twin.report.sections`):

* ``docs/figures/lte_curves.png``   — LTE unmodified vs modified at 100/300/400 N·m
  (the paper's Figs. 14–16);
* ``docs/figures/objective_map.png`` — the objective (Eq. 34) over the (tip relief,
  crown) plane with the optima;
* ``docs/figures/accel.png``         — LOA acceleration over a mesh period per load and
  scheme (Figs. 20–26), our GA schemes.

Without ``--from-report`` a full report (GA with the config's settings, process-pool
evaluator, no twin) is built in a temporary folder first: about a minute or two on two
cores. ``--quick`` uses the report's quick mode (seconds; coarse — not for the README).
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = {"lte_curves": "lte_curves.png", "objective_map": "objective_map.png",
           "accel_ours": "accel.png"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from-report", metavar="DIR", help="copy from an existing report folder")
    p.add_argument("--out", metavar="DIR", default=str(ROOT / "docs" / "figures"))
    p.add_argument("--quick", action="store_true", help="quick report (coarse)")
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = None
    src = Path(args.from_report) if args.from_report else None
    if src is None:
        from gear_twin.report.builder import build_report
        tmp = tempfile.mkdtemp(prefix="gear_twin_figures_")
        src = Path(tmp)
        build_report(out_dir=src, quick=args.quick,
                     progress=lambda m: print(m, file=sys.stderr))
    missing = [f"fig_{k}.png" for k in FIGURES if not (src / f"fig_{k}.png").is_file()]
    if missing:
        print(f"readme_figures: {src} lacks {', '.join(missing)}", file=sys.stderr)
        return 2
    for key, name in FIGURES.items():
        shutil.copyfile(src / f"fig_{key}.png", out / name)
        print(f"{out / name}")
    if tmp:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
