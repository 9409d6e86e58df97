"""Record the FE reference of the slice calibration: the unmodified pair's FE TVMS mean and
|h1..h8| at the calibration loads, for the embedded default config (or --config).

    .venv/bin/python scripts/record_fe_reference.py [--config file.yaml] [OUT.json]

Default OUT: test/data/slice_calibration_fe_reference.json, read by
test/test_slice_calibration.py's default-run check of the slice_compliance constants (one
Gauss-Newton step from them must stay below their standard errors). Rerun it whenever the
FE model, its mesh settings or the LTCA discretisation change (the slow test compares the
record with a fresh FE build), then refit with ``gear-twin fe-compliance --calibrate``.
Builds the FE (about a minute; cached in $GEAR_TWIN_CACHE / ~/.cache/gear_twin).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from gear_twin.config.loader import load_config
from gear_twin.core.calibration_reference import fe_reference, write_record

DEFAULT = Path(__file__).resolve().parents[1] / "test" / "data" / \
    "slice_calibration_fe_reference.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None)
    parser.add_argument("out", nargs="?", default=str(DEFAULT))
    args = parser.parse_args()
    write_record(args.out, fe_reference(load_config(args.config)))
    print(args.out)


if __name__ == "__main__":
    main()
