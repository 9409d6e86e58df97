"""Tests of the working conditions, the Eq. 34 objective and the evaluator back ends
(gear_twin.core.optimize.objective, gear_twin.core.optimize.evaluator)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin.errors import GearTwinError
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.optimize.objective import (Condition, EvaluationContext,
                                 SyntheticProvider, evaluate, make_conditions)


@pytest.fixture(scope="module")
def ctx(cfg):
    return EvaluationContext.from_config(cfg, provider=SyntheticProvider())


CANDS = [PhysicalModification(t * 1e-6, c * 1e-6) for t in (0.0, 12.5, 31.0, 60.0)
         for c in (0.0, 7.0, 30.0)]


def test_conditions_default_paper_and_weights(cfg):
    """Default: the paper's 7 loads at 5000 rpm, equal weights (Eq. 34 mean). Weights are
    normalised, load-major; bad lists raise one-line errors naming the quantity (the CLI
    maps it to its option)."""
    c = EvaluationContext.from_config(cfg, provider=SyntheticProvider()).conditions
    assert [x.torque_Nm for x in c] == [100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0]
    assert {x.speed_rpm for x in c} == {5000.0}
    assert sum(x.weight for x in c) == pytest.approx(1.0)
    w = make_conditions([100, 200], [3000, 5000], [1, 1, 2, 0])
    assert [(x.torque_Nm, x.speed_rpm, x.weight) for x in w] == \
        [(100.0, 3000.0, 0.25), (100.0, 5000.0, 0.25), (200.0, 3000.0, 0.5), (200.0, 5000.0, 0.0)]
    with pytest.raises(GearTwinError, match="^weights: 1 values given"):
        make_conditions([100], [5000, 6000], [1])
    with pytest.raises(GearTwinError, match="^loads value -5"):
        make_conditions([-5], [5000], None)
    with pytest.raises(GearTwinError, match="^speeds_rpm: needs at least one value"):
        make_conditions([100], [])


def test_objective_is_weighted_mean_of_eq35(ctx):
    """objective = Σ w X (Eq. 34; equal weights = the paper's mean, 1e-12); each X equals
    a direct harmonic-balance solve on the provider's curve (the context's cached
    receptance changes nothing, 1e-12)."""
    ev = evaluate(PhysicalModification(20e-6, 5e-6), ctx)
    assert ev.objective == pytest.approx(np.mean(ev.per_condition_rms), rel=1e-12)
    mod = ctx.modification(PhysicalModification(20e-6, 5e-6))
    k = ctx.provider.curves(mod, [300.0])[0]
    direct = ctx.model.steady_state(k, 300.0, 5000.0).rms_accel_m_s2
    assert ev.per_condition_rms[4] == pytest.approx(direct, rel=1e-12)
    duty = ctx.with_conditions(make_conditions([100, 400], [5000], [3, 1]))
    e2 = evaluate(PhysicalModification(20e-6, 5e-6), duty)
    assert e2.objective == pytest.approx(0.75 * e2.per_condition_rms[0]
                                         + 0.25 * e2.per_condition_rms[1], rel=1e-12)
    assert e2.per_condition_rms[0] == pytest.approx(ev.per_condition_rms[0], rel=1e-12)


def test_multi_speed_conditions(ctx):
    """Loads x speeds: a speed gets its own receptance; the 5000 rpm entries equal the
    single-speed context's (1e-12)."""
    both = ctx.with_conditions(make_conditions([100, 250], [3000, 5000]))
    e = evaluate(PhysicalModification(10e-6, 0.0), both)
    single = evaluate(PhysicalModification(10e-6, 0.0), ctx)
    assert len(e.per_condition_rms) == 4
    assert e.per_condition_rms[1] == pytest.approx(single.per_condition_rms[0], rel=1e-12)
    assert e.per_condition_rms[0] != pytest.approx(e.per_condition_rms[1], rel=1e-3)


def test_backends_identical(ctx):
    """serial, process pool (2 spawn workers) and Dask (LocalCluster started here: one
    in-process worker, tcp on 127.0.0.1 only, reached through its tcp:// address) give
    bitwise identical results in the candidates' order."""
    from distributed import LocalCluster

    serial = Evaluator(ctx, "serial").map(CANDS)
    with Evaluator(ctx, "pool", workers=2) as ev:
        pool = ev.map(CANDS)
        pool_single = ev.map(CANDS[:3], conditions=(Condition(250.0, 5000.0, 1.0),))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        with Evaluator(ctx, "dask", scheduler=cluster.scheduler_address) as ev:
            dask = ev.map(CANDS)
    for s, p, d in zip(serial, pool, dask):
        assert s.per_condition_rms == p.per_condition_rms == d.per_condition_rms
        assert s.objective == p.objective == d.objective
    assert [e.physical for e in pool] == CANDS
    assert pool_single[1].per_condition_rms == (serial[1].per_condition_rms[3],)


def test_evaluator_errors(ctx):
    """Bad back-end settings are one-line GearTwinErrors naming the quantity (not a CLI
    option: the optimizer node calls the evaluator too)."""
    with pytest.raises(GearTwinError, match="^backend = 'mpi': must be one of"):
        Evaluator(ctx, "mpi")
    with pytest.raises(GearTwinError, match="^scheduler = '127.0.0.1:8786': give the"):
        Evaluator(ctx, "dask", scheduler="127.0.0.1:8786")
    with pytest.raises(GearTwinError, match="^scheduler: the dask back end needs"):
        Evaluator(ctx, "dask")
    with pytest.raises(GearTwinError, match=r"^workers = 0: must be >= 1"):
        Evaluator(ctx, "pool", workers=0)


def test_end_to_end_ltca_candidate(cfg):
    """One full candidate with the LTCA TVMS (three-load fit + 7 loads of dynamics):
    finite, positive RMS; the paper's scheme 4 evaluates; the unmodified pair's RMS grows
    with load (its TVMS shape is load-independent up to Hertz, so the excitation scales
    with the force)."""
    ctx = EvaluationContext.from_config(cfg)
    un = evaluate(Modification(0.0, 0.0), ctx)
    s4 = evaluate(Modification(cfg.scheme("scheme4").a, cfg.scheme("scheme4").b), ctx)
    for e in (un, s4):
        assert all(math.isfinite(x) and x > 0 for x in e.per_condition_rms)
    assert un.per_condition_rms[-1] > un.per_condition_rms[0]
