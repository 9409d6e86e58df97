"""Benchmarks of the LTCA / TVMS pieces (``gear-twin bench --only ltca``).

``run(repeats)`` measures, at the default discretisation of the embedded config
(``ltca.positions_per_mesh_cycle`` x ``ltca.points_per_contact_line``), medians over
``repeats`` of

* ``compliance_build_s``: the tooth compliance built from scratch (all caches cleared:
  contact grid, tooth profiles, compliance);
* ``ltca_one_load_s``: one LTCA at one load for a new candidate (TCA gaps + solve);
  ``ltca_solve_s`` / ``ltca_solve_uncoupled_s`` its contact solve alone (TCA gaps
  cached) with the default compliance and with the rim coupling κ = 0, and ``ratio_coupled_over_uncoupled`` (the default couples adjacent tooth
  pairs, so the contact solver factors one dense block per position instead of one per
  pair);
* ``tvms_three_load_s``: a three-load TVMS for a new candidate (the optimizer's call
  :meth:`gear_twin.core.pair.GearPair.tvms`, cached compliance);
* ``tvms_three_load_uncached_s``: the same with the compliance rebuilt every time;
* ``ratio_uncached_over_cached``: the two previous figures divided, measured in the same
  run.

Robust objective (issue 12, Speed), same run, new designs every repeat:

* ``plain_candidate_s``: one nominal Eq. 34 candidate (from_physical, TVMS of the three fit
  loads, harmonic balance at the 7 working conditions);
* ``robust_candidate_s``: one robust candidate of ``tolerance.points`` nodes
  (:class:`gear_twin.core.optimize.robust.RobustObjective`, as the GA calls it);
* ``ratio_robust_over_plain``: the two divided;
* ``ltca_cold_s`` / ``ltca_warm_s``: the three-load LTCA of a design at f_ma = 4 µm
  from the all-active start and warm-started from the aligned solution, and their ratio
  ``ratio_warm_over_cold`` (same loads: the solver's iterations are the difference);
* ``pdas_kernel``: whether the compiled contact-solver kernel ran
  (:mod:`gear_twin.core.contact.pdas_kernel`, numba); with it, ``robust_candidate_numpy_s``
  and ``ltca_cold_numpy_s``: the same robust candidate / cold three-load LTCA with the
  numpy solver (``ltca.USE_KERNEL = False``), and ``ratio_numpy_over_kernel`` (robust
  candidate), in the same loop.

Reference against fast path, same run (:func:`gear_twin.benchmarks.grid_study.speed` at the
default grid, the two alternating candidate by candidate): ``plain_candidate_reference_s``
/ ``robust_candidate_reference_s`` (every mesh position of the contact solver from the
all-active start, every Newton step in p, every gap from C p, ``from_physical`` from its
chord guesses, the robust nodes through full LTCA results one after the other, the TVMS
fit through LTCA results, the harmonic balance in complex form, one kernel thread),
``..._one_thread_s`` (the fast path on one kernel thread: what a GA pool worker runs, the
CPU cost of a candidate), ``..._fast_s`` (the defaults: ``ltca_threads`` kernel threads,
:mod:`gear_twin.core.contact.kernel_threads`), ``ratio_plain_reference_over_fast`` /
``ratio_robust_reference_over_fast`` and ``ratio_plain_one_thread_over_fast`` /
``ratio_robust_one_thread_over_fast`` (what the threads give).

Every repeat uses a different modification (a, b) so that no gap field is cached.
``node_switches()`` (``--nodes``) a plain and a robust candidate per grid with the robust
nodes' switches off and on (docs/ltca-tvms.md §5.8);
``profile_robust()`` (``--profile``) the cProfile of robust candidates of
docs/misalignment.md §5; ``convergence(...)`` is the discretisation study of docs/ltca-tvms.md; ``khb_table()`` and
``robust_table()`` the K_Hβ (LTCA vs ISO 6336-1 method C, three pairs) and robust-objective
tables (docs/misalignment.md, docs/dynamics-optimizer.md §5: ``python -m
gear_twin.benchmarks.ltca --khb`` / ``--robust [--markdown] SCHEMES.json``, the designs read
from a ``gear-twin schemes --json`` output).
"""
from __future__ import annotations

import cProfile
import dataclasses
import io
import pstats
import statistics
import time

