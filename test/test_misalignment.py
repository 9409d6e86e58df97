"""Misalignment in the LTCA (gear_twin.core.contact.misalignment), the lead slope
correction, K_Hβ against ISO 6336-1 method C (gear_twin.core.contact.iso_khb), the warm
start of the contact solver and the ``gear-twin ltca`` misalignment options."""
import json
import math

import numpy as np
import pytest

from gear_twin.config.loader import load_config
from gear_twin.cli.main import main
from gear_twin.core.contact import ltca
from gear_twin.core.contact.iso_khb import iso_khb_method_c
from gear_twin.core.contact.misalignment import (
    Misalignment,
    contact_pattern,
    face_load,
    lead_gap,
    shaft_slope_per_Nm,
)
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.flank.modification import Modification
from gear_twin.core.pair import GearPair
from gear_twin.errors import GearTwinError

T_HIGH = 400.0


@pytest.fixture(scope="module")
def pair(cfg, geo):
    return GearPair(cfg, geo)


def test_lead_gap_closed_form(geo):
    """Eq. 1 exactly (1e-18 m): linear in z with slope f cos β_b / b, zero at mid-face
    (the aligned datum), ∓ f cos β_b / 2 at the face ends; f > 0 opens the gap at
    z = +b/2."""
    b = geo.common_face_width
    z = np.linspace(-b / 2, b / 2, 11)
    f = 20e-6
    g = lead_gap(geo, z, f)
    cb = math.cos(geo.base_helix_angle)
    assert g[5] == pytest.approx(0.0, abs=1e-18)
    assert g[0] == pytest.approx(-f * cb / 2, rel=1e-12)
    assert g[-1] == pytest.approx(f * cb / 2, rel=1e-12)
    assert np.allclose(np.diff(g), f * cb / 10, rtol=1e-9)
    assert np.allclose(lead_gap(geo, z, -f), g[::-1], atol=1e-18)


def test_a_gap_datum_moves_only_the_approach(pair, geo):
    """A constant c added to every gap (another datum, e.g. the former min-zero shift
    c = cos β_b |f|/2) gives the same loads (1e-9 F_n) and Z + c (1e-12 m); the tangent
    dF/dZ (a central difference of ±0.1 % load) is the same to 1e-6 — only the secant
    F/Z depends on the datum, which is why Eq. 1 fixes it at the aligned pair's."""
    comp = pair.compliance
    f = 20e-6
    c = math.cos(geo.base_helix_angle) * f / 2
    g = pair.gaps((0.0, 0.0), misalignment=Misalignment(f_ma=f))
    loads = [T_HIGH * 0.999, T_HIGH, T_HIGH * 1.001]
    new = ltca.solve_many(comp, g, loads)
    old = ltca.solve_many(comp, np.where(comp.mask, g + c, 0.0), loads)
    for a, b in zip(new, old):
        assert np.abs(a.loads - b.loads).max() <= 1e-9 * a.normal_force
        np.testing.assert_allclose(b.approach, a.approach + c, rtol=0, atol=1e-12)

    def tangent(rs):
        return (rs[2].normal_force - rs[0].normal_force) / (rs[2].approach - rs[0].approach)
    np.testing.assert_allclose(tangent(old), tangent(new), rtol=1e-6)


