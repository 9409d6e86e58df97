"""Discretisation study of the Eq. 34 objective: designs × LTCA grids (docs/ltca-tvms.md §5).

For every grid (positions per mesh cycle × cells per contact line) the compliance is
built once and the Eq. 34 objective (the config's working conditions: 7 loads 100–400
N·m, 5000 rpm) of each design evaluated; the table gives the objective (m/s²) and its
deviation from the last (finest) grid, and the median time of one cold candidate
evaluation per grid (three-load TVMS fit + the 7-load objective; the machine's load
goes with it).

Designs: the unmodified pair, the paper's four schemes (printed a, b), our four Table 3
optima (the README's GA optima at the old 48 × 24 grid, fixed here so that every grid
sees the same flanks) and the robust optimum (tip relief 0, crown 36.9 µm, lead slope
+4.6 µm; its nominal objective).

    python -m gear_twin.benchmarks.grid_study [--grids 48x24,48x48,96x96] [--designs ...]
        [--layout fixed --no-subcell]      # the model before the rolling grid

``--layout fixed --no-subcell`` switch the contact grid back to fixed axial cells and the
cells to their centre gaps (one layout per process: the grids are cached).

    python -m gear_twin.benchmarks.grid_study --speed [--grids 48x24,48x48,48x96] [--cpu]

the cost per grid of a plain and of a robust candidate on the reference path (every mesh
position of the contact solver from the all-active start, every Newton step in p and every
gap from C p: ``ltca.WARM_POSITIONS``, ``SQRT_STEP``, ``ACTIVE_GAPS`` off; ``from_physical``
from its chord guesses, ``physical.TABLE_GUESS`` off; the robust nodes through the full
``LtcaResult``s one after the other, ``robust.LEAN_NODES`` off; the TVMS fit through
``LtcaResult``s, ``pair.LEAN_FIT`` off; the harmonic balance in complex form,
``harmonic_balance.REAL_FORM`` off; one kernel thread), on the fast path on one kernel
thread and on the fast path (the defaults), alternating, new designs every repeat, in one
process (:func:`speed`).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from gear_twin.config import load_config
from gear_twin.core import GearGeometry, GearPair
from gear_twin.core import pair as pair_mod
from gear_twin.core.contact import compliance, contact_grid, kernel_threads, ltca
from gear_twin.core.dynamics import harmonic_balance
from gear_twin.core.flank import Modification, PhysicalModification, physical
from gear_twin.core.optimize import EvaluationContext, RobustObjective, evaluate, robust
from gear_twin.errors import GearTwinError
from gear_twin.units import UM

#: (a, b) of the designs; "robust" is physical (see module docstring)
DESIGNS = {
    "unmodified": (0.0, 0.0),
    "scheme1": (1.048e-2, 1.840e-3), "scheme2": (8.600e-3, 3.950e-3),
    "scheme3": (8.540e-3, 4.890e-3), "scheme4": (7.450e-3, 2.540e-3),
    "opt100": (2.61e-4, 3.28e-4), "opt300": (1.54e-3, 1.04e-3),
    "opt400": (7.43e-4, 1.24e-3), "opt_full": (4.67e-4, 1.30e-3),
    "robust": None,
}
ROBUST_PHYSICAL = (0.0, 36.9 * UM, 4.6 * UM)     # tip relief, crown, lead slope (m)
DEFAULT_GRIDS = "48x16,48x24,48x32,48x40,48x48,48x64,48x96,96x96"


def design(name: str, pair: GearPair):
    """The modification of a design name on ``pair``."""
    if name not in DESIGNS:
        raise GearTwinError(f"--designs = {name}: unknown (one of {', '.join(DESIGNS)})")
    if DESIGNS[name] is None:
        t, c, s = ROBUST_PHYSICAL
        return pair.from_physical(PhysicalModification(t, c, lead_slope=s))
    return Modification(*DESIGNS[name])


def parse_grids(text: str) -> list[tuple[int, int]]:
    """'48x24,96x96' -> [(48, 24), (96, 96)]."""
    out = []
    for item in text.split(","):
        try:
            n, m = (int(v) for v in item.lower().split("x"))
        except ValueError:
            raise GearTwinError(f"--grids = {item}: expected POSITIONSxCELLS, e.g. 48x48"
                                ) from None
        out.append((n, m))
    return out


def run(grids, names, cfg=None) -> dict:
    """{grid: {"objective": {design: m/s²}, "ms": median ms per candidate}}."""
    cfg = cfg or load_config()
    geo = GearGeometry.from_config(cfg)
    out = {}
    for n, m in grids:
        pair = GearPair(cfg, geo).with_discretisation(n, m)
        ctx = EvaluationContext.from_config(cfg, pair=pair)
        obj, times = {}, []
        for name in names:
            mod = design(name, pair)
            t0 = time.perf_counter()
            obj[name] = float(evaluate(mod, ctx).objective)
            times.append(time.perf_counter() - t0)
        out[f"{n}x{m}"] = {"objective": obj, "ms": 1e3 * statistics.median(times)}
    return out


def time_candidates(ctx, rob, plain_design, robust_design, clock=time.perf_counter
                    ) -> tuple[float, float]:
    """Seconds (wall; ``clock=time.process_time``: CPU) of one plain Eq. 34 candidate
    (``plain_design`` on ``ctx``) and of one robust candidate (``robust_design`` through
    ``rob``), timed back to back."""
    t0 = clock()
    evaluate(plain_design, ctx)
    t1 = clock()
    rob.evaluation(robust_design)
    return t1 - t0, clock() - t1


def cost(grids, repeats: int = 7, cfg=None) -> list[dict]:
    """Per grid and model (before: fixed cells, centre gaps; after: rolling cells, partial
    contact), in one process: the median time (ms) of a plain Eq. 34 candidate and of a
    robust one (``tolerance.points`` nodes), new designs each repeat (as
    benchmarks.ltca.robust_figures)."""
    cfg = cfg or load_config()
    geo = GearGeometry.from_config(cfg)
    rng = np.random.default_rng(11)
    rows = []
    for model, layout, sub in (("before", "fixed", False), ("after", "rolling", True)):
        contact_grid.LAYOUT, ltca.SUBCELL = layout, sub
        for n, m in grids:
            compliance.clear_cache()
            contact_grid._build.cache_clear()
            pair = GearPair(cfg, geo).with_discretisation(n, m)
            ctx = EvaluationContext.from_config(cfg, pair=pair)
            rob = RobustObjective(ctx)
            designs = [PhysicalModification(float(t) * UM, float(c) * UM) for t, c in
                       zip(rng.uniform(1, 30, 2 * repeats + 1),
                           rng.uniform(5, 60, 2 * repeats + 1))]
            evaluate(designs[-1], ctx)
            rob.evaluation(designs[-1])                 # warm up
            plain, robust = [], []
            for i in range(repeats):
                tp, tr = time_candidates(ctx, rob, designs[2 * i], designs[2 * i + 1])
                plain.append(tp)
                robust.append(tr)
            rows.append({"model": model, "grid": f"{n}x{m}",
                         "plain_ms": 1e3 * statistics.median(plain),
                         "robust_ms": 1e3 * statistics.median(robust)})
    contact_grid.LAYOUT, ltca.SUBCELL = "rolling", True
    base = rows[0]
    for r in rows:
        r["plain_ratio"] = r["plain_ms"] / base["plain_ms"]
        r["robust_ratio"] = r["robust_ms"] / base["robust_ms"]
    return rows


PATHS = ("reference", "one_thread", "fast")


def _paths(path: str, threads_env: str | None = None) -> None:
    """Switch to ``path`` of :data:`PATHS`: "reference" (every switch of the module doc
    off, one kernel thread), "one_thread" (the fast path on one kernel thread: what a GA
    pool worker runs) or "fast" (the defaults). ``threads_env``: the user's
    GEAR_TWIN_LTCA_THREADS (None: unset), in force on the fast path."""
    fast = path != "reference"
    ltca.WARM_POSITIONS = ltca.SQRT_STEP = ltca.ACTIVE_GAPS = physical.TABLE_GUESS = fast
    robust.LEAN_NODES = harmonic_balance.REAL_FORM = pair_mod.LEAN_FIT = fast
    threads = threads_env if path == "fast" else "1"
    if threads is None:
        os.environ.pop(kernel_threads.THREADS_VAR, None)
    else:
        os.environ[kernel_threads.THREADS_VAR] = threads


def speed(grids, repeats: int = 7, cfg=None, clock=time.perf_counter) -> list[dict]:
    """Per grid: medians (ms) of a plain Eq. 34 candidate and of a robust one
    (``tolerance.points`` nodes) on the reference path, on the fast path on one kernel
    thread and on the fast path (:data:`PATHS`, :func:`_paths`), the three alternating
    candidate by candidate (new designs every repeat; every path sees the same designs'
    distribution), and their ratios, measured in the same run (``clock``: wall time, or
    ``time.process_time`` for CPU time on a shared machine)."""
    cfg = cfg or load_config()
    geo = GearGeometry.from_config(cfg)
    rng = np.random.default_rng(13)
    threads_env = os.environ.get(kernel_threads.THREADS_VAR)
    rows = []
    try:
        threads = kernel_threads.threads()
        for n, m in grids:
            pair = GearPair(cfg, geo).with_discretisation(n, m)
            ctx = EvaluationContext.from_config(cfg, pair=pair)
            rob = RobustObjective(ctx)
            designs = iter([PhysicalModification(float(t) * UM, float(c) * UM) for t, c in
                            zip(rng.uniform(1, 30, 6 * repeats + 3),
                                rng.uniform(5, 60, 6 * repeats + 3))])
            for path in PATHS:          # warm up every path
                _paths(path, threads_env)
                rob.evaluation(next(designs))
            t = {(path, kind): [] for path in PATHS for kind in ("plain", "robust")}
            for _ in range(repeats):
                for path in PATHS:
                    _paths(path, threads_env)
                    tp, tr = time_candidates(ctx, rob, next(designs), next(designs), clock)
                    t[path, "plain"].append(tp)
                    t[path, "robust"].append(tr)
            med = {k: 1e3 * statistics.median(v) for k, v in t.items()}
            rows.append({"grid": f"{n}x{m}", "max_cells": int(pair.compliance.max_cells),
                         "threads": threads,
                         "plain_reference_ms": med["reference", "plain"],
                         "plain_one_thread_ms": med["one_thread", "plain"],
                         "plain_fast_ms": med["fast", "plain"],
                         "robust_reference_ms": med["reference", "robust"],
                         "robust_one_thread_ms": med["one_thread", "robust"],
                         "robust_fast_ms": med["fast", "robust"],
                         "plain_ratio": med["reference", "plain"] / med["fast", "plain"],
                         "robust_ratio": med["reference", "robust"] / med["fast", "robust"],
                         "plain_thread_ratio": med["one_thread", "plain"] /
                         med["fast", "plain"],
                         "robust_thread_ratio": med["one_thread", "robust"] /
                         med["fast", "robust"]})
    finally:
        _paths("fast", threads_env)
    return rows


def speed_markdown(rows: list[dict]) -> str:
    """The rows of :func:`speed` as the tables of docs/ltca-tvms.md §5.4 / §5.9."""
    lines = ["| grid | cells / position | plain: reference | plain: one thread | plain: fast "
             "| ratio | robust: reference | robust: one thread | robust: fast | ratio |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['grid'].replace('x', ' × ')} | {r['max_cells']} "
                     f"| {r['plain_reference_ms']:.1f} ms | {r['plain_one_thread_ms']:.1f} ms "
                     f"| {r['plain_fast_ms']:.1f} ms | {r['plain_ratio']:.2f} "
                     f"| {r['robust_reference_ms']:.1f} ms | {r['robust_one_thread_ms']:.1f} ms "
                     f"| {r['robust_fast_ms']:.1f} ms | {r['robust_ratio']:.2f} |")
    return "\n".join(lines)


def markdown(res: dict, names) -> str:
    """The table: one row per grid, one column per design (value and % vs the last grid)."""
    ref = list(res.values())[-1]["objective"]
    head = "| grid | " + " | ".join(names) + " | ms / candidate |"
    lines = [head, "|---|" + "---:|" * (len(names) + 1)]
    for g, row in res.items():
        cells = [f"{row['objective'][d]:.1f} ({100 * (row['objective'][d] / ref[d] - 1):+.1f} %)"
                 for d in names]
        lines.append(f"| {g} | " + " | ".join(cells) + f" | {row['ms']:.0f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gear_twin.benchmarks.grid_study")
    ap.add_argument("--grids", default=DEFAULT_GRIDS)
    ap.add_argument("--designs", default=",".join(DESIGNS))
    ap.add_argument("--layout", choices=("rolling", "fixed"), default="rolling")
    ap.add_argument("--no-subcell", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cost", action="store_true",
                    help="cost per candidate, before / after, per grid (one run)")
    ap.add_argument("--speed", action="store_true",
                    help="cost per candidate, reference / fast path, per grid (one run)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--cpu", action="store_true",
                    help="--speed in CPU time (process_time) instead of wall time")
    args = ap.parse_args(argv)
    if args.speed:
        rows = speed(parse_grids(args.grids if args.grids != DEFAULT_GRIDS
                                 else "48x24,48x48,48x96"), max(1, args.repeats),
                     clock=time.process_time if args.cpu else time.perf_counter)
        print(json.dumps(rows, indent=1) if args.json else speed_markdown(rows))
        return 0
    if args.cost:
        rows = cost(parse_grids(args.grids if args.grids != DEFAULT_GRIDS else "48x24,48x48"))
        for r in rows:
            print(json.dumps(r) if args.json else
                  f"{r['model']:6s} {r['grid']:6s} plain {r['plain_ms']:7.1f} ms "
                  f"({r['plain_ratio']:.2f}x)  robust {r['robust_ms']:7.1f} ms "
                  f"({r['robust_ratio']:.2f}x)")
        return 0
    contact_grid.LAYOUT = args.layout
    ltca.SUBCELL = not args.no_subcell
    names = args.designs.split(",")
    res = run(parse_grids(args.grids), names)
    print(json.dumps(res, indent=1) if args.json else markdown(res, names))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
