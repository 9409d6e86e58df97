"""Tests of the NSGA-II Pareto front (gear_twin.core.optimize.pareto) and
``gear-twin optimize --objectives``."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gear_twin.cli.main import main
from gear_twin.config.loader import load_config
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
from gear_twin.core.optimize.pareto import (ObjectiveVector, candidate_of, knee_index,
                                            non_dominated, nsga2, optimize_pareto,
                                            parse_objectives, scalar_point)
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError


def _sweep_front_2d(F):
    """Independent 2-D non-dominated set: sort by (f1, f2), keep each point whose f2 is
    strictly below every f2 seen before it."""
    order = np.lexsort((F[:, 1], F[:, 0]))
    keep, best = [], np.inf
    for i in order:
        if F[i, 1] < best:
            keep.append(i)
            best = F[i, 1]
    return sorted(keep)


def test_non_dominated_against_a_sweep():
    """On random 2-D clouds (with ties) the filter equals the sort-and-sweep front."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        F = np.round(rng.random((60, 2)), 2)
        assert sorted(non_dominated(F).tolist()) == _sweep_front_2d(F)


def test_nsga2_finds_schaffers_front():
    """Schaffer's problem f1 = x², f2 = (x − 2)² on [−5, 5]: the Pareto set is [0, 2], the
    front f2 = (sqrt(f1) − 2)². After 20 generations of 16 every archive front point has x
    within 0.05 of [0, 2] (the mutation scale of pymoo's default on this box) and the
    front spans f1 from < 0.1 to > 3.5 (both ends found)."""
    fn = lambda X: np.column_stack([X[:, 0] ** 2, (X[:, 0] - 2) ** 2])
    F, X = nsga2(fn, np.array([-5.0]), np.array([5.0]), 2, 16, 20, seed=2)
    idx = non_dominated(F)
    x = X[idx, 0]
    assert np.all((x > -0.05) & (x < 2.05))
    assert F[idx, 0].min() < 0.1 and F[idx, 0].max() > 3.5
    inside = (x >= 0) & (x <= 2)
    assert np.allclose(F[idx][inside, 1], (np.sqrt(F[idx][inside, 0]) - 2) ** 2, rtol=1e-12)


def test_knee_of_a_symmetric_convex_front():
    """Front f1 = t², f2 = (1 − t)², t in [0, 1] (normalised already): the knee, the point
    farthest below the chord f1 + f2 = 1, is t = 0.5 exactly (min of t² + (1 − t)²)."""
    t = np.linspace(0, 1, 21)
    F = np.column_stack([t ** 2, (1 - t) ** 2])
    assert knee_index(F) == 10
    assert knee_index(F[:1]) == 0


def test_objective_names():
    """Unknown, repeated or empty names: one GearTwinError naming ``objectives``."""
    assert parse_objectives("rms, lte") == ("rms", "lte")
    for bad in ("rms,foo", "rms,rms", "", "rms,"):
        with pytest.raises(GearTwinError, match=r"^objectives = "):
            parse_objectives(bad)


@pytest.fixture(scope="module")
def coarse_ctx():
    cfg = load_config()
    pair = GearPair(cfg).with_discretisation(16, 8)
    return EvaluationContext.from_config(cfg, pair=pair)


def test_front_on_the_ltca_and_the_scalar_ga_optimum(coarse_ctx):
    """Real LTCA (coarse 16 × 8 grid), objectives rms + pressure, NSGA-II 12 × 6: the front
    is mutually non-dominated, sorted by rms, each point's objectives re-evaluate to the
    stored ones (1e-12: the same deterministic code), and the scalar GA's optimum with the
    same budget and seed lies on or near the front: no front point beats it by more than
    10 % in both objectives. (How close the front's lowest rms comes to the GA's is a
    property of two stochastic searches of 72 evaluations each, not of the code: with the
    rolling cells and the refitted compliance NSGA-II's 72 evaluations stop at 102 against
    the GA's 64 m/s²; at 1600 the docs report the distance.)"""
    res = optimize_pareto(coarse_ctx, ("rms", "pressure"), population=12, generations=6,
                          seed=1, progress=False)
    F = res.F
    assert len(F) >= 2 and len(non_dominated(F)) == len(F)
    assert np.all(np.diff(F[:, 0]) >= 0)
    vec = ObjectiveVector(res.objectives)
    for i in (0, res.knee, len(F) - 1):
        again = vec(candidate_of(res.x_um[i]), coarse_ctx)
        assert np.allclose(again, F[i], rtol=1e-12)
    ga = optimize(coarse_ctx, population=12, generations=6, seed=1, progress=False)
    g = scalar_point(coarse_ctx, res, ga.best.physical)
    assert not np.any(np.all(0.9 * g > F, axis=1))
    d = res.to_dict()
    assert d["knee"] == d["front"][d["knee_index"]] and d["rms_objective"] == "plain_rms"
    assert set(d["front"][0]) == {"tip_relief_um", "crown_um", "a", "b", "rms_m_s2",
                                  "max_contact_pressure_Pa"}


