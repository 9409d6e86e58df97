"""``gear-twin import-csv``: a measured grating log (CSV) -> rosbag2 MCAP with the twin's topics.

The output is checked before the file is read (an existing bag needs ``--force``, and
only a bag gear_twin wrote is replaced). While the bag is written a progress bar on
stderr shows rows, rows/s and the ETA (:class:`RowProgress`: rewritten in place on a
terminal, a line every 2 s otherwise). Ctrl-C or SIGTERM during the writing leaves the bag
marked partial in its metadata (``gear_twin.partial``), during the reading nothing.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

from gear_twin.cli import checks
from gear_twin.cli.main import emit
from gear_twin.errors import GearTwinError
from gear_twin.limits import (ANGLE_UNITS, DEFAULT_DRIVE_RATE_HZ, SPEED_UNITS, TIME_UNITS,
                              TORQUE_UNITS)
from gear_twin.runtime.progress import progress

#: the highest --drive-rate (Hz): a drive message per log row of a 1 MHz log at most
MAX_DRIVE_RATE_HZ = 1e6
HELP = "import a measured grating log (CSV) into a rosbag2 MCAP bag (docs/measured-data.md)"


def _ascii(table):
    return [k for k in table if k.isascii() and " " not in k]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the grating log (CSV, see "
                        "docs/measured-data.md)")
    parser.add_argument("--out", metavar="BAG", required=True,
                        help="output rosbag2 directory (MCAP storage)")
    parser.add_argument("--time-unit", choices=_ascii(TIME_UNITS), default=None,
                        help="unit of the time column (overrides the '# units:' header)")
    parser.add_argument("--angle-unit", choices=_ascii(ANGLE_UNITS), default=None,
                        help="unit of the pinion and gear columns (overrides the header)")
    parser.add_argument("--torque-unit", choices=_ascii(TORQUE_UNITS), default=None,
                        help="unit of the torque columns (overrides the header)")
    parser.add_argument("--speed-unit", choices=_ascii(SPEED_UNITS), default=None,
                        help="unit of the speed columns (overrides the header)")
    parser.add_argument("--teeth", nargs=2, type=int, metavar=("Z1", "Z2"), default=None,
                        help="tooth numbers pinion gear (default: the file's '# teeth:' "
                             "line, else the config's pair)")
    parser.add_argument("--drive-rate", type=float, default=DEFAULT_DRIVE_RATE_HZ,
                        metavar="HZ", help="rate of the /rig/drive and /clock messages "
                                           f"(default {DEFAULT_DRIVE_RATE_HZ:g} Hz)")
    parser.add_argument("--no-unwrap", action="store_true",
                        help="keep the angles as logged (default: unwrap angles that "
                             "wrap at one revolution)")
    parser.add_argument("--decimal-comma", action="store_true",
                        help="numbers use a decimal comma (0,125; the delimiter is then "
                             "';', tab or blanks)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing bag gear_twin wrote (never a folder "
                             "holding other files)")


class RowProgress:
    """A progress bar on stderr: ``import-csv: [#####.....]  45%  450000/1000000 rows  310000 rows/s
    ETA 1.8 s``; in place on a terminal, else one line per ``period_s``."""

    def __init__(self, label: str, stream=None, period_s: float = 2.0) -> None:
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.period = 0.1 if self.tty else period_s
        self.t0: float | None = None        # the first call starts the clock
        self.last = -1e9
        self.lines = 0

    def text(self, done: int, total: int, now: float) -> str:
        frac = min(1.0, done / total) if total else 1.0
        dt = max(now - (self.t0 if self.t0 is not None else now), 1e-9)
        rate = done / dt
        eta = f"{(total - done) / rate:.1f} s" if rate > 0 else "-"
        bar = "#" * int(round(20 * frac))
        return (f"gear-twin: {self.label}: [{bar:<20}] {100 * frac:3.0f}%  {done}/{total} "
                f"rows  {rate:,.0f} rows/s  ETA {eta}")

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if self.t0 is None:
            self.t0 = now
        final = done >= total
        if not final and now - self.last < self.period:
            return
        self.last = now
        line = self.text(done, total, now)
        self.stream.write(("\r" + line + ("\n" if final else "")) if self.tty
                          else line + "\n")
        self.stream.flush()
        self.lines += 1


def _terminate(signum, frame):    # SIGTERM ends the import like Ctrl-C
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:


    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.io import read_csv, with_teeth, write_bag
    from gear_twin.io.bag import PARTIAL_KEY, custom_data, preflight
    preflight(args.out, args.force)
    checks.teeth_pair("--teeth", args.teeth)
    if not 0 < args.drive_rate <= MAX_DRIVE_RATE_HZ:   # sizes the drive bins: bound it
        raise GearTwinError(f"--drive-rate {args.drive_rate:g}: must be in (0, "
                            f"{MAX_DRIVE_RATE_HZ:g}] Hz")
    log = read_csv(args.file, time_unit=args.time_unit, angle_unit=args.angle_unit,
                   torque_unit=args.torque_unit, speed_unit=args.speed_unit,
                   teeth=args.teeth, unwrap=not args.no_unwrap,
                   decimal="," if args.decimal_comma else ".")
    teeth_source = "option" if args.teeth else "file"
    if log.teeth is None:
        log = with_teeth(log, checked(load_config(args.config)).pair.teeth)
        teeth_source = "config"
    progress(f"import-csv: {log.n} rows, {log.duration_s:.3f} s at "
             f"{log.sample_rate_hz:.1f} Hz from {args.file}; writing {args.out}")
    bar = RowProgress("import-csv")
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        res = write_bag(log, args.out, drive_rate_hz=args.drive_rate, overwrite=args.force,
                        progress=bar)
    except KeyboardInterrupt:
        if PARTIAL_KEY in custom_data(args.out):
            progress(f"import-csv: interrupted: {args.out} is marked partial in its "
                     f"metadata ({PARTIAL_KEY}); run again with --force to replace it")
        else:
            progress(f"import-csv: interrupted before the bag was written: {args.out} "
                     f"not written")
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    data = {"csv": str(args.file), "bag": res["bag"], "rows": log.n,
            "duration_s": log.duration_s, "sample_rate_hz": log.sample_rate_hz,
            "teeth": list(log.teeth), "teeth_from": teeth_source, "units": dict(log.units),
            "columns": [c for c in ("torque", "brake_torque", "speed", "gear_speed")
                        if getattr(log, {"torque": "torque_Nm",
                                         "brake_torque": "brake_torque_Nm",
                                         "speed": "speed_rad_s",
                                         "gear_speed": "gear_speed_rad_s"}[c]) is not None],
            "messages": res["messages"], "notes": log.meta.get("import_notes", "")}
    units = " ".join(f"{k}={v}" for k, v in log.units.items())
    table = "\n".join([
        f"bag          {res['bag']}",
        f"rows         {log.n}  ({log.duration_s:.3f} s at {log.sample_rate_hz:.1f} Hz)",
        f"units        {units}",
        f"teeth        {log.teeth[0]} / {log.teeth[1]}  (from the {teeth_source})",
        "messages     " + ", ".join(f"{k} {v}" for k, v in res["messages"].items()),
    ] + ([f"notes        {data['notes']}"] if data["notes"] else []))
    emit(args, data, table)
    return 0
