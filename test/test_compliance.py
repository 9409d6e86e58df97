"""Tooth compliance (gear_twin.core.contact.compliance and its parts tooth_profile,
tooth_beam, face_coupling): reciprocity, definiteness, the tooth profile,
the slice integrals against closed forms, Sainsot's formula, the face-width kernel, cache.
"""
import math

import numpy as np
import pytest

from gear_twin.core.contact import compliance as cm
from gear_twin.core.contact import face_coupling as fc
from gear_twin.core.contact import tooth_beam as tb
from gear_twin.core.contact import tooth_profile as tp
from gear_twin.config.loader import load_config
from gear_twin.core.geometry import GearGeometry, involute


@pytest.fixture(scope="module")
def geo():
    return GearGeometry.from_config(load_config())


@pytest.fixture(scope="module")
def comp(geo):
    return cm.build_compliance(geo, 48, 24)


def test_symmetric_positive_definite_block_diagonal(comp):
    """Reciprocity (Maxwell–Betti): C = Cᵀ exactly (the model is a Gram form, symmetrised
    to the last bit); positive definite on the real cells of every position (smallest
    eigenvalue > 0, condition number < 1e8); entries between tooth pairs two or more
    apart are exactly zero, between adjacent pairs non-zero (the default rim coupling κ of
    Eq. 5)."""
    assert comp.options.rim_coupling != 0
    adjacent_seen = False
    for k in range(comp.n_positions):
        m = comp.mask[k]
        C = comp.C[k][np.ix_(m, m)]
        assert np.array_equal(C, C.T)
        w = np.linalg.eigvalsh(C)
        assert w.min() > 0 and w.max() / w.min() < 1e8
        pair = comp.pair[k][m]
        gap = np.abs(pair[:, None] - pair[None, :])
        assert np.all(C[gap >= 2] == 0.0)
        if np.any(gap == 1):
            assert np.all(C[gap == 1] != 0.0)
            adjacent_seen = True
        assert np.all(comp.C[k][~m] == 0.0)
    assert adjacent_seen


def test_uncoupled_options_give_block_diagonal_pairs(geo):
    """κ = 0: different teeth are uncoupled, C is exactly block diagonal over tooth pairs."""
    c0 = cm.build_compliance(geo, 24, 16, cm.ComplianceOptions(rim_coupling=0.0))
    for k in range(c0.n_positions):
        m = c0.mask[k]
        pair = c0.pair[k][m]
        assert np.all(c0.C[k][np.ix_(m, m)][pair[:, None] != pair[None, :]] == 0.0)


def test_rim_coupling_is_kappa_times_the_foundation_form(geo):
    """Eq. (5): the adjacent-pair entries are linear in κ, equal κ times the same-pair
    formula's foundation part (the beam factor does not enter them), and C stays PSD at
    the limit |κ| = 1/2 (the tridiagonal pair-matrix argument of the module docstring)."""
    build = lambda **kw: cm.build_compliance(geo, 24, 16, cm.ComplianceOptions(**kw))
    a = build(rim_coupling=0.1)
    b = build(rim_coupling=0.3)
    c = build(rim_coupling=0.3, beam_compliance_factor=1.0)
    pair = a.pair
    adj = (np.abs(pair[:, :, None] - pair[:, None, :]) == 1) & \
        a.mask[:, :, None] & a.mask[:, None, :]
    assert adj.any()
    assert np.allclose(b.C[adj], 3 * a.C[adj], rtol=1e-12, atol=0)
    assert np.array_equal(b.C[adj], c.C[adj])
    for kappa in (-0.5, 0.5):
        e = build(rim_coupling=kappa)
        for k in range(e.n_positions):
            m = e.mask[k]
            w = np.linalg.eigvalsh(e.C[k][np.ix_(m, m)])
            assert w.min() > -1e-12 * w.max()


