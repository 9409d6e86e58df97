"""The batched harmonic balance of the Eq. 34 objective against one solve per condition.

:func:`gear_twin.core.dynamics.harmonic_balance.rms_accelerations` stacks the (2N+1)
systems of the conditions of one speed in one ``numpy.linalg.solve``;
:func:`gear_twin.core.optimize.objective.evaluate` uses it for the nominal objective.
The reference is :func:`rms_acceleration` / :meth:`DynamicModel.rms_accel`, one system at
a time. numpy solves each matrix of a stack with the same LAPACK call, so the two must
agree exactly (tolerance 0; a wrong pairing of cases, a missed symmetrisation or a
transposed right-hand side moves X by far more than round-off).
"""
import numpy as np
import pytest

from gear_twin.config.loader import load_config
from gear_twin.core.dynamics.harmonic_balance import rms_acceleration, rms_accelerations
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stiffness import MeshStiffness, synthetic_stiffness
from gear_twin.core.flank.modification import PhysicalModification
from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider, evaluate
from gear_twin.core.pair import GearPair


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_batched_harmonic_balance_equals_one_solve_per_case(cfg):
    """Secant curves of different shapes and loads, and a tangent curve with its
    excitation (the right-hand side of the consistent form), on one receptance."""
    model = DynamicModel(cfg)
    rec = model.receptance(5000.0)
    rng = np.random.default_rng(2)
    curves = [MeshStiffness.from_samples(synthetic_stiffness(48, 4e8 * (1 + 0.2 * i), 0.05 +
                                                             0.03 * i, kind, phase=0.3 * i))
              for i, kind in enumerate(("sine", "smooth", "rectangular"))]
    k = synthetic_stiffness(48, 5e8, 0.08, "smooth")
    curves.append(MeshStiffness.from_samples(k, 1e-6 * (1 + 0.1 * rng.standard_normal(48))))
    cases = [(ks, model.static_force(T), model.mesh_damping(ks.mean))
             for ks, T in zip(curves, (100.0, 250.0, 400.0, 300.0))]
    for band in (None, 12):
        one = [rms_acceleration(ks, rec, F, c, band=band) for ks, F, c in cases]
        assert rms_accelerations(cases, rec, band) == one
    assert len(set(one)) == len(one)


@pytest.mark.parametrize("provider", ["ltca", "synthetic"])
def test_objective_equals_the_per_condition_loop(cfg, provider):
    """evaluate's X_i (batched) against DynamicModel.rms_accel on the same curves."""
    if provider == "ltca":
        pair = GearPair(cfg).with_discretisation(24, 16)
        ctx = EvaluationContext.from_config(cfg, pair=pair)
    else:
        ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    cand = PhysicalModification(8e-6, 25e-6)
    ev = evaluate(cand, ctx)
    curves = ctx.provider.curves(ctx.modification(cand), ctx.torques)
    by_T = dict(zip(ctx.torques, curves))
    loop = [ctx.model.rms_accel(by_T[c.torque_Nm], c.torque_Nm, c.speed_rpm,
                                receptance=ctx.receptances[c.speed_rpm])
            for c in ctx.conditions]
    assert list(ev.per_condition_rms) == loop
    assert ev.objective == sum(c.weight * x for c, x in zip(ctx.conditions, loop))
