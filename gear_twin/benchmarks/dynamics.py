"""Benchmarks of the dynamics, the objective and the GA: ``run(repeats) -> dict``.

Measured by ``gear-twin bench --only dynamics --json`` (or ``python -m
gear_twin.benchmarks.dynamics``). Figures (times in ms unless the key says s):

* ``steady_state_per_load_ms`` — median of one harmonic-balance RMS solve (Eq. 35) on
  the LTCA TVMS of the unmodified pair at 250 N·m, 5000 rpm, receptance cached per speed
  (how the objective calls it); ``steady_state_full_ms`` with all curves and the dynamic
  factor; ``steady_state_uncached_ms`` including the receptance.
* ``transient_s`` — the solve_ivp reference run to the periodic state at *equal
  accuracy*: both within ``accuracy_target`` (0.1 %) of a converged reference (HB with
  4N harmonics); ``hb_error`` / ``transient_error`` are the achieved relative errors;
  ``speedup_vs_transient`` = transient / uncached HB.
* ``candidate_evaluation_ms`` — one full candidate: the three-load TVMS fit (LTCA) + the
  7 loads of dynamics, median over distinct modifications.
* ``stepper_step_us``, ``stepper_set_operating_point_ms`` — TimeStepper costs.
* ``runup_one_load_s`` — one run-up (300 speeds, 500-16 000 rpm, mesh orders 1-8) at
  250 N·m of a fresh modification: its three-load TVMS fit, one curve, the receptance
  of the 300 speeds and 300 harmonic-balance solves (median over distinct
  modifications); ``runup_seven_loads_s`` the same for the 7 working loads
  (``run_up_map``: one fit, 7 curves, receptances shared). Targets of issue 14: <= 2 s
  and <= 15 s.
* ``modes_ms`` — the 12-DOF eigenproblem with energy shares; ``duty_map_ms`` — WLTC
  class 3b through the vehicle model into the torque x speed map;
  ``duty_evaluation_ms`` — Eq. 34 over that map for a fresh modification (fit + solves).
* ``ga_*`` — the default full-range GA (cfg.optimizer: 40 × 40) on the process pool
  with all cores, run once when the estimate is below 120 s (``GEAR_TWIN_BENCH_GA=0``
  skips it, ``=1`` forces it); ``nsga2_*`` — NSGA-II with the same budget (rms, pressure,
  lte; :mod:`gear_twin.core.optimize.pareto`) on the same pool, and ``nsga2_over_ga``
  the ratio of the two wall times in this run.
"""
from __future__ import annotations

import os
import statistics
import time

import numpy as np

from gear_twin.config import load_config
from gear_twin.core import GearGeometry
from gear_twin.core.dynamics import (DynamicModel, TimeStepper, integrate_to_periodic, modes,
                                     run_up, run_up_map, speed_grid)
from gear_twin.core.flank import Modification, PhysicalModification
from gear_twin.core.optimize import (EvaluationContext, Evaluator, duty_context, duty_cycle_map,
                                     evaluate, evaluate_duty_cycle, optimize, optimize_pareto)
from gear_twin.units import from_um, to_um


def _median_ms(fn, repeats: int, inner: int = 1) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(inner):
            fn()
        ts.append((time.perf_counter() - t) / inner)
    return statistics.median(ts) * 1e3