import numpy as np

from gear_twin.benchmarks.grid_study import speed, time_candidates
from gear_twin.config import load_config
from gear_twin.core import GearGeometry, GearPair
from gear_twin.core.contact import (Misalignment, build_compliance, compliance, contact_grid,
                                    iso_khb_method_c, ltca as ltca_mod, options_of, solve_many)
from gear_twin.core.dynamics import harmonic_balance
from gear_twin.core.flank import Modification, PhysicalModification, to_physical
from gear_twin.core.optimize import EvaluationContext, RobustObjective, evaluate, robust
from gear_twin.units import from_um


def _candidates(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    # inside the Table 3 box (a 7e-3..1.1e-2 1/mm, b 1.5e-3..5e-3 1/cm)
    return [Modification(float(a), float(b)) for a, b in
            zip(rng.uniform(7e-3, 1.1e-2, n), rng.uniform(1.5e-3, 5e-3, n))]


def _clear_all() -> None:
    compliance.clear_cache()
    cache_clear = getattr(getattr(contact_grid, "_build", None), "cache_clear", None)
    if cache_clear:
        cache_clear()


def run(repeats: int = 7) -> dict:
    """Medians (s) of the LTCA/TVMS pieces and the cached/uncached ratio (module doc)."""
    repeats = max(3, int(repeats))
    cfg = load_config()
    geo = GearGeometry.from_config(cfg)
    npos, ppl = cfg.ltca.positions_per_mesh_cycle, cfg.ltca.points_per_contact_line
    cands = iter(_candidates(4 * repeats + 4))
    # warm up imports and numpy
    opts = options_of(cfg.slice_compliance)
    comp = build_compliance(geo, npos, ppl, opts)
    GearPair(cfg, geo, comp).tvms(next(cands))

    uncoupled = GearPair(cfg, geo, build_compliance(
        geo, npos, ppl, dataclasses.replace(opts, rim_coupling=0.0)))
    build, one, solve, solve_unc, three, three_unc = [], [], [], [], [], []
    for _ in range(repeats):
        _clear_all()
        t = time.perf_counter()
        comp = build_compliance(geo, npos, ppl, opts)
        build.append(time.perf_counter() - t)
        pair = GearPair(cfg, geo, comp)

        mod = next(cands)
        t = time.perf_counter()
        pair.ltca(mod, [cfg.ltca.fit_loads[1]])
        one.append(time.perf_counter() - t)
        for which, out in ((pair, solve), (uncoupled, solve_unc)):   # the solves alone
            g = which.gaps(mod)
            t = time.perf_counter()
            solve_many(which.compliance, g, [cfg.ltca.fit_loads[1]])
            out.append(time.perf_counter() - t)

        mod = next(cands)
        t = time.perf_counter()
        pair.tvms(mod)
        three.append(time.perf_counter() - t)

        mod = next(cands)
        _clear_all()
        t = time.perf_counter()
        GearPair(cfg, geo, build_compliance(geo, npos, ppl, opts)).tvms(mod)
        three_unc.append(time.perf_counter() - t)
    med = statistics.median
    sp = speed([(npos, ppl)], repeats, cfg)[0]
    return {
        **robust_figures(cfg, comp, repeats),
        "ltca_threads": sp["threads"],
        "plain_candidate_reference_s": sp["plain_reference_ms"] * 1e-3,
        "plain_candidate_one_thread_s": sp["plain_one_thread_ms"] * 1e-3,
        "plain_candidate_fast_s": sp["plain_fast_ms"] * 1e-3,
        "robust_candidate_reference_s": sp["robust_reference_ms"] * 1e-3,
        "robust_candidate_one_thread_s": sp["robust_one_thread_ms"] * 1e-3,
        "robust_candidate_fast_s": sp["robust_fast_ms"] * 1e-3,
        "ratio_plain_one_thread_over_fast": sp["plain_thread_ratio"],
        "ratio_robust_one_thread_over_fast": sp["robust_thread_ratio"],
        "ratio_plain_reference_over_fast": sp["plain_ratio"],
        "ratio_robust_reference_over_fast": sp["robust_ratio"],
        "positions_per_mesh_cycle": npos,
        "points_per_contact_line": ppl,
        "max_cells_per_position": int(comp.max_cells),
        "repeats": repeats,
        "compliance_build_s": med(build),
        "ltca_one_load_s": med(one),
        "ltca_solve_s": med(solve),
        "ltca_solve_uncoupled_s": med(solve_unc),
        "ratio_coupled_over_uncoupled": med(solve) / med(solve_unc),
        "tvms_three_load_s": med(three),
        "tvms_three_load_uncached_s": med(three_unc),
        "ratio_uncached_over_cached": med(three_unc) / med(three),
        "budget_tvms_three_load_s": 0.040,
    }


def robust_figures(cfg, comp, repeats: int) -> dict:
    """The robust-objective figures of the module docstring (medians, s)."""
    ctx = EvaluationContext.from_config(cfg, pair=GearPair(cfg, comp.geometry, comp))
    rob = RobustObjective(ctx)
    rng = np.random.default_rng(11)
    designs = [PhysicalModification(from_um(float(t)), from_um(float(c))) for t, c in
               zip(rng.uniform(1, 30, 4 * repeats + 1), rng.uniform(5, 60, 4 * repeats + 1))]
    evaluate(designs[-1], ctx)
    rob.evaluation(designs[-1])                 # warm up (sensitivity, receptances)
    plain, robust, cold, warm, robust_np, cold_np = [], [], [], [], [], []
    kernel = ltca_mod.USE_KERNEL
    loads = list(cfg.ltca.fit_loads)
    mis = Misalignment(f_ma=4e-6)
    for i in range(repeats):
        tp, tr = time_candidates(ctx, rob, designs[4 * i], designs[4 * i + 1])
        plain.append(tp)
        robust.append(tr)
        m = ctx.pair.from_physical(designs[4 * i + 2])
        base = solve_many(comp, ctx.pair.gaps(m), loads)
        g = ctx.pair.gaps(m, misalignment=mis)
        t = time.perf_counter()
        solve_many(comp, g, loads)
        cold.append(time.perf_counter() - t)
        t = time.perf_counter()
        solve_many(comp, g, loads, start=np.stack([r.loads for r in base]))
        warm.append(time.perf_counter() - t)
        if kernel:
            try:
                ltca_mod.USE_KERNEL = False
                t = time.perf_counter()
                rob.evaluation(designs[4 * i + 3])
                robust_np.append(time.perf_counter() - t)
                t = time.perf_counter()
                solve_many(comp, g, loads)
                cold_np.append(time.perf_counter() - t)
            finally:
                ltca_mod.USE_KERNEL = True
    med = statistics.median
    out = {"robust_points": len(rob.points), "plain_candidate_s": med(plain),
           "robust_candidate_s": med(robust),
           "ratio_robust_over_plain": med(robust) / med(plain),
           "ltca_cold_s": med(cold), "ltca_warm_s": med(warm),
           "ratio_warm_over_cold": med(warm) / med(cold),
           "budget_robust_candidate_s": 0.040, "pdas_kernel": bool(kernel)}
    if kernel:
        out.update(robust_candidate_numpy_s=med(robust_np), ltca_cold_numpy_s=med(cold_np),
                   ratio_numpy_over_kernel=med(robust_np) / med(robust))
    return out


def profile_robust(n: int = 20, top: int = 25) -> str:
    """cProfile of ``n`` robust candidates (new designs, after a warm-up), the ``top``
    functions by cumulative time, and the mean wall time per candidate (the profiler's
    overhead included)."""
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg)
    rob = RobustObjective(ctx)
    rng = np.random.default_rng(11)
    designs = [PhysicalModification(from_um(float(t)), from_um(float(c))) for t, c in
               zip(rng.uniform(1, 30, n + 1), rng.uniform(5, 60, n + 1))]
    rob.evaluation(designs[-1])
    prof = cProfile.Profile()
    t = time.perf_counter()
    prof.enable()
    for d in designs[:n]:
        rob.evaluation(d)
    prof.disable()
    dt = (time.perf_counter() - t) / n
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(top)
    return f"robust candidate under cProfile: {dt * 1e3:.1f} ms\n" + out.getvalue()


