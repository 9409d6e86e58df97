"""Benchmarks of the shaft-bearing system model against the lumped 12-DOF model.

``gear-twin bench --only shafts --json`` (or ``python -m gear_twin.benchmarks.shafts``).
Figures (ms unless the key says s), each lumped and shafts in the same run:

* ``build_*_ms`` — a DynamicModel for a new config (the shafts: FE assembly of both
  shafts, the convergence check of the retained modes, the reduction, the modal form);
* ``dynamics_per_candidate_*_ms`` — the dynamics of one candidate: X (Eq. 35) at the
  config's loads × speeds on fixed TVMS curves, receptances cached per speed (what the
  objective does per candidate after the TVMS fit);
* ``receptance_300_speeds_*_ms`` — the structure receptance of a 300-speed run-up grid;
* ``candidate_evaluation_*_ms`` — one full candidate (three-load LTCA TVMS fit + the
  working conditions), median over distinct modifications (the fit is the same work
  for both models, so ``candidate_overhead`` = shafts / lumped − 1 is the system's
  share);
* ``runup_one_load_*_s`` — a 300-speed run-up (500–16 000 rpm) at 250 N·m of a fresh
  modification (its fit, the receptances of 300 speeds, 300 harmonic-balance solves).
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from gear_twin.config.loader import config_with, load_config
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.runup import run_up, speed_grid
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.optimize.objective import EvaluationContext, evaluate
from gear_twin.core.pair import GearPair
from gear_twin.units import from_um


def _median_s(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def run(repeats: int = 5) -> dict:  # noqa: D103
    base = load_config()
    cfgs = {name: config_with(base, {"dynamics": {"model": name}})
            for name in ("lumped", "shafts")}
    geo = GearGeometry.from_config(base)
    pair = GearPair(base, geo)
    out: dict = {}
    models = {}
    for name, cfg in cfgs.items():
        out[f"build_{name}_ms"] = _median_s(lambda c=cfg: DynamicModel(c, geo), repeats) * 1e3
        models[name] = DynamicModel(cfg, geo)
    sysm = models["shafts"].system
    out["shafts_reduced_size"] = sysm.size
    out["shafts_retained_modes"] = list(sysm.retained_modes)
    out["shafts_fe_dofs"] = [int(s.K.shape[0]) for s in sysm.shafts]

    ctx0 = EvaluationContext.from_config(base, geo=geo, pair=pair)
    curves = ctx0.provider.curves(Modification(0.0, 0.0), list(base.operating.loads))
    speeds = speed_grid(500.0, 16000.0, 300)
    for name, m in models.items():
        recs = {s: m.receptance(s) for s in base.operating.speeds_rpm}

        def dyn(m=m, recs=recs):
            for k, T in zip(curves, base.operating.loads):
                for s in base.operating.speeds_rpm:
                    m.rms_accel(k, T, s, receptance=recs[s])
        out[f"dynamics_per_candidate_{name}_ms"] = _median_s(dyn, repeats) * 1e3

        def rec300(m=m):
            m.clear_receptances()
            for s in speeds:
                m.receptance(float(s))
        out[f"receptance_300_speeds_{name}_ms"] = _median_s(rec300, repeats) * 1e3
    out["dynamics_per_candidate_ratio"] = (out["dynamics_per_candidate_shafts_ms"]
                                           / out["dynamics_per_candidate_lumped_ms"])

    rng = np.random.default_rng(1)

    def fresh():
        return PhysicalModification(from_um(float(rng.uniform(5, 55))),
                                    from_um(float(rng.uniform(1, 29))))
    for name, m in models.items():
        ctx = EvaluationContext(pair, m, ctx0.conditions, ctx0.provider)
        evaluate(fresh(), ctx)                               # warm caches
        ts = []
        for _ in range(repeats):
            c = fresh()
            t = time.perf_counter()
            evaluate(c, ctx)
            ts.append(time.perf_counter() - t)
        out[f"candidate_evaluation_{name}_ms"] = statistics.median(ts) * 1e3
        ts = []
        for _ in range(max(3, repeats // 2)):
            c = fresh()
            m.clear_receptances()
            t = time.perf_counter()
            run_up(ctx, c, 250.0, speeds)
            ts.append(time.perf_counter() - t)
        out[f"runup_one_load_{name}_s"] = statistics.median(ts)
    out["candidate_overhead"] = (out["candidate_evaluation_shafts_ms"]
                                 / out["candidate_evaluation_lumped_ms"] - 1.0)
    out["runup_speeds"] = len(speeds)
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys
    json.dump(run(int(sys.argv[1]) if len(sys.argv) > 1 else 5), sys.stdout, indent=2)
    sys.stdout.write("\n")