def test_beam_compliance_factor_scales_the_beam_part_only(geo):
    """C is affine in the beam factor f (C = f·C_beam + C_foundation on a tooth pair): equal
    steps of f give equal steps of C, and f = 1, κ = 0 is the slice model of Eqs. (2)-(3)
    whose diagonal parts the components report."""
    build = lambda f: cm.build_compliance(
        geo, 24, 16, cm.ComplianceOptions(beam_compliance_factor=f, rim_coupling=0.0))
    c3, c6, c9 = build(0.3), build(0.6), build(0.9)
    assert np.allclose(c6.C - c3.C, c9.C - c6.C, rtol=0, atol=1e-12 * np.abs(c9.C).max())
    one = build(1.0)
    parts = sum(one.components[f"gear0_{p}_unit_width_diag"]
                for p in ("bending", "shear", "axial"))
    fnd = one.components["gear0_foundation_unit_width_diag"]
    assert np.all(parts[one.mask] > 0) and np.all(fnd[one.mask] > 0)


def test_rack_generated_profile_is_the_involute_above_the_form_circle(geo):
    """The tooth generated as the envelope of the basic rack equals the analytic involute
    ψ(r) = s_t/(2r) + inv α_t − inv α_r above the root form circle (1e-12 rad) and the
    generated fillet joins it at the form diameter of the geometry (1 µm: the geometry's
    form formula is the standard closed form of the same envelope). The tip arc
    thickness 2 r_a ψ(r_a) equals ``geo.tip_thickness`` (1e-9 m)."""
    for k in (0, 1):
        prof = tp.tooth_profile(geo, k)
        rform = geo.form_diameter(k) / 2
        sel = prof.env_r > rform + 1e-6
        assert np.abs(prof.env_psi[sel] - prof.involute_half_angle(prof.env_r[sel])).max() \
            < 1e-12
        dev = np.abs(prof.env_psi - prof.involute_half_angle(
            np.maximum(prof.env_r, prof.base_radius)))
        r_join = prof.env_r[np.nonzero(dev < 1e-9)[0][0]]
        assert r_join == pytest.approx(rform, abs=1e-6)
        ra = geo.tip_radius[k]
        assert 2 * ra * float(prof.involute_half_angle(ra)) == \
            pytest.approx(geo.tip_thickness(k), abs=1e-9)
        assert np.all(np.diff(prof.y) <= 0) and prof.y[-1] > 0


def test_root_half_angle_against_closed_form(geo):
    """θ_f (half angle of the tooth where the fillet meets the root circle) = π/z − X_c /
    (r cos β): the rack tip land half width X_c = π m_n/4 − (h_fP − ρ_fP) tan α_n −
    ρ_fP / cos α_n (normal section), seen in the transverse section and generated on the
    root circle by pure rolling. Tolerance 1e-9 rad."""
    mn, an, b = geo.normal_module, geo.normal_pressure_angle, geo.helix_angle
    hf = geo.rack.dedendum_coefficient * mn
    rho = geo.rack.root_radius_coefficient * mn
    xc = math.pi * mn / 4 - (hf - rho) * math.tan(an) - rho / math.cos(an)
    for k in (0, 1):
        expected = math.pi / geo.teeth[k] - xc / math.cos(b) / geo.pitch_radius[k]
        assert tp.tooth_profile(geo, k).theta_root == pytest.approx(expected, abs=1e-9)


def test_slice_integrals_against_timoshenko_cantilever(geo):
    """For a prismatic tooth (constant half thickness y, length ℓ) loaded perpendicular
    to its axis at the free end, Eq. (2) must reduce to the Timoshenko cantilever
    δ = F ℓ³/(3 E' I) + κ F ℓ/(G A); and for two load points at heights ℓ1 < ℓ2 to the
    Maxwell–Betti cross term F ℓ1² (3 ℓ2 − ℓ1)/(6 E' I) + κ F ℓ1/(G A).
    Tolerance 1e-6 relative (trapezoidal sections, 1200 of them)."""
    E, nu = 210e9, 0.3
    Ep, G = E / (1 - nu ** 2), E / (2 * (1 + nu))
    y, h0, ell = 1.5e-3, 0.02, 4e-3
    hs = np.linspace(h0, h0 + ell, 1200)
    prof = tp.ToothProfile(gear=0, teeth=20, base_radius=0.018, root_radius=h0,
                           tip_radius=h0 + ell, theta_root=0.1, h=hs,
                           y=np.full_like(hs, y), half_angle_ref=0.0)
    beam = tb.BeamIntegrals.of(prof, Ep)
    zero = np.zeros(4)

    def lp(l_):
        return tb.LoadPoint(np.array([h0 + l_]), np.array([h0 + l_]), np.array([1.0]),
                             np.array([0.0]), np.array([y]))
    A, I = 2 * y, (2 * y) ** 3 / 12
    parts = tb.unit_width_parts(beam, zero, E, Ep, G, 1.0, h0, 1.0, lp(ell), lp(ell))
    B = parts["bending"] + parts["shear"]
    assert float(B[0]) == pytest.approx(ell ** 3 / (3 * Ep * I) + 1.2 * ell / (G * A),
                                        rel=1e-6)
    l1, l2 = 0.4 * ell, ell
    parts = tb.unit_width_parts(beam, zero, E, Ep, G, 1.0, h0, 1.0, lp(l1), lp(l2))
    B = parts["bending"] + parts["shear"]
    assert float(B[0]) == pytest.approx(l1 ** 2 * (3 * l2 - l1) / (6 * Ep * I)
                                        + 1.2 * l1 / (G * A), rel=1e-6)