def run(repeats: int = 7) -> dict:
    cfg = load_config()
    geo = GearGeometry.from_config(cfg)
    model = DynamicModel(cfg, geo)
    out: dict = {"harmonics": cfg.dynamics.harmonics}
    ctx = EvaluationContext.from_config(cfg, geo=geo)
    k = ctx.provider.curves(Modification(0.0, 0.0), [250.0])[0]
    out["stiffness"] = "ltca"
    T, speed = 250.0, 5000.0
    rec = model.receptance(speed)
    out["steady_state_per_load_ms"] = _median_ms(
        lambda: model.rms_accel(k, T, speed, receptance=rec), repeats, 50)
    out["steady_state_full_ms"] = _median_ms(
        lambda: model.steady_state(k, T, speed, receptance=rec), repeats, 20)

    def uncached():
        model.clear_receptances()
        return model.steady_state(k, T, speed)
    out["steady_state_uncached_ms"] = _median_ms(uncached, repeats, 20)

    # equal accuracy: both within 0.1 % of the converged reference
    target = 1e-3
    N = cfg.dynamics.harmonics
    ref = model.rms_accel(k, T, speed, receptance=model.receptance(speed, 4 * N))
    hb = model.steady_state(k, T, speed)
    out["accuracy_target"] = target
    out["hb_error"] = abs(hb.rms_accel_m_s2 / ref - 1)
    best = None
    for rtol, tol in ((1e-5, 1e-3), (1e-6, 1e-4), (1e-7, 1e-5), (1e-8, 1e-6)):
        t = time.perf_counter()
        tr = integrate_to_periodic(model, k, T, speed, rtol=rtol, tol=tol)
        dt = time.perf_counter() - t
        err = abs(tr["rms_accel_m_s2"] / ref - 1)
        best = (rtol, tol, dt, err, tr["periods"])
        if err < target:
            break
    rtol, tol, dt, err, periods = best
    ts = [dt]
    for _ in range(max(0, min(repeats, 3) - 1)):
        t = time.perf_counter()
        integrate_to_periodic(model, k, T, speed, rtol=rtol, tol=tol)
        ts.append(time.perf_counter() - t)
    out["transient_s"] = statistics.median(ts)
    out["transient_error"] = err
    out["transient_settings"] = {"rtol": rtol, "period_tol": tol, "periods": periods}
    out["speedup_vs_transient"] = out["transient_s"] * 1e3 / out["steady_state_uncached_ms"]
    out["speedup_vs_transient_cached"] = out["transient_s"] * 1e3 / out["steady_state_per_load_ms"]

    # one full candidate (three-load TVMS + 7 loads), distinct modifications
    rng = np.random.default_rng(0)
    cands = [PhysicalModification(from_um(float(rng.uniform(5, 55))), from_um(float(rng.uniform(1, 29))))
             for _ in range(repeats + 1)]
    evaluate(cands[0], ctx)                                    # warm caches
    ts = []
    for c in cands[1:]:
        t = time.perf_counter()
        evaluate(c, ctx)
        ts.append(time.perf_counter() - t)
    out["candidate_evaluation_ms"] = statistics.median(ts) * 1e3
    mods = [ctx.modification(c) for c in cands[1:]]
    out["candidate_tvms_fit_ms"] = statistics.median(
        [_median_ms(lambda m=m: ctx.provider.curves(m, ctx.torques), 1) for m in mods])

    # run-ups, modes, duty cycle (issue 14)
    speeds = speed_grid(500.0, 16000.0, 300)
    fresh = iter(PhysicalModification(from_um(float(rng.uniform(5, 55))),
                                      from_um(float(rng.uniform(1, 29))))
                 for _ in range(4 * repeats + 4))
    ts1, ts7 = [], []
    for _ in range(max(3, repeats // 2)):
        t = time.perf_counter()
        run_up(ctx, next(fresh), 250.0, speeds)
        ts1.append(time.perf_counter() - t)
        t = time.perf_counter()
        run_up_map(ctx, [next(fresh)], cfg.operating.loads, speeds)
        ts7.append(time.perf_counter() - t)
    out["runup_speeds"] = len(speeds)
    out["runup_one_load_s"] = statistics.median(ts1)
    out["runup_seven_loads_s"] = statistics.median(ts7)
    out["modes_ms"] = _median_ms(lambda: modes.modes(model, 4.5e8), repeats, 5)
    out["duty_map_ms"] = _median_ms(lambda: duty_cycle_map(cfg), repeats)
    dm = duty_cycle_map(cfg)
    dctx = duty_context(ctx, dm)
    out["duty_conditions"] = len(dm.conditions)
    out["duty_evaluation_ms"] = statistics.median(
        [_median_ms(lambda: evaluate_duty_cycle(dctx, next(fresh)), 1)
         for _ in range(max(3, repeats // 2))])

    # time stepper
    st = TimeStepper(model, k, T, speed, steps_per_mesh=64)
    out["stepper_step_us"] = _median_ms(lambda: st.advance(6400), max(3, repeats // 2)) / 6400 * 1e3
    k2 = k * 1.01
    flip = [k, k2]

    def change():
        flip.reverse()
        st.clear_transitions()
        st.set_operating_point(T, speed, flip[0])
    out["stepper_set_operating_point_ms"] = _median_ms(change, max(3, repeats // 2))

    # the default GA on the process pool
    workers = os.cpu_count() or 1
    evals = cfg.optimizer.population * cfg.optimizer.generations
    estimate = evals * out["candidate_evaluation_ms"] / 1e3 / workers
    out["ga_estimate_s"] = estimate
    flag = os.environ.get("GEAR_TWIN_BENCH_GA", "")
    if flag == "1" or (flag != "0" and estimate < 120):
        t = time.perf_counter()
        with Evaluator(ctx, "pool", workers=workers) as ev:
            res = optimize(ctx, evaluator=ev, progress=False)
            out["ga_wall_s"] = time.perf_counter() - t
            t = time.perf_counter()
            front = optimize_pareto(ctx, ("rms", "pressure", "lte"), evaluator=ev,
                                    progress=False)
            out["nsga2_wall_s"] = time.perf_counter() - t
        out["nsga2_evaluations"] = front.evaluations
        out["nsga2_front_points"] = len(front.F)
        out["nsga2_over_ga"] = out["nsga2_wall_s"] / out["ga_wall_s"]
        out["ga_evaluations"] = res.evaluations
        out["ga_evals_per_s"] = res.evaluations / out["ga_wall_s"]
        out["ga_workers"] = workers
        out["ga_best_objective_m_s2"] = res.objective
        out["ga_best"] = {"tip_relief_um": to_um(res.best.physical.tip_relief),
                          "crown_um": to_um(res.best.physical.crown),
                          "a": res.best.a, "b": res.best.b}
    else:
        out["ga_skipped"] = f"estimate {estimate:.0f} s (GEAR_TWIN_BENCH_GA=1 forces it)"
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys
    json.dump(run(int(sys.argv[1]) if len(sys.argv) > 1 else 7), sys.stdout, indent=2)
    sys.stdout.write("\n")