@pytest.mark.parametrize("f, torque", [(10e-6, 200.0), (20e-6, T_HIGH)])
def test_secant_about_the_aligned_datum_against_the_winkler_closed_form(pair, geo, f,
                                                                       torque):
    """Closed form: a Winkler face (uniform foundation c per unit face width) under the
    gap f_n z / b about mid-face (f_n = f cos β_b) stays in full contact while the
    approach Z exceeds f_n / 2, and then Z = F / (c b) exactly as for the aligned pair: the
    secant about the aligned datum equals the aligned secant and the tangent c b is
    unchanged, whereas a min-zero datum would give F / (Z + f_n/2). The LTCA (full contact
    checked: min Z > f_n / 2 at every position) must give the aligned mean secant and
    tangent within 0.5 % (its face is not uniform — aligned K_Hβ 1.06, the contact lines
    end inside the face — a second-order effect of f; measured 0.01–0.15 %), and the old
    datum's secant is ≥ 15 % lower (what ``ltca --f-ma-um`` used to report)."""
    fn = f * math.cos(geo.base_helix_angle)
    mis = Misalignment(f_ma=f)
    T3 = [torque * 0.999, torque, torque * 1.001]
    a = pair.ltca((0.0, 0.0), T3)
    m = pair.ltca((0.0, 0.0), T3, misalignment=mis)
    assert m[1].approach.min() > fn / 2                     # full contact (closed form)
    assert m[1].stiffness.mean() == pytest.approx(a[1].stiffness.mean(), rel=5e-3)

    def tangent(rs):
        return ((rs[2].normal_force - rs[0].normal_force) /
                (rs[2].approach - rs[0].approach)).mean()
    assert tangent(m) == pytest.approx(tangent(a), rel=5e-3)
    old = (m[1].normal_force / (m[1].approach + fn / 2)).mean()
    assert old < 0.85 * a[1].stiffness.mean()


def test_aligned_pair_is_unchanged_and_correction_cancels_misalignment(pair, cfg):
    """No misalignment: the gaps are the generated flank's (identical arrays). A lead
    slope correction C_β = −f_ma gives gaps identical to the aligned pair's, so the
    LTCA results are identical (no tolerance)."""
    s = cfg.scheme("scheme4")
    mod = Modification(s.a, s.b)
    assert pair.gaps(mod) is pair.flank_gaps(mod)
    mis = Misalignment(f_ma=15e-6)
    assert not np.array_equal(pair.gaps(mod, misalignment=mis), pair.gaps(mod))
    corr = Modification(s.a, s.b, -15e-6)
    np.testing.assert_array_equal(pair.gaps(corr, misalignment=mis), pair.gaps(mod))
    r0 = pair.ltca(mod, [T_HIGH])[0]
    r1 = pair.ltca(corr, [T_HIGH], misalignment=mis)[0]
    np.testing.assert_array_equal(r0.loads, r1.loads)


def test_face_load_integrates_to_the_normal_force_and_moves_with_the_sign(pair):
    """∫ w dz = F_n (1e-9 relative); f > 0 puts the peak at z < 0, f < 0 at z > 0, and
    ±f give the same K_Hβ to 2 % (the helical contact lines are not mirror symmetric)."""
    dz = pair.compliance.grid.cell_width
    plus = pair.ltca((0.0, 0.0), [T_HIGH], misalignment=Misalignment(f_ma=10e-6))[0]
    minus = pair.ltca((0.0, 0.0), [T_HIGH], misalignment=Misalignment(f_ma=-10e-6))[0]
    for r in (plus, minus):
        assert r.face_load.line_load.sum() * dz == pytest.approx(r.normal_force, rel=1e-9)
        assert r.kkt["converged_batched"]
    assert plus.face_load.peak_face < 0 < minus.face_load.peak_face
    assert plus.face_load.khb == pytest.approx(minus.face_load.khb, rel=0.02)
    assert face_load(plus, pair.compliance).khb == plus.face_load.khb