def node_switches(grids=((48, 24), (48, 48), (48, 96)), rounds: int = 15) -> list[dict]:
    """Per grid: medians (ms, CPU time) of a plain and of a robust candidate with the robust
    nodes' switches off (``robust.LEAN_NODES``, ``harmonic_balance.REAL_FORM``: the path
    before them) and on, alternating design by design in one process, new designs (tip
    relief 0–40 µm, crown 0–80 µm) every time (docs/ltca-tvms.md §5.8, third pass:
    ``python -m gear_twin.benchmarks.ltca --nodes``)."""
    cfg = load_config()
    rng = np.random.default_rng(5)
    rows = []
    try:
        for npos, ppl in grids:
            ctx = EvaluationContext.from_config(
                cfg, pair=GearPair(cfg).with_discretisation(npos, ppl))
            rob = RobustObjective(ctx)
            designs = iter([PhysicalModification(from_um(float(t)), from_um(float(c)))
                            for t, c in zip(rng.uniform(0, 40, 4 * rounds + 4),
                                            rng.uniform(0, 80, 4 * rounds + 4))])
            t = {(on, k): [] for on in (False, True) for k in ("plain", "robust")}
            for i in range(rounds + 1):               # round 0 warms both paths up
                for on in (False, True):
                    robust.LEAN_NODES = harmonic_balance.REAL_FORM = on
                    for kind in ("robust", "plain"):
                        d = next(designs)
                        t0 = time.process_time()
                        rob.evaluation(d) if kind == "robust" else evaluate(d, ctx)
                        if i:
                            t[on, kind].append(time.process_time() - t0)
            med = {k: 1e3 * statistics.median(v) for k, v in t.items()}
            rows.append({"grid": f"{npos}x{ppl}", **{f"{k}_{'after' if on else 'before'}_ms": v
                                                     for (on, k), v in med.items()}})
    finally:
        robust.LEAN_NODES = harmonic_balance.REAL_FORM = True
    return rows


