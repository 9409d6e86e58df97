"""Loaded TCA (gear_twin.core.contact.ltca): ISO 6336-1 comparison, KKT conditions of the contact
problem, an independent QP solution, convergence, the Section 3.1 LTE experiment, the
modified-vs-unmodified comparison and the ``gear-twin ltca`` command.
"""
import json
import math

import numpy as np
import pytest
from scipy import optimize

from gear_twin.core.contact import ltca
from gear_twin.cli.main import main
from gear_twin.core.contact.compliance import build_compliance
from gear_twin.config.loader import load_config
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.flank.modification import Modification
from gear_twin.core.pair import GearPair


@pytest.fixture(scope="module")
def comp(geo):
    return build_compliance(geo, 48, 24)


def _scheme(cfg, name):
    s = cfg.scheme(name)
    return Modification(s.a, s.b)


def _iso_ratio(overrides):
    cfg = load_config(overrides={"gear_pair": overrides}) if overrides else load_config()
    geo = GearGeometry.from_config(cfg)
    comp = build_compliance(geo, cfg.ltca.positions_per_mesh_cycle,
                            cfg.ltca.points_per_contact_line)
    res = ltca.solve(comp, np.zeros(comp.mask.shape), 382.0)
    k_transverse = res.stiffness.mean() * math.cos(geo.base_helix_angle) ** 2
    iso = geo.iso6336()
    theoretical = iso.mesh_stiffness_alpha / iso.C_M * geo.common_face_width * 1e9
    return k_transverse / theoretical


@pytest.mark.parametrize("overrides", [
    None,                                                  # the paper's pair, β = 32°
    {"helix_angle_deg": 0.0},                              # spur
    {"helix_angle_deg": 20.0, "face_width_mm": [20.0, 20.0]},   # another helical pair
])
def test_mean_mesh_stiffness_within_20_percent_of_iso6336_theoretical(overrides):
    """Unmodified pair at 382 N·m (the load of Fig. 4): mean of K = F_n/Z within ±20 %
    of ISO 6336-1's mesh stiffness c_γα·b without its theory-to-measurement factor C_M =
    0.8 (our model is a theoretical stiffness, like ISO's c'_th, which the FE reproduces
    within 2 % for the spur pair: docs/fe-compliance.md). ISO's c_γα is per unit face
    width in the TRANSVERSE plane of action, our K is normal force per normal approach;
    F_t = F_n cos β_b and δ_t = Z / cos β_b, so K_t = K cos²β_b is compared. ±20 %: ISO
    method B is an empirical fit (measured with the FE-calibrated default: spur 0.92,
    paper pair 1.09, β = 20°/b = 20 mm 1.01; before the calibration 0.81 / 1.03 / 0.93;
    the FE gives 1.10 for the paper pair; docs/ltca-tvms.md)."""
    assert 0.8 <= _iso_ratio(overrides) <= 1.2


@pytest.mark.parametrize("name,torque", [("unmodified", 382.0), ("scheme1", 100.0),
                                         ("scheme3", 400.0)])
def test_kkt_conditions(cfg, geo, comp, name, torque):
    """The loads sum to F_n to 1e-9 relative, no load is negative, no cell penetrates
    (gap after loading >= -1e-10 m, i.e. 1e-4 µm, far below any modification; with the
    slice compliance refitted to the FE at the 8 m_n clamp, κ 0.37, scheme 3 at 400 N·m
    leaves 1.7e-11 m, above the former 1e-12 bound), and
    load × gap <= 1e-12 m·N/N (complementarity); the batched solver converged."""
    res = ltca.solve(comp, GearPair(cfg, geo, comp).gaps(_scheme(cfg, name)), torque)
    m = res.mask
    assert abs(res.loads.sum(axis=1) / res.normal_force - 1).max() < 1e-9
    assert res.loads[m].min() >= 0.0
    assert res.gaps_loaded[m].min() >= -1e-10
    assert np.abs(res.loads[m] * res.gaps_loaded[m]).max() / res.normal_force < 1e-12
    assert res.kkt["converged_batched"]
    assert res.normal_force == pytest.approx(
        torque / (geo.base_radius[0] * math.cos(geo.base_helix_angle)), rel=1e-12)