def test_khb_against_the_winkler_closed_form(pair, geo):
    """Second method: a Winkler foundation of the LTCA's own mesh stiffness per unit face
    width c = K_tan / b (the tangent dF/dZ of the aligned pair, by a 1 % load step) under a
    linear gap f_n z/b (f_n = f cos β_b) carries w(z) = F/b + c f_n z/b while in full
    contact, so ΔK_Hβ = c f_n b / (2 F) — the ISO 6336-1 method C formula. The LTCA's
    increase K_Hβ(f) − K_Hβ(0) at f = 4 µm, 400 N·m must agree within 35 %: the LTCA's
    stiffness is not uniform along the face (the contact lines end inside the face, face
    coupling spreads the load), which is what the LTCA adds over the closed form."""
    f = 4e-6
    r0, r1 = pair.ltca((0.0, 0.0), [T_HIGH, T_HIGH * 1.01])
    k_tan = (r1.normal_force - r0.normal_force) / (r1.approach - r0.approach).mean()
    fn = f * math.cos(geo.base_helix_angle)
    predicted = k_tan * fn / (2 * r0.normal_force)
    rf = pair.ltca((0.0, 0.0), [T_HIGH], misalignment=Misalignment(f_ma=f))[0]
    measured = rf.face_load.khb - r0.face_load.khb
    assert measured == pytest.approx(predicted, rel=0.35)


def test_iso_method_c_by_hand(geo):
    """ISO 6336-1 method C by hand for f_ma = 20 µm, f_sh = 0 at T = 400 N·m: F_βx = 20,
    y_β = 3, F_βy = 17 µm; c_γβ = 0.85 c_γα = 12.775649 N/(mm µm) (method B, worked by
    hand in test_geometry.test_iso6336_profile_shifted_helical_example_by_hand);
    F_t = 2 T / d1 = 800 / 0.05188385 m = 15419.06 N (d1 = 22 · 2 / cos 32° = 51.88385 mm),
    F_m/b = 15419.06 / 31.5 = 489.4939 N/mm; linear branch
    K_Hβ = 1 + F_βy c_γβ / (2 F_m/b) = 1 + 17 · 12.775649 / 978.9877 = 1.221848; f_ma =
    200 µm: y_β = 6 (the cap), F_βy = 194, square-root branch sqrt(2 · 194 · 12.775649 /
    489.4939) = 3.182246; f_sh enters × 1.33. Tolerance 1e-6 relative (the hand values'
    7 digits); the F_β terms exact to 1e-12."""
    T = T_HIGH
    c = 12.775649
    w = 489.4939
    assert geo.iso6336().mesh_stiffness_beta == pytest.approx(c, rel=1e-6)
    r = iso_khb_method_c(geo, T, f_ma=20e-6)
    assert (r.F_betax, r.y_beta, r.F_betay) == pytest.approx((20e-6, 3e-6, 17e-6), abs=1e-15)
    assert r.line_load_N_per_mm == pytest.approx(w, rel=1e-6)
    assert r.khb == pytest.approx(1 + 17 * c / (2 * w), rel=1e-6)
    assert r.khb == pytest.approx(1.221848, rel=1e-6)
    big = iso_khb_method_c(geo, T, f_ma=200e-6)
    assert big.y_beta == pytest.approx(6e-6) and big.khb > 2
    assert big.khb == pytest.approx(3.182246, rel=1e-6)
    sh = iso_khb_method_c(geo, T, f_sh=10e-6)
    assert sh.F_betax == pytest.approx(13.3e-6, rel=1e-12)
    with pytest.raises(GearTwinError, match="^f_ma = nan"):
        iso_khb_method_c(geo, T, f_ma=float("nan"))


def test_shaft_slope_projection(cfg, geo):
    """Eq. 3 on a stub static state (θy1 = 1e-4 rad, the rest 0): slope = −b θy1 sin φ.
    On the real 12-DOF model the mesh force tilts the blanks about the line of action
    only, so the lead slope is 0 (below 1e-9 of b·|θ|)."""

    class Stub(DynamicModel):
        def static_state(self, torque_Nm, k_m):
            x = np.zeros(22)
            x[4] = 1e-4
            return x

    stub = Stub(cfg, geo)
    T = stub.reduced_matrices()["T"]
    assert T[4, 4] == 1.0
    b, phi = geo.common_face_width, geo.working_pressure_angle
    assert shaft_slope_per_Nm(stub, 5e8) == pytest.approx(-b * 1e-4 * math.sin(phi),
                                                           rel=1e-12)
    model = DynamicModel(cfg, geo)
    x = model.reduced_matrices()["T"] @ model.static_state(1.0, 5e8)[:11]
    tilt = np.abs(x[[3, 4, 9, 10]]).max()
    assert tilt > 0
    assert abs(shaft_slope_per_Nm(model, 5e8)) < 1e-9 * b * tilt