def convergence(positions=(24, 48, 96), points=(12, 16, 24, 32, 48, 64),
                torques=(100.0, 382.0), scheme: str = "scheme1") -> list[dict]:
    """Discretisation study: for each (positions, points per line) the unmodified and the
    ``scheme`` pair at ``torques``: mean and ptp of K (N/m) and LTE ptp (arcsec).

    Positions are varied at the default points per line and points at the default
    positions (the two are nearly independent).
    """
    cfg = load_config()
    geo = GearGeometry.from_config(cfg)
    npos0, ppl0 = cfg.ltca.positions_per_mesh_cycle, cfg.ltca.points_per_contact_line
    s = cfg.scheme(scheme)
    mods = {"unmodified": Modification(0.0, 0.0), scheme: Modification(s.a, s.b)}
    cases = [(p, ppl0) for p in positions] + [(npos0, q) for q in points if q != ppl0]
    rows = []
    for npos, ppl in cases:
        pair = GearPair(cfg, geo).with_discretisation(npos, ppl)
        comp = pair.compliance
        for name, mod in mods.items():
            pair.gaps(mod)              # the TCA gaps first: the timing is the solve only
            t = time.perf_counter()
            res = pair.ltca(mod, list(torques))
            dt = time.perf_counter() - t
            for r in res:
                rows.append({"positions": npos, "points_per_line": ppl,
                             "max_cells": int(comp.max_cells), "modification": name,
                             "torque_Nm": r.torque_Nm,
                             "K_mean_N_per_m": float(r.stiffness.mean()),
                             "K_ptp_N_per_m": float(np.ptp(r.stiffness)),
                             "lte_ptp_arcsec": r.lte_ptp_arcsec,
                             "solve_s_per_load": dt / len(torques)})
    return rows


#: the three pairs of the K_Hβ table: config overrides
KHB_PAIRS = {
    "default 22/59 mn2 beta32": {},
    "22/59 mn2 beta15": {"gear_pair": {"helix_angle_deg": 15.0}},
    "31/73 mn3 beta20 b40": {"gear_pair": {"teeth": [31, 73], "normal_module_mm": 3.0,
                                           "helix_angle_deg": 20.0,
                                           "normal_pressure_angle_deg": 20.0,
                                           "face_width_mm": [40.0, 40.0],
                                           "profile_shift": [0.2, 0.0]}},
}


