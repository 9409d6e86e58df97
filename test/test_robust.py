"""Robust objective (gear_twin.core.optimize.robust), the lead slope as the GA's third
variable, the tangent-stiffness refusal and the ``optimize`` robust / tolerance options."""
import json
from dataclasses import replace

import numpy as np
import pytest

from gear_twin.cli.main import main
from gear_twin.config.loader import load_config
from gear_twin.config.schema import ToleranceConfig
from gear_twin.core.flank.modification import PhysicalModification
from gear_twin.core.optimize.ga import optimize
from gear_twin.core.optimize.objective import (
    EvaluationContext,
    SyntheticProvider,
    TvmsProvider,
    evaluate,
)
from gear_twin.core.optimize.robust import RobustObjective, iso1328_tolerances, lattice_points
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError
from gear_twin.units import UM, from_um

CAND = PhysicalModification(from_um(4.0), from_um(35.0))


@pytest.fixture(scope="module")
def ctx(cfg, geo):
    """The real LTCA context on two loads (keeps the module fast)."""
    from gear_twin.core.optimize.objective import make_conditions
    return EvaluationContext.from_config(cfg, conditions=make_conditions([150, 350], [5000]),
                                         pair=GearPair(cfg, geo))


@pytest.mark.parametrize("n", [1, 2, 5, 7, 12])
def test_lattice_marginals_are_the_midpoint_rule(n):
    """Every coordinate of the n nodes is a permutation of (j + ½)/n (n = 1: ½)."""
    u = lattice_points(n)
    mid = (np.arange(n) + 0.5) / n
    for d in range(u.shape[1]):
        np.testing.assert_allclose(np.sort(u[:, d]), mid, atol=1e-12)


def test_iso1328_tolerances_by_hand(geo):
    """ISO 1328-1:2013 eqs. (7), (10), (11) at grade 5 and the √2 step per grade."""
    d, b, m = geo.pitch_diameter[0] * 1e3, geo.face_width[0] * 1e3, geo.normal_module * 1e3
    t5 = iso1328_tolerances(geo, 5)
    assert t5["f_Halpha"] == pytest.approx((0.4 * m + 0.001 * d + 4) * UM, rel=1e-12)
    assert t5["f_Hbeta"] == pytest.approx((0.05 * d ** 0.5 + 0.35 * b ** 0.5 + 4) * UM,
                                          rel=1e-12)
    assert t5["f_fbeta"] == pytest.approx((0.07 * d ** 0.5 + 0.45 * b ** 0.5 + 4) * UM,
                                          rel=1e-12)
    t7 = iso1328_tolerances(geo, 7)
    assert t7["f_Hbeta"] == pytest.approx(2 * t5["f_Hbeta"], rel=1e-12)


def test_robust_mean_is_the_average_of_independent_evaluations(ctx):
    """Second method: the mean and p90 equal the plain average / np.percentile of
    ``evaluate`` at each node computed cold (no warm start, fresh pair) on the exact
    flank of the deviated amounts (a new (a, b) solve per node): agreement within 0.3 %
    (measured 0.1 %): the robust objective moves the gaps linearly in the deviations
    (amount_sensitivity) instead of generating each node's flank."""
    rob = RobustObjective(ctx)
    res = rob.evaluate(CAND)
    fresh = EvaluationContext.from_config(ctx.cfg, conditions=ctx.conditions,
                                          pair=GearPair(ctx.cfg, ctx.geo, ctx.pair.compliance))
    per = []
    for pt in rob.points:
        cand = PhysicalModification(max(0.0, CAND.tip_relief + pt.d_tip),
                                    max(0.0, CAND.crown + pt.d_crown),
                                    lead_slope=pt.d_lead)
        per.append(evaluate(cand, fresh, misalignment=fresh.pair.misalignment.shifted(
            pt.f_ma)).objective)
    np.testing.assert_allclose(res.per_point, per, rtol=3e-3)
    assert res.mean == pytest.approx(np.mean(per), rel=3e-3)
    assert res.p90 == pytest.approx(np.percentile(res.per_point, 90), rel=1e-12)
    assert res.nominal.objective == pytest.approx(evaluate(CAND, fresh).objective, rel=1e-9)
    assert len(set(np.round(res.per_point, 9))) == 5     # the nodes differ


