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
  modification (its fit, the receptances of 300 speeds, 300 harmonic-balance solves);
* ``twin_apply_*_s`` / ``twin_second_*_s`` — the twin's plant (gear_dynamics without ROS,
  scheme 4, 250 N·m, 5000 rpm, S = 48): the operating point's set-up (model, transition
  matrices, periodic table; the TVMS from the pair's cache) and one simulated second
  stepped with the gratings (88 000 steps; median over the repeats, the plant running on),
  ``twin_second_ratio`` shafts / lumped;
* ``driveline_build_*_s`` / ``driveline_second_*_s`` — the run-up plant: the stepper's
  tables and one simulated second of a 0 → 8000 rpm ramp (65 536 steps), and the ratio.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from gear_twin.config import config_with, load_config
from gear_twin.core import GearGeometry, GearPair
from gear_twin.core.dynamics import DynamicModel, run_up, speed_grid
from gear_twin.core.flank import Modification, PhysicalModification
from gear_twin.core.optimize import EvaluationContext, evaluate
from gear_twin.core.rig import DriveLinePlant, DynamicsPlant, ModelSettings
from gear_twin.units import from_um, rpm_to_rad_s


def _median_s(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def run(repeats: int = 5) -> dict:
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
    out.update(_time_domain(cfgs, pair, repeats))
    return out


def _time_domain(cfgs: dict, pair: GearPair, repeats: int) -> dict:
    """The twin's plant and the run-up plant, one simulated second each, per model."""
    out: dict = {}
    s4 = cfgs["lumped"].scheme("scheme4")
    curve = pair.tvms(Modification(s4.a, s4.b)).stiffness(250.0)
    for name, cfg in cfgs.items():
        plant = DynamicsPlant(cfg)
        plant.pair = pair              # the same geometry: the TVMS from one cache
        plant.set_modification("scheme4")
        plant.set_gratings()
        plant.set_operating_point(250.0, 5000.0)
        plant.set_model(ModelSettings(config=cfg, steps_per_mesh=48))
        pair.tvms(Modification(s4.a, s4.b))
        t = time.perf_counter()
        plant.apply()
        out[f"twin_apply_{name}_s"] = time.perf_counter() - t
        steps = round(1.0 / plant.dt_s)

        def second(plant=plant, steps=steps):
            for i in range(0, steps, 4800):
                plant.advance(min(4800, steps - i))
        out[f"twin_second_{name}_s"] = _median_s(second, repeats)
        t = time.perf_counter()
        dp = DriveLinePlant(cfg, "scheme4", 250.0, curve=curve)
        out[f"driveline_build_{name}_s"] = time.perf_counter() - t
        n = round(1.0 / dp.dt_s)
        ramp = np.linspace(0.0, rpm_to_rad_s(8000.0), n)

        def ramp_second(dp=dp, n=n, ramp=ramp):
            for i in range(0, n, 8192):
                dp.advance(min(8192, n - i), ramp[i:i + 8192], 250.0 * dp.model.ratio)
        out[f"driveline_second_{name}_s"] = _median_s(ramp_second, repeats)
    for key in ("twin_second", "driveline_second", "driveline_build"):
        out[f"{key}_ratio"] = out[f"{key}_shafts_s"] / out[f"{key}_lumped_s"]
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys
    json.dump(run(int(sys.argv[1]) if len(sys.argv) > 1 else 5), sys.stdout, indent=2)
    sys.stdout.write("\n")
