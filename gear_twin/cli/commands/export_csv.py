"""``gear-twin export-csv``: a bag's gratings (and drive) as a grating-log CSV."""
from __future__ import annotations

import argparse

from gear_twin.cli.main import emit
from gear_twin.runtime.progress import progress

HELP = ("write a bag's /rig/gratings and /rig/drive as a grating-log CSV (the format of "
        "import-csv, docs/measured-data.md)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", metavar="BAG", help="rosbag2 directory (MCAP)")
    parser.add_argument("--out", metavar="FILE.csv", required=True, help="the CSV to write")
    parser.add_argument("--force", action="store_true", help="overwrite an existing file")


def run(args: argparse.Namespace) -> int:

    from gear_twin.io import export_csv
    progress(f"export-csv: {args.bag} -> {args.out}")
    res = export_csv(args.bag, args.out, overwrite=args.force)
    emit(args, res, f"csv      {res['csv']}\nrows     {res['rows']}\n"
                    f"columns  {', '.join(res['columns'])}")
    return 0