def test_warm_start_gives_the_same_solution_in_fewer_iterations(pair):
    """Warm start from a neighbouring misalignment: same loads (1e-6 F_n, the solver
    tolerance) and no more PDAS iterations than from the all-active start."""
    comp = pair.compliance
    g1 = pair.gaps((0.0, 0.0), misalignment=Misalignment(f_ma=10e-6))
    g2 = pair.gaps((0.0, 0.0), misalignment=Misalignment(f_ma=12e-6))
    r1 = ltca.solve(comp, g1, T_HIGH)
    cold = ltca.solve(comp, g2, T_HIGH)
    warm = ltca.solve_many(comp, g2, [T_HIGH], start=r1.loads[None])[0]
    assert np.abs(warm.loads - cold.loads).max() <= 1e-6 * cold.normal_force
    assert warm.iterations <= cold.iterations


def test_bad_misalignment_values():
    for kw, msg in (({"f_ma": float("nan")}, "^misalignment.f_ma = nan"),
                    ({"f_hb": 2e-3}, "^misalignment.f_hb = 2000 um")):
        with pytest.raises(GearTwinError, match=msg):
            Misalignment(**kw)
    with pytest.raises(GearTwinError, match="^lead_slope = "):
        Modification(0.0, 0.0, float("inf"))


def test_ltca_cli_misalignment_json(capsys):
    """``ltca --json`` carries the face load, K_Hβ vs ISO and the contact pattern."""
    assert main(["ltca", "--torque", "300", "--f-ma-um", "20", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["misalignment"]["f_ma_um"] == pytest.approx(20.0)
    assert d["khb"] == pytest.approx(d["face_load"]["khb"])
    assert d["khb"] > d["khb_iso"]["khb_iso"] > 1
    assert len(d["face_load"]["line_load_N_per_mm"]) == load_config().ltca.points_per_contact_line
    assert len(d["contact_pattern"]["max_pressure_MPa"]) == 16


def test_ltca_cli_misalignment_keeps_the_stiffness(capsys):
    """``ltca --torque 250 --f-ma-um 20``: the ratio to ISO 6336-1 of the mean stiffness
    within 1 % of the aligned pair's (full contact, the Winkler closed form above: equal;
    it was 0.83 against 1.34 with the min-zero gap datum)."""
    ratios = []
    for f in ("0", "20"):
        assert main(["ltca", "--torque", "250", "--f-ma-um", f, "--json"]) == 0
        ratios.append(json.loads(capsys.readouterr().out)["ratio_to_iso6336"])
    assert ratios[1] == pytest.approx(ratios[0], rel=0.01)


@pytest.mark.parametrize("argv, msg", [
    (["--f-ma-um", "nan"], "misalignment.f_ma_um = nan: must be finite"),
    (["--lead-slope-um", "5000"], "--lead-slope-um = 5000: must be within"),
    (["--f-hb-um", "-2000"], "misalignment.f_hb_um = -2000.0: must be in"),
])
def test_ltca_cli_bad_misalignment(capsys, argv, msg):
    assert main(["ltca", "--torque", "300"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0], err


def test_contact_pattern_shape(pair):
    r = pair.ltca((0.0, 0.0), [T_HIGH])[0]
    pat = contact_pattern(r, pair.compliance, roll_bins=8)
    arr = np.array(pat["max_pressure_MPa"])
    assert arr.shape == (8, pair.compliance.grid.points_per_line)
    assert arr.max() == pytest.approx(r.max_pressure / 1e6, rel=1e-12)