def khb_table(torques=(200.0, 400.0), f_ma_um=(0.0, 10.0, 20.0, 40.0)) -> list[dict]:
    """K_Hβ of the LTCA (unmodified flanks) against ISO 6336-1 method C per pair of
    :data:`KHB_PAIRS`, torque and mesh misalignment (f_sh = 0)."""
    rows = []
    for name, over in KHB_PAIRS.items():
        pair = GearPair(load_config(overrides=over))
        for T in torques:
            for f in f_ma_um:
                r = pair.ltca((0.0, 0.0), [T], misalignment=Misalignment(f_ma=from_um(f)))[0]
                iso = iso_khb_method_c(pair.geo, T, f_ma=from_um(f))
                rows.append({"pair": name, "overlap_ratio": pair.geo.overlap_ratio,
                             "torque_Nm": T, "f_ma_um": f, "khb_ltca": r.face_load.khb,
                             "khb_iso": iso.khb, "khb_iso_no_running_in": iso.khb_no_running_in,
                             "ratio": r.face_load.khb / iso.khb,
                             "ratio_no_running_in": r.face_load.khb / iso.khb_no_running_in})
    return rows


def robust_designs(cfg, schemes_json: dict | None = None) -> dict[str, tuple[float, float]]:
    """The designs of :func:`robust_table`: our Table 3 optima, read from the
    ``table3[]`` rows of a ``gear-twin schemes --json`` output (``schemes_json``, a dict;
    None: none), then the paper's scheme 4 (the config's ``schemes``) and the unmodified
    pair. Nothing is copied: a stale optimum cannot outlive the schemes run it came from."""
    designs = {}
    for row in (schemes_json or {}).get("table3", []):
        designs[row.get("label") or row["name"]] = (float(row["a"]), float(row["b"]))
    s4 = cfg.scheme("scheme4")
    designs["paper scheme 4"] = (s4.a, s4.b)
    designs["unmodified"] = (0.0, 0.0)
    return designs


def robust_table(schemes_json: dict | None = None) -> list[dict]:
    """Nominal and robust Eq. 34 (default ``tolerance``) of :func:`robust_designs`
    (docs/dynamics-optimizer.md §5: ``python -m gear_twin.benchmarks.ltca --robust
    SCHEMES.json``, SCHEMES.json from ``gear-twin schemes --json``)."""
    cfg = load_config()
    ctx = EvaluationContext.from_config(cfg)
    rob = RobustObjective(ctx)
    out = []
    for name, ab in robust_designs(cfg, schemes_json).items():
        mod = ctx.pair.modification(ab)
        um = to_physical(mod, ctx.pair.geo, cfg.modification).as_um()
        out.append({"design": name, "a": ab[0], "b": ab[1],
                    "tip_relief_um": um["tip_relief_um"], "crown_um": um["crown_um"],
                    **rob.evaluate(mod).to_dict()})
    return out


def robust_markdown(rows: list[dict]) -> str:
    """The rows of :func:`robust_table` as the Markdown table of the docs."""
    lines = ["| design | nominal (m/s²) | robust mean | p90 | std | per node |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        per = " / ".join(f"{v:.1f}" for v in r["per_point_m_s2"])
        lines.append(f"| {r['design']} ({r['tip_relief_um']:.1f} / {r['crown_um']:.1f} µm) "
                     f"| {r['nominal_m_s2']:.1f} | {r['robust_mean_m_s2']:.1f} "
                     f"| {r['robust_p90_m_s2']:.1f} | {r['robust_std_m_s2']:.1f} | {per} |")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - manual use: python -m gear_twin.benchmarks.ltca
    import json
    import sys
    if "--convergence" in sys.argv:
        for row in convergence():
            print(json.dumps(row))
    elif "--khb" in sys.argv:
        for row in khb_table():
            print(json.dumps(row))
    elif "--nodes" in sys.argv:
        for row in node_switches():
            print(json.dumps(row))
    elif "--profile" in sys.argv:
        print(profile_robust())
    elif "--robust" in sys.argv:
        rest = [a for a in sys.argv[1:] if not a.startswith("--")]
        src = json.loads(open(rest[0]).read()) if rest else None
        rows = robust_table(src)
        if "--markdown" in sys.argv:
            print(robust_markdown(rows))
        for row in rows if "--markdown" not in sys.argv else ():
            print(json.dumps({k: v for k, v in row.items() if k != "points"}))
    else:
        print(json.dumps(run(7), indent=2))