def test_gaps_are_linear_in_the_amounts(ctx):
    """The basis of the fast tolerance nodes: the exact flank gaps of (t + δt, c + δc)
    against the linear prediction from amount_sensitivity, δt = 6.9 µm, δc = −10 µm
    around (4, 35) µm: error below 0.5 % of the largest gap change (measured 0.3 %)."""
    pair = ctx.pair
    Gt, Gc = pair.amount_sensitivity()
    g0 = pair.flank_gaps(pair.from_physical(CAND))
    dt, dc = 6.9e-6, -10e-6
    exact = pair.flank_gaps(pair.from_physical(PhysicalModification(
        CAND.tip_relief + dt, CAND.crown + dc)))
    m = pair.compliance.mask
    change = np.abs(np.where(m, exact - g0, 0)).max()
    err = np.abs(np.where(m, g0 + dt * Gt + dc * Gc - exact, 0)).max()
    assert change > 5e-6 and err < 5e-3 * change


def test_degenerate_distribution_gives_the_nominal(ctx):
    """Zero f_ma range and zero tolerance scale: every node is the nominal design, so
    mean = p90 = the nominal Eq. 34 (1e-9 relative)."""
    tol = ToleranceConfig(f_ma_range=(0.0, 0.0), scale=0.0, points=5)
    res = RobustObjective(ctx, tolerance=tol).evaluate(CAND)
    nominal = evaluate(CAND, ctx).objective
    assert res.mean == pytest.approx(nominal, rel=1e-9)
    assert res.p90 == pytest.approx(nominal, rel=1e-9)


@pytest.mark.parametrize("tol, msg", [
    (ToleranceConfig(points=0), "^tolerance.points = 0: must be an integer >= 1"),
    (ToleranceConfig(f_ma_range=(5e-6, -5e-6)), "^tolerance.f_ma_range_um = \\[5, -5\\]"),
    (ToleranceConfig(scale=-1.0), "^tolerance.scale = -1: must be >= 0"),
    (ToleranceConfig(f_ma_range=(float("nan"), 0.0)), "^tolerance.f_ma_range_um = nan"),
    (ToleranceConfig(iso1328_grade=0), "^tolerance.iso1328_grade = 0"),
])
def test_bad_tolerances_are_refused(tol, msg):
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
    with pytest.raises(GearTwinError, match=msg):
        RobustObjective(ctx, tolerance=tol)


def test_robust_context_drives_the_ga_and_the_third_variable():
    """On the synthetic provider (ripple grows with |C_β + f_ma|) with f_ma = +10 µm, the
    GA over (tip, crown, lead slope) finds C_β within 3 µm of −10 µm (the cancellation),
    and the robust context's evaluations carry a RobustResult with the robust mean as the
    objective."""
    cfg = load_config(overrides={"misalignment": {"f_ma_um": 10.0,
                                                  "lead_slope_bounds_um": [-30, 30]}})
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    res = optimize(ctx, population=20, generations=20, seed=3, progress=False)
    assert res.best.lead_slope == pytest.approx(-10e-6, abs=3e-6)
    d = res.to_dict()
    assert d["best"]["lead_slope_um"] == pytest.approx(res.best.lead_slope / UM)
    rctx = RobustObjective(ctx, tolerance=replace(cfg.tolerance, points=5)).context()
    ev = evaluate(CAND, rctx)
    assert ev.robust is not None and ev.objective == ev.robust.mean
    assert len(ev.robust.per_point) == 5


def _model(c1, c2, c3, definition, geo):
    from gear_twin.core.contact.tvms import TvmsModel
    from gear_twin.core.contact.ltca import normal_force
    n = c2.size
    return TvmsModel(phases=np.arange(n) / n, coefficients=np.stack([c1, c2, c3], axis=1),
                     fit_loads_Nm=(100.0, 250.0, 400.0),
                     force_per_torque=normal_force(geo, 1.0), definition=definition)


def test_tangent_equals_secant_for_a_load_independent_stiffness(cfg, geo):
    """Item 7: Z = P/K(t) (c1 = c3 = 0): K_t = K_s and e = Z − P/K_t = 0, so the consistent
    tangent form F = K_t (y − e) gives the secant X (1e-12 relative) at every load."""
    from gear_twin.core.dynamics.model import DynamicModel
    model = DynamicModel(cfg, geo)
    th = 2 * np.pi * np.arange(48) / 48
    c2 = 1 / (6e8 * (1 + 0.05 * np.cos(th) + 0.02 * np.cos(5 * th)))
    zero = np.zeros(48)
    for T in (100.0, 400.0):
        ks = _model(zero, c2, zero, "secant", geo).mesh_stiffness(T)
        kt = _model(zero, c2, zero, "tangent", geo).mesh_stiffness(T)
        assert np.abs(kt.excitation).max() < 1e-20
        assert model.rms_accel(kt, T, 5000.0) == pytest.approx(
            model.rms_accel(ks, T, 5000.0), rel=1e-12)