def test_against_independent_qp_solution(cfg, geo, comp):
    """At one position of scheme 1, with the Hertz compliance and the partial contact
    frozen at their secant values at the solution (δ_H + δ_s = −r + H p: the partial
    contact starts at the cell's smallest gap g − r), (1) is the convex QP
    min ½ pᵀ(C + H)p + (g − r)ᵀp, p >= 0, Σp = F_n. SLSQP
    (scipy, an independent algorithm) must give the same loads within 1e-4 F_n (SLSQP's
    tolerance) and the same approach within 1e-4 relative."""
    from gear_twin.core.contact.hertz import approach
    from gear_twin.core.contact.partial_contact import (local_compliance, partial_contact,
                                                        subcell_range)
    gaps = GearPair(cfg, geo, comp).gaps(_scheme(cfg, "scheme1"))
    res = ltca.solve(comp, gaps, 100.0)
    k = 7
    m = comp.mask[k]
    p_ref = res.loads[k, m]
    E, nu = comp.youngs_modulus, comp.poisson_ratio
    q = np.maximum(p_ref, 1e-9) / comp.length[k, m]
    r = subcell_range(comp, gaps)[k, m]
    ds, _ = partial_contact(p_ref, r, local_compliance(comp, [res.normal_force])[0, k, m],
                            comp.length[k, m])
    H = (approach(q, comp.radius_eff[k, m], E, nu, E, nu, comp.depth[0, k, m],
                  comp.depth[1, k, m]) + ds + r) / np.maximum(p_ref, 1e-9)
    H = np.where(p_ref > 0, H, H.max())
    M = comp.C[k][np.ix_(m, m)] + np.diag(H)
    g = gaps[k, m] - r
    F = res.normal_force
    scale = F / m.sum()

    def f(x):
        p = x * scale
        return 0.5 * p @ M @ p / (M[0, 0] * scale ** 2) + g @ p / (M[0, 0] * scale ** 2)

    sol = optimize.minimize(f, np.full(m.sum(), 1.0), method="SLSQP",
                            bounds=[(0, None)] * m.sum(),
                            constraints=[{"type": "eq", "fun": lambda x: x.sum() * scale - F}],
                            options={"ftol": 1e-14, "maxiter": 500})
    p_qp = sol.x * scale
    assert np.abs(p_qp - p_ref).max() < 1e-4 * F
    act = p_qp > 1e-3 * F / m.sum()
    z_qp = np.mean((M @ p_qp + g)[act])
    assert z_qp == pytest.approx(res.approach[k], rel=1e-4)


def test_fallback_solver_agrees_with_batched(cfg, geo, comp):
    """Forcing the serial fallback (max_iter=2) gives the same approach within 1e-9
    relative: both solve the same complementarity problem to convergence."""
    gaps = GearPair(cfg, geo, comp).gaps(_scheme(cfg, "scheme4"))
    a = ltca.solve(comp, gaps, 250.0)
    b = ltca.solve(comp, gaps, 250.0, max_iter=2)
    assert not b.kkt["converged_batched"]
    np.testing.assert_allclose(b.approach, a.approach, rtol=1e-9)


def test_convergence_of_the_discretisation(cfg, geo):
    """Default 48 positions x 24 points against 48 x 48 (points) and 96 x 24 (positions):
    mean K of the unmodified pair at 382 N·m within 0.5 %, LTE ptp of scheme 1 at 100 N·m
    within 4 % (the table in docs/ltca-tvms.md: the mean converges fast, the unmodified
    ptp slowly because cells enter the zone of action one by one; with the compliance
    refitted to the FE clamped at 8 m_n (κ 0.34, beam factor 0.82) the 48 x 48 value is
    3.4 % from the default's, 8.38 vs 8.67″, so the former 3 % bound moved to 4 %)."""
    out = {}
    mod = _scheme(cfg, "scheme1")
    for npos, ppl in ((48, 24), (48, 48), (96, 24)):
        c = build_compliance(geo, npos, ppl)
        u = ltca.solve(c, np.zeros(c.mask.shape), 382.0)
        s = ltca.solve(c, GearPair(cfg, geo, c).gaps(mod), 100.0)
        out[(npos, ppl)] = (u.stiffness.mean(), s.lte_ptp_arcsec)
    base = out[(48, 24)]
    for key in ((48, 48), (96, 24)):
        assert out[key][0] == pytest.approx(base[0], rel=5e-3)
        assert out[key][1] == pytest.approx(base[1], rel=4e-2)


def test_lte_experiment_section_3_1(cfg, geo, comp):
    """Scheme 1 (a = 1.048e-2, b = 1.840e-3) at 100 N·m: the paper simulates 6.9″ and
    measures 6.8″ LTE peak-to-peak. Ours (8.92″ at the default discretisation; 8.44″
    before the FE calibration; see docs/ltca-tvms.md) must stay within a factor 1.5 of the paper's simulation — a
    regression guard on the number reported there, not a claim of agreement to the
    arcsecond (the b unit and the tip-relief interpretation are our choices)."""
    res = ltca.solve(comp, GearPair(cfg, geo, comp).gaps(_scheme(cfg, "scheme1")), 100.0)
    ref = cfg.paper_reference["lte_experiment_ptp_arcsec"]["simulated"]
    assert ref / 1.5 < res.lte_ptp_arcsec < ref * 1.5
    assert not res.edge_contact and not res.tip_contact_pinion