def test_objective_vector_on_the_pool_equals_serial(coarse_ctx):
    """``Evaluator.map(fn=…)`` on a 2-worker process pool returns exactly the serial values
    (same code, one BLAS thread each, order preserved)."""
    cands = [candidate_of(x) for x in ((5.0, 10.0), (20.0, 40.0), (40.0, 5.0))]
    vec = ObjectiveVector(("rms", "pressure", "lte"))
    with Evaluator(coarse_ctx, backend="serial") as ev:
        serial = ev.map(cands, fn=vec)
    with Evaluator(coarse_ctx, backend="pool", workers=2) as ev:
        pooled = ev.map(cands, fn=vec)
    assert serial == pooled


def test_cli_optimize_objectives(capsys):
    """``optimize --objectives`` prints a front with its knee; a bad name or a population
    below 4 is one line naming the option, exit 2."""
    assert main(["optimize", "--stiffness", "synthetic", "--objectives", "rms,lte", "--pop", "4",
                 "--generations", "1", "--workers", "1", "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["objectives"] == ["rms", "lte"] and d["evaluations"] == 4
    assert d["knee"] in d["front"] and d["units"]["lte"] == "arcsec"
    for argv, word in ((["--objectives", "rms,foo"], "--objectives"),
                       (["--objectives", "rms,pressure", "--pop", "2"], "--pop")):
        assert main(["optimize", "--stiffness", "synthetic", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("gear-twin: error: " + word)


def test_synthetic_context_runs_serially():
    """A 2-objective run on the synthetic provider (its pressure from the pair's LTCA) is
    deterministic for a seed."""
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider(),
                                        pair=GearPair(load_config()).with_discretisation(16, 8))
    a = optimize_pareto(ctx, ("rms", "pressure"), population=4, generations=2, seed=5,
                        progress=False)
    b = optimize_pareto(ctx, ("rms", "pressure"), population=4, generations=2, seed=5,
                        progress=False)
    assert np.array_equal(a.F, b.F) and np.array_equal(a.x_um, b.x_um)


def test_khb_objective_is_the_ltca_face_load_factor():
    """``khb``: K_Hβ of the LTCA at the largest working torque, under the config's
    misalignment. Aligned it is >= 1 (5 µm of crown concentrates the load mid-face); with
    f_ma = 20 µm it grows, and a lead slope correction C_β = −f_ma brings it back to the
    aligned value (1e-6: the gap field is the same, see test_misalignment)."""
    from gear_twin.config.loader import config_with
    from gear_twin.core.flank.modification import PhysicalModification
    from gear_twin.core.optimize.pareto import face_load_factor

    def ctx_of(f_ma_um):
        cfg = config_with(load_config(), {"misalignment": {"f_ma_um": f_ma_um}})
        return EvaluationContext.from_config(
            cfg, pair=GearPair(cfg).with_discretisation(16, 8))

    crown = PhysicalModification(tip_relief=5e-6, crown=5e-6)
    aligned = face_load_factor(crown, ctx_of(0.0))
    ctx = ctx_of(20.0)
    tilted = face_load_factor(crown, ctx)
    corrected = face_load_factor(PhysicalModification(tip_relief=5e-6, crown=5e-6,
                                                      lead_slope=-20e-6), ctx)
    assert aligned >= 1.0
    assert tilted > aligned + 0.05
    assert corrected == pytest.approx(aligned, rel=1e-6)
    T = max(c.torque_Nm for c in ctx.conditions)
    assert tilted == ctx.pair.ltca(ctx.pair.modification(crown), [T])[0].face_load.khb
    assert parse_objectives("rms,khb") == ("rms", "khb")


def test_rms_on_a_robust_context_is_the_robust_mean(coarse_ctx):
    """``optimize --objectives … --robust`` evaluates ``rms`` on the robust context: the
    objective vector's rms equals RobustObjective.evaluate(mod).mean exactly (same code)."""
    from gear_twin.core.flank.modification import PhysicalModification
    from gear_twin.core.optimize.robust import RobustObjective

    robust = RobustObjective(coarse_ctx)
    mod = PhysicalModification(tip_relief=5e-6, crown=20e-6)
    rms, _lte = ObjectiveVector(("rms", "lte"))(mod, robust.context())
    assert rms == robust.evaluate(coarse_ctx.pair.modification(mod)).mean
    assert rms != ObjectiveVector(("rms",))(mod, coarse_ctx)[0]