def test_foundation_diagonal_is_sainsot_formula(geo):
    """With transverse sections the diagonal foundation term is Sainsot et al. (2004):
    cos²α/E [L* (u_f/S_f)² + M* u_f/S_f + P*(1 + Q* tan²α)] per unit face width, with
    u_f the distance from the root circle to where the load line crosses the centre-line
    and S_f = 2 r_f sin θ_f, evaluated here from the load angle directly. L*, M*, P*, Q*
    from Sainsot's Table 1 written out here (X* = A/θ_f² + B h_f² + C h_f/θ_f + D/θ_f +
    E h_f + F), not from the product's copy. Tolerance 1e-12 relative."""
    E = geo.material.youngs_modulus
    prof = tp.tooth_profile(geo, 0)
    table1 = {  # Sainsot, Velex, Duverger, J. Mech. Des. 126 (2004) 748, Table 1
        "L": (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
        "M": (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
        "P": (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
        "Q": (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904)}
    th, hf = prof.theta_root, 2.0
    L, M, P, Q = (A / th ** 2 + B * hf ** 2 + C * hf / th + D / th + E_ * hf + F_
                  for A, B, C, D, E_, F_ in table1.values())
    found = tb.sainsot_coefficients(th, hf)
    np.testing.assert_allclose(found, [L, M, P, Q], rtol=1e-12)
    rf = prof.root_radius
    Sf = 2 * rf * math.sin(prof.theta_root)
    r = np.array([geo.form_diameter(0) / 2 * 1.01, geo.pitch_radius[0], geo.tip_radius[0]])
    lp = tb.load_points(prof, r, 1.0, 0.0, 1.0, "transverse")
    beam = tb.BeamIntegrals.of(prof, 2.3e11)
    parts = tb.unit_width_parts(beam, found, E, 2.3e11, 8e10, Sf, rf, 1.0, lp, lp)
    rb = prof.base_radius
    alpha = np.arccos(rb / r) - prof.involute_half_angle(r)
    h, yy = r * np.cos(prof.involute_half_angle(r)), r * np.sin(prof.involute_half_angle(r))
    uf = h - yy * np.tan(alpha) - rf
    ref = np.cos(alpha) ** 2 / E * (L * (uf / Sf) ** 2 + M * uf / Sf
                                    + P * (1 + Q * np.tan(alpha) ** 2))
    np.testing.assert_allclose(parts["foundation"], ref, rtol=1e-12)
    # Sainsot's polynomial values lie in the ranges of the published fit
    assert 6.8 < L < 7.0 and 1.0 < M < 3.3 and 2.5 < P < 13.5 and 0.14 < Q < 0.62


def test_face_kernel_partition_of_unity_and_edges():
    """Pasternak Green's function with free ends, cell-averaged exactly: a uniform load
    over the whole face gives the unit-width deflection (Σ_j W_ij Δz = 1, 1e-12); the
    kernel matrix is symmetric PD; a load at a free end deflects ~2× a mid-face load for
    b >> λ (ratio of self terms in [1.8, 2.05] for cells of λ/10); the kernel decays as
    e^{-Δz/λ} in the middle (ratio of two interior entries, 1e-3: the image terms of the
    free ends add ~e^{-2·5λ/λ} there)."""
    b, lam, n = 0.03, 0.003, 100
    dz = b / n
    z = -b / 2 + (np.arange(n) + 0.5) * dz
    W = fc.face_kernel(z[:, None], z[None, :], dz, b, lam)
    np.testing.assert_allclose(W.sum(axis=1) * dz, 1.0, rtol=1e-12)
    assert np.allclose(W, W.T, rtol=1e-13, atol=0)
    assert np.linalg.eigvalsh(W).min() > 0
    assert 1.8 < W[0, 0] / W[n // 2, n // 2] < 2.05
    i = n // 2
    assert W[i, i + 12] / W[i, i + 2] == pytest.approx(math.exp(-10 * dz / lam), rel=1e-3)


def test_plate_sections_differ_from_transverse_only_for_helical(geo):
    """The plate (normal-section) model equals the transverse slice model for a spur pair
    (1e-12) and is more compliant for the helical default (the axial component of the
    flank normal bends the oblique tooth plate): diag ratio in (1.1, 2.5)."""
    spur = GearGeometry.from_config(load_config(overrides={"gear_pair":
                                                           {"helix_angle_deg": 0.0}}))
    a = cm.build_compliance(spur, 16, 12, cm.ComplianceOptions(section="normal"))
    b = cm.build_compliance(spur, 16, 12, cm.ComplianceOptions(section="transverse"))
    np.testing.assert_allclose(a.C, b.C, rtol=1e-12, atol=0)
    a = cm.build_compliance(geo, 16, 12, cm.ComplianceOptions(section="normal"))
    b = cm.build_compliance(geo, 16, 12, cm.ComplianceOptions(section="transverse"))
    r = np.einsum("kii->ki", a.C)[a.mask] / np.einsum("kii->ki", b.C)[b.mask]
    assert r.min() > 1.1 and r.max() < 2.5


def test_cache_in_memory_and_on_disk(geo, tmp_path):
    """The build is cached: the same arguments return the same object; different options
    a different one; the on-disk cache round-trips the arrays exactly."""
    a = cm.build_compliance(geo, 16, 12)
    assert cm.build_compliance(geo, 16, 12) is a
    c = cm.build_compliance(geo, 16, 12, cm.ComplianceOptions(coupling_length_factor=2.0))
    assert c is not a and not np.allclose(c.C, a.C, rtol=1e-3, atol=0)
    d1 = cm.build_compliance(geo, 16, 12, disk_cache=str(tmp_path))
    assert list(tmp_path.glob("compliance-*.npz"))
    cm.clear_cache()
    d2 = cm.build_compliance(geo, 16, 12, disk_cache=str(tmp_path))
    assert d2 is not d1
    np.testing.assert_array_equal(d1.C, d2.C)
    np.testing.assert_array_equal(d1.radius_eff, d2.radius_eff)


def test_involute_reference_constant(geo):
    """ψ at the reference circle is s_t/(2 r) (transverse tooth thickness of ISO 21771,
    s_t = m_t (π/2 + 2 x tan α_n)); tolerance 1e-14 rad."""
    for k in (0, 1):
        prof = tp.tooth_profile(geo, k)
        r = geo.pitch_radius[k]
        st = geo.transverse_module * (math.pi / 2 + 2 * geo.pair.profile_shift[k]
                                      * math.tan(geo.normal_pressure_angle))
        assert float(prof.involute_half_angle(r)) == pytest.approx(st / (2 * r), abs=1e-14)
        assert prof.half_angle_ref == pytest.approx(
            st / (2 * r) + involute(geo.transverse_pressure_angle), abs=1e-15)


@pytest.mark.parametrize("kwargs,start", [
    ({"section": "oblique"}, "section = 'oblique': must be"),
    ({"coupling_length_factor": 0.0}, "coupling_length_factor = 0.0: must be > 0"),
    ({"solid_blank_hf": 9.0}, "solid_blank_hf = 9.0: must be in [1.4, 7]"),
    ({"rim_coupling": 0.6}, "rim_coupling = 0.6: must be in [-0.5, 0.5]"),
    ({"beam_compliance_factor": 0.0}, "beam_compliance_factor = 0.0: must be in (0, 2]"),
])
def test_bad_options_are_errors_naming_the_option(kwargs, start):
    from gear_twin.errors import GearTwinError
    with pytest.raises(GearTwinError) as err:
        cm.ComplianceOptions(**kwargs)
    assert str(err.value).startswith(start), str(err.value)