def test_tangent_form_is_quasi_static_at_low_speed(cfg, geo):
    """Independent check of the excitation term: at 1 rpm (mesh frequency 0.37 Hz, far
    below every mode) the periodic response is the static one, y(t) = Z(t) of the TVMS
    model, for a pair with a geometric TE and Hertz-like hardening (c1, c3 ≠ 0) — in both
    the secant and the tangent form (0.1 % of the ptp of Z: the remaining dynamic part)."""
    from gear_twin.core.dynamics.model import DynamicModel
    model = DynamicModel(cfg, geo)
    th = 2 * np.pi * np.arange(48) / 48
    c1 = 2e-6 * (1 + np.cos(th)) + 0.5e-6 * (1 + np.cos(6 * th))
    c2 = np.full(48, 1.2e-9)
    c3 = 4e-8 * (1 + 0.1 * np.sin(th))
    T = 250.0
    for d in ("secant", "tangent"):
        tm = _model(c1, c2, c3, d, geo)
        ss = model.steady_state(tm.mesh_stiffness(T), T, 1.0, points=48)
        Z = tm.deflection(T)
        assert np.abs(ss.loa_disp_m - Z).max() < 1e-3 * np.ptp(Z), d


def test_tangent_refused_by_the_plant_only(geo):
    """The harmonic balance takes the tangent form; the twin's time stepper (plant) has no
    excitation term, so it refuses it with one line naming the config key."""
    from gear_twin.core.rig.plant import DynamicsPlant
    tcfg = load_config(overrides={"ltca": {"stiffness_definition": "tangent"}})
    TvmsProvider(GearPair(tcfg, geo))          # accepted
    with pytest.raises(GearTwinError, match="^ltca.stiffness_definition = 'tangent': the "
                                            "twin's time stepper needs 'secant'"):
        DynamicsPlant(tcfg)


