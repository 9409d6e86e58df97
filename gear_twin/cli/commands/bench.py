"""``gear-twin bench``: cost of the pieces of the science core (medians and ratios).

Each module in :mod:`gear_twin.benchmarks` provides ``run(repeats) -> dict``; this command
runs them in one process so that ratios (cached vs. uncached, fast vs. reference path) are
measured in the same run. Absolute times on a shared 2-core machine are noisy; the ratios
are the robust figures.
"""
from __future__ import annotations

import argparse
import importlib
import os
import platform
import time

from gear_twin.cli.main import emit
from gear_twin.errors import GearTwinError
from gear_twin.runtime.progress import progress

HELP = "benchmarks of the science core (medians over repeats, ratios in the same run)"
#: most repeats per figure
MAX_REPEATS = 1000
SUITES = ("surfaces", "ltca", "dynamics", "bag_io", "verification")
#: suites run only when asked for with --only (rig needs the loopback netns, ~30 s;
#: fe builds the FE influence of the default pair when it is not cached, ~1-3 min)
OPTIONAL_SUITES = ("rig", "fe", "shafts")
#: modules run right after a suite, reported as their own section (the rig's consumers:
#: estimator + recorder per-sample vs block path, gear_twin.benchmarks.rig_consumers; the
#: whole DAQ -> bridge -> estimator + recorder chain, gear_twin.benchmarks.rig_chain)
WITH_SUITE = {"rig": ("rig_consumers", "rig_chain")}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=7, help="repeats per figure (>= 3)")
    parser.add_argument("--only", choices=SUITES + OPTIONAL_SUITES, action="append",
                        help="run only this suite (repeatable)")
    parser.add_argument("--rig-duration-s", type=float, default=60.0,
                        help="rig suite: seconds of DAQ stream per grating_bridge case "
                             "(1..3600)")


def run(args: argparse.Namespace) -> int:
    if args.repeats < 3:
        raise GearTwinError(f"--repeats {args.repeats}: must be >= 3 for a median")
    if args.repeats > MAX_REPEATS:
        raise GearTwinError(f"--repeats {args.repeats}: must be <= {MAX_REPEATS}")
    if not 1.0 <= args.rig_duration_s <= 3600.0:
        raise GearTwinError(f"--rig-duration-s {args.rig_duration_s}: must be in [1, 3600]")
    out: dict = {"machine": {"python": platform.python_version(),
                             "processor": platform.machine(),
                             "cpus": os.cpu_count()}}
    for name in args.only or SUITES:
        try:
            module = importlib.import_module(f"gear_twin.benchmarks.{name}")
        except ModuleNotFoundError as exc:
            out[name] = {"skipped": f"not available: {exc.name}"}
            continue
        progress(f"bench: {name} ...")
        t0 = time.perf_counter()
        out[name] = (module.run(args.repeats, args.rig_duration_s) if name == "rig"
                     else module.run(args.repeats))
        out[name]["suite_wall_s"] = time.perf_counter() - t0
        for extra in WITH_SUITE.get(name, ()):
            progress(f"bench: {extra} ...")
            t0 = time.perf_counter()
            extra_mod = importlib.import_module(f"gear_twin.benchmarks.{extra}")
            out[extra] = (extra_mod.run(args.repeats, args.rig_duration_s)
                          if extra == "rig_chain" else extra_mod.run(args.repeats))
            out[extra]["suite_wall_s"] = time.perf_counter() - t0
    lines = []
    for suite, figures in out.items():
        if suite == "machine":
            continue
        lines.append(f"[{suite}]")
        for k, v in figures.items():
            lines.append(f"  {k:<44} {v:.6g}" if isinstance(v, float) else f"  {k:<44} {v}")
    emit(args, out, "\n".join(lines))
    return 0