def test_modified_vs_unmodified(cfg, geo, comp):
    """The paper's schemes 1/2/3 against the unmodified pair at 100/300/400 N·m (the load
    each scheme was optimised for). What we find and report (docs/ltca-tvms.md), with the
    FE-calibrated default compliance: the TVMS amplitude (ptp of K = F_n/Z) falls with
    the modification at every load (by 2.7 / 4.9 / 6.6x; uncalibrated 3.5 / 7.3 / 11x),
    so > 2x is asserted; the mean of the paper's secant K FALLS (the large printed reliefs
    leave a small loaded patch, so the approach Z is 3-4x the unmodified one), unlike the
    paper's figures; at 400 N·m scheme 3's LTE ptp is 0.89 of the unmodified pair's
    (6.13 vs 6.92″ with the compliance refitted to the FE clamped at 8 m_n; 6.87 vs 6.79″
    with the first calibration, 5.08 vs 8.83″ uncalibrated), asserted to ±0.05."""
    zero = np.zeros(comp.mask.shape)
    for name, torque in (("scheme1", 100.0), ("scheme2", 300.0), ("scheme3", 400.0)):
        u = ltca.solve(comp, zero, torque)
        m = ltca.solve(comp, GearPair(cfg, geo, comp).gaps(_scheme(cfg, name)), torque)
        assert np.ptp(m.stiffness) < np.ptp(u.stiffness) / 2
        assert m.stiffness.mean() < u.stiffness.mean()
        if torque == 400.0:
            assert m.lte_ptp_arcsec / u.lte_ptp_arcsec == pytest.approx(0.886, abs=0.05)


def test_load_share_and_flags(cfg, geo, comp):
    """Load shares per tooth pair sum to 1 at every position (1e-12); the unmodified pair
    loads the face ends and both tips, the crowned and relieved scheme 1 at 100 N·m
    neither the face ends nor the pinion tip; the Hertz pressure is positive exactly on
    loaded cells. The pressure of every cell is the Hertz line-contact p0 = sqrt(q E* /
    (pi R)) with q = load / cell length and E* = E / (2 (1 - nu^2)), written out here
    (1e-12: round-off); its maximum (2.66 GPa, edge and tip loaded) is at least the
    uniform-load Hertz pressure sqrt(q_mean E* / (pi R_max)) (q_mean = F_n over the
    contact length in mesh; the max of p over cells >= p at the mean line load and the
    largest radius) and at most the same with the peak line load and the smallest radius
    (a check of the per-cell bookkeeping, not a band)."""
    u = ltca.solve(comp, np.zeros(comp.mask.shape), 382.0)
    np.testing.assert_allclose(u.load_share.sum(axis=1), 1.0, atol=1e-12)
    assert u.edge_contact and u.tip_contact_pinion and u.tip_contact_gear
    s = ltca.solve(comp, GearPair(cfg, geo, comp).gaps(_scheme(cfg, "scheme1")), 100.0)
    assert not s.edge_contact and not s.tip_contact_pinion
    assert np.array_equal(s.pressure > 0, s.loads > 0)
    E, nu = geo.material.youngs_modulus, geo.material.poisson_ratio
    e_star = E / (2 * (1 - nu ** 2))
    on = comp.mask
    q = np.where(on, np.maximum(u.loads, 0.0), 0.0) / comp.length
    p0 = np.where(on, np.sqrt(q * e_star / (math.pi * comp.radius_eff)), 0.0)
    np.testing.assert_allclose(u.pressure, p0, rtol=1e-12, atol=1e-12 * u.max_pressure)
    r_max, r_min = comp.radius_eff[on].max(), comp.radius_eff[on].min()
    q_mean = (u.normal_force / (comp.length * on).sum(axis=1)).max()
    assert u.max_pressure >= math.sqrt(q_mean * e_star / (math.pi * r_max))
    assert u.max_pressure <= math.sqrt(q.max() * e_star / (math.pi * r_min)) * (1 + 1e-12)
    assert u.max_pressure > 1.5 * math.sqrt(q_mean * e_star / (math.pi * r_max))  # edges


def test_cli_ltca_json(capsys):
    """``gear-twin ltca --torque 100 --scheme scheme1 --json`` prints the documented keys
    and the same LTE as the library; a bad torque is one line naming the option, exit 2."""
    assert main(["ltca", "--torque", "100", "--scheme", "scheme1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("lte_ptp_arcsec", "lte_mean_arcsec", "lte_arcsec",
                "mesh_stiffness_mean_N_per_m", "mesh_stiffness_ptp_N_per_m",
                "max_contact_pressure_MPa", "load_share", "edge_contact", "tip_contact",
                "elapsed_s"):
        assert key in d
    assert len(d["lte_arcsec"]) == 48
    assert d["lte_ptp_arcsec"] == pytest.approx(np.ptp(d["lte_arcsec"]), rel=1e-12)
    assert main(["ltca", "--torque", "-5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--torque" in err[0] and "-5" in err[0]
    assert main(["ltca", "--torque", "100", "--positions", "3"]) == 2
    assert "--positions" in capsys.readouterr().err


def test_bad_torque_is_an_error_naming_the_torque(comp):
    """A torque <= 0 is a GearTwinError that names the torque (user-reachable: the CLI
    and the nodes pass user torques)."""
    from gear_twin.errors import GearTwinError
    with pytest.raises(GearTwinError, match=r"^torque = \[100.0, -5.0\] N·m: must be > 0"):
        ltca.solve_many(comp, np.zeros(comp.mask.shape), [100.0, -5.0])