def test_optimize_cli_robust_json(capsys):
    """``optimize --robust`` (synthetic stiffness, tiny GA) reports mean, p90, nominal."""
    assert main(["optimize", "--stiffness", "synthetic", "--workers", "1", "--pop", "4",
                 "--generations", "2", "--quiet", "--robust", "--robust-points", "5",
                 "--lead-slope-bounds-um=-20,20", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    rob = d["robust"]
    assert len(rob["points"]) == 5
    assert rob["robust_p90_m_s2"] >= min(rob["per_point_m_s2"])
    assert d["objective_m_s2"] == pytest.approx(rob["robust_mean_m_s2"])
    assert -20 <= d["best"]["lead_slope_um"] <= 20


@pytest.mark.parametrize("argv, msg", [
    (["--robust-points", "0"], "tolerance.points = 0: must be in [1, 1000]"),
    (["--f-ma-range-um", "5,-5"], "tolerance.f_ma_range_um = [5.0, -5.0]: needs lower"),
    (["--f-ma-range-um", "nan,5"], "--f-ma-range-um 'nan,5': nan is not a finite"),
    (["--tolerance-scale", "-1"], "tolerance.scale = -1.0: must be in [0, 100]"),
    (["--lead-slope-bounds-um=-2000,0"], "misalignment.lead_slope_bounds_um[0] = -2000"),
])
def test_optimize_cli_bad_tolerance(capsys, argv, msg):
    assert main(["optimize", "--stiffness", "synthetic", "--workers", "1", "--pop", "4",
                 "--generations", "1", "--quiet", "--robust"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0], err


def test_dynamics_command_tangent_json(tmp_path, capsys):
    """``gear-twin dynamics`` on a tangent config: the consistent form, JSON carries the
    curve (its samples) and X differs from the secant's by less than 10 % for the
    unmodified pair at 100 N·m (measured 2.3 %: K_t > K_s shifts the modes)."""
    path = tmp_path / "tangent.yaml"
    path.write_text("ltca:\n  stiffness_definition: tangent\n")
    assert main(["dynamics", "--config", str(path), "--torque", "100", "--json"]) == 0
    t = json.loads(capsys.readouterr().out)
    assert main(["dynamics", "--torque", "100", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert len(t["tvms_N_per_m"]) == 48
    assert t["rms_accel_m_s2"] == pytest.approx(s["rms_accel_m_s2"], rel=0.10)
    assert t["rms_accel_m_s2"] != s["rms_accel_m_s2"]


def test_robust_context_follows_the_evaluators_conditions():
    """Evaluator.map(conditions=...) on a robust context evaluates the robust mean at
    those conditions (a single-load robust optimum), equal to a RobustObjective built on
    them (1e-12 relative; synthetic stiffness)."""
    from gear_twin.core.optimize.evaluator import Evaluator
    from gear_twin.core.optimize.objective import make_conditions
    ctx = EvaluationContext.from_config(load_config(), provider=SyntheticProvider())
    one = make_conditions([300.0], [5000.0])
    with Evaluator(RobustObjective(ctx).context()) as ev:
        got = ev.map([CAND], conditions=one)[0]
    want = RobustObjective(ctx.with_conditions(one)).evaluate(CAND).mean
    assert len(got.per_condition_rms) == 1
    assert got.objective == pytest.approx(want, rel=1e-12)


def _refined_rms(ks, rec, F, cm, band):
    """Independent reference of X (Eq. 35): the complex system of solve_harmonics built in
    extended precision (np.clongdouble) and solved by iterative refinement (residuals in
    extended precision, six corrections), then Parseval over the band."""
    from gear_twin.core.dynamics import harmonic_balance as hb
    N, wm = rec.harmonics, rec.mesh_omega
    kk = ks.two_sided(2 * N)
    ke = hb.tangent_excitation(ks, kk, N)
    L = np.clongdouble
    n = np.arange(-N, N + 1)
    D = (n[:, None] - n[None, :]) + 2 * N
    Hn = np.zeros(2 * N + 1, dtype=L)
    Hn[N + 1:] = rec.H[1:]
    Hn[:N] = np.conj(rec.H[1:][::-1])
    A = kk.astype(L)[D] * Hn[:, None]
    A[np.arange(2 * N + 1), np.arange(2 * N + 1)] += \
        1 + 1j * n.astype(np.longdouble) * np.longdouble(wm) * np.longdouble(cm) * Hn
    A[N, :] = kk.astype(L)[D[N]]
    b = np.zeros(2 * N + 1, dtype=L)
    if ke is not None:
        b[:] = Hn * ke.astype(L)
        b[N] = ke[N]
    b[N] += F
    Ad = A.astype(complex)
    y = np.linalg.solve(Ad, b.astype(complex)).astype(L)
    for _ in range(6):
        y = y + np.linalg.solve(Ad, (b - A @ y).astype(complex)).astype(L)
    hi = N if band is None else min(band, N)
    k = np.arange(1, hi + 1)
    return float(np.sqrt(2 * np.sum(np.abs((k * wm) ** 2 * y[N + 1:N + 1 + hi].astype(complex))
                                    ** 2)))


@pytest.mark.parametrize("tangent", [False, True])
@pytest.mark.parametrize("band", [None, 5])
def test_real_form_harmonic_balance_equals_a_refined_solve(cfg, geo, tangent, band):
    """The fast X of Eq. 35 (rms_acceleration: the real form of the system, one real LU)
    against the refined extended-precision solve (_refined_rms) on random stiffness
    curves (ripple 5–30 %, three speeds, secant and tangent, all harmonics and a band of
    5): within 1e-12 relative (round-off of one double LU; the complex double solve of
    solve_harmonics, REAL_FORM off, agrees within 1e-10 here)."""
    from gear_twin.core.dynamics import harmonic_balance as hb
    from gear_twin.core.dynamics.model import DynamicModel
    from gear_twin.core.dynamics.stiffness import TangentCurve, as_stiffness
    model = DynamicModel(cfg, geo)
    rng = np.random.default_rng(7)
    for i in range(6):
        phase = np.arange(48) / 48
        k = 4e8 * (1 + rng.uniform(0.05, 0.3) * np.sin(2 * np.pi * rng.integers(1, 4) * phase)
                   + 0.05 * rng.standard_normal(48))
        ks = as_stiffness(TangentCurve(k, 1e-6 * rng.standard_normal(48)) if tangent else k)
        rec = model.receptance([3000.0, 5000.0, 7000.0][i % 3])
        F, cm = model.static_force(100.0 + 50 * i), model.mesh_damping(ks.mean)
        ref = _refined_rms(ks, rec, F, cm, band)
        assert hb.rms_acceleration(ks, rec, F, cm, band) == pytest.approx(ref, rel=1e-12)
        try:
            hb.REAL_FORM = False
            assert hb.rms_acceleration(ks, rec, F, cm, band) == pytest.approx(ref, rel=1e-10)
        finally:
            hb.REAL_FORM = True
    with pytest.raises(GearTwinError, match="objective.mesh_harmonics = 0"):
        hb.rms_acceleration(ks, rec, F, cm, 0)


def test_real_form_is_the_accurate_one_on_the_robust_optimum(ctx):
    """On the robust nodes of the default robust GA optimum (tip relief 0, crown 38.2 µm)
    at 350 N·m the system is ill-conditioned (cond ~2e9): the complex double solve is off
    the refined one (_refined_rms) by up to 5.4e-7 relative (measured), the real form
    within 1e-11 (measured 2e-16 on the worst node): the reason the robust objective of
    that design moves by 3.3e-9 between the two forms."""
    import gear_twin.core.optimize.robust as robust
    from gear_twin.core.dynamics import harmonic_balance as hb
    from gear_twin.core.dynamics.stiffness import as_stiffness
    from gear_twin.core.flank.modification import Modification
    m0 = Modification(2.450589005269898e-11, 0.00147912581641638)
    rob = RobustObjective(ctx)
    model, rec = ctx.model, ctx.receptances[5000.0]
    worst = 0.0
    nodes = [(j, Modification(m0.a, m0.b, rob.points[j].d_lead),
              ctx.pair.misalignment.shifted(rob.points[j].f_ma),
              (max(0.0, rob.points[j].d_tip), rob.points[j].d_crown))   # δt < 0 clipped
             for j in rob._order]
    for tvms in robust._node_models(ctx, nodes):
        ks = as_stiffness(tvms.stiffness(350.0))
        F, cm = model.static_force(350.0), model.mesh_damping(ks.mean)
        ref = _refined_rms(ks, rec, F, cm, None)
        assert hb.rms_acceleration(ks, rec, F, cm) == pytest.approx(ref, rel=1e-11)
        try:
            hb.REAL_FORM = False
            worst = max(worst, abs(hb.rms_acceleration(ks, rec, F, cm) / ref - 1))
        finally:
            hb.REAL_FORM = True
    assert worst > 1e-9          # the case is the ill-conditioned one the docstring names


@pytest.mark.parametrize("definition, shafts", [("secant", False), ("tangent", True)])
def test_lean_nodes_equal_the_providers_path(cfg, geo, definition, shafts):
    """The fast node (robust.LEAN_NODES: ltca.solve_loads, Eq. 23 fitted on the approaches
    alone) against the provider's path (evaluate_with_state: full LtcaResults, the pair's
    tvms_deviated / tvms), cold on two fresh pairs: the same contact solve and fit, so
    every node's Eq. 34 and X_i are bit-identical (tolerance 0), for a design whose tip
    relief the deviations clip (0 µm) and one they do not; and the same with a
    misalignment whose slope grows with the load (the shafts' tilt: three gap fields;
    without it one field serves the three fit loads)."""
    import gear_twin.core.optimize.robust as robust
    from gear_twin.core.optimize.objective import make_conditions
    over = {"ltca": {"stiffness_definition": definition},
            "misalignment": {"f_ma_um": 3.0, "shaft_deflection": shafts}}
    dcfg = load_config(overrides=over)
    conds = make_conditions([150, 350], [5000])
    out = {}
    try:
        for lean in (False, True):
            robust.LEAN_NODES = lean
            c = EvaluationContext.from_config(dcfg, conditions=conds,
                                              pair=GearPair(dcfg, geo))
            rob = RobustObjective(c)
            out[lean] = [rob.evaluate(d, nominal=False) for d in
                         (CAND, PhysicalModification(0.0, from_um(20.0)))]
    finally:
        robust.LEAN_NODES = True
    for ref, fast in zip(out[False], out[True]):
        assert fast.per_point == ref.per_point
        assert fast.per_condition_mean == ref.per_condition_mean
        assert fast.mean == ref.mean and fast.p90 == ref.p90
    assert len(set(out[True][0].per_point)) == 5
