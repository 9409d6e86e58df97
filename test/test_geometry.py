"""Geometry of the paper's pair against independent closed-form relations.

Each check uses a formula *different* from the one in gear_twin/core/geometry.py, so a wrong
implementation cannot agree with itself. Tolerances are round-off level (1e-9 relative)
unless stated.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gear_twin.config.loader import load_config
from gear_twin.core.geometry import GearGeometry, involute

Z1, Z2, MN, AN, BETA, X1, X2 = 22, 59, 2.0, math.radians(18.5), math.radians(32.0), 0.4578, -0.31


@pytest.fixture(scope="module")
def geo():
    return GearGeometry.from_config(load_config())


def test_working_pressure_angle_from_zero_backlash_condition(geo):
    """alpha_wt from the zero-backlash condition s_w1 + s_w2 = p_w on the working pitch
    circles (tooth thicknesses via the involute function), solved with brentq."""
    at = math.atan(math.tan(AN) / math.cos(BETA))
    mt = MN / math.cos(BETA)

    def backlash(awt):
        rw = [mt * z / 2 * math.cos(at) / math.cos(awt) for z in (Z1, Z2)]
        s = []
        for z, x, r in zip((Z1, Z2), (X1, X2), rw):
            st = mt * (math.pi / 2 + 2 * x * math.tan(AN))          # at the reference circle
            rr = mt * z / 2
            s.append(2 * r * (st / (2 * rr) + involute(at) - involute(awt)))
        return s[0] + s[1] - 2 * math.pi * rw[0] / Z1

    awt = brentq(backlash, math.radians(15), math.radians(30), xtol=1e-15)
    assert geo.working_pressure_angle == pytest.approx(awt, rel=1e-9)
    a = mt * (Z1 + Z2) / 2 * math.cos(at) / math.cos(awt)
    assert geo.center_distance * 1e3 == pytest.approx(a, rel=1e-9)
    assert geo.center_distance * 1e3 == pytest.approx(95.806, abs=5e-4)


def test_contact_ratios_from_tip_pressure_angles(geo):
    """eps_alpha = [z1 (tan a_at1 - tan a_wt) + z2 (tan a_at2 - tan a_wt)] / 2 pi and
    eps_beta = b tan(beta_b) / p_bt (both independent of the roll-length formulas)."""
    (da1, da2), (db1, db2) = geo.tip_diameter, geo.base_diameter
    awt = geo.working_pressure_angle
    eps_a = (Z1 * (math.tan(math.acos(db1 / da1)) - math.tan(awt)) +
             Z2 * (math.tan(math.acos(db2 / da2)) - math.tan(awt))) / (2 * math.pi)
    assert geo.transverse_contact_ratio == pytest.approx(eps_a, rel=1e-9)
    eps_b = 31.5e-3 * math.tan(geo.base_helix_angle) / geo.transverse_base_pitch
    assert geo.overlap_ratio == pytest.approx(eps_b, rel=1e-9)
    assert geo.base_helix_angle == pytest.approx(math.asin(math.sin(BETA) * math.cos(AN)),
                                                 rel=1e-12)


def test_diameters_and_ratio(geo):
    """d = z m_n / cos(beta); the tip shortening k = x1 + x2 - y restores the standard
    bottom clearance c = 0.25 m_n at the working center distance (a = a_d + y m_n)."""
    assert geo.pitch_diameter[0] * 1e3 == pytest.approx(Z1 * MN / math.cos(BETA), rel=1e-12)
    assert geo.gear_ratio == pytest.approx(59 / 22)
    c1 = geo.center_distance - geo.tip_radius[0] - geo.root_radius[1]
    assert c1 == pytest.approx(0.25 * MN * 1e-3, rel=1e-9)
    assert geo.tip_shortening > 0


def test_iso6336_worked_example_by_hand():
    """ISO 6336-1:2019 method B, Eqs. (44)-(48), (61), (62) and Table 9, evaluated by hand for
    a spur pair z = 20/40, x = 0/0, alpha_n = 20 deg, h_fP = 1.25 m_n (the example of
    ISO/TR 6336-30 style): z_n = z, q' = C1 + C2/20 + C3/40 = 0.04723 + 0.0077755 +
    0.00644775 = 0.06145325 mm um/N, c'_th = 16.2725, C_B = (1 + 0.5 (1.2 - 1.25)) (1 - 0)
    = 0.975, c' = 16.2725 * 0.8 * 1 * 0.975 = 12.6926."""
    cfg = load_config(overrides={"gear_pair": {
        "teeth": [20, 40], "helix_angle_deg": 0.0, "profile_shift": [0.0, 0.0],
        "normal_pressure_angle_deg": 20.0, "face_width_mm": [20.0, 20.0]}})
    iso = GearGeometry.from_config(cfg).iso6336()
    assert iso.q_prime == pytest.approx(0.06145325, rel=1e-9)
    assert iso.single_stiffness_theoretical == pytest.approx(16.27252, rel=1e-5)
    assert pytest.approx(0.975) == iso.C_B
    assert iso.single_stiffness == pytest.approx(12.69257, rel=1e-5)
    eps = GearGeometry.from_config(cfg).transverse_contact_ratio
    assert iso.mesh_stiffness_alpha == pytest.approx(12.69257 * (0.75 * eps + 0.25), rel=1e-5)
    assert iso.mesh_stiffness_beta == pytest.approx(0.85 * iso.mesh_stiffness_alpha)


def test_iso6336_profile_shifted_helical_example_by_hand(geo):
    """ISO 6336-1:2019 method B for the paper's pair (x1 = 0.4578, x2 = -0.31, beta = 32 deg,
    alpha_n = 18.5 deg, h_fP = 1.25 m_n), worked by hand - every term of q' is non-zero:

    * sin beta_b = sin beta cos alpha_n = 0.529919 * 0.948324 -> beta_b = 30.167855 deg;
      cos^2 beta_b cos beta = 0.747459 * 0.848048 = 0.633881;
    * z_n = z / (cos^2 beta_b cos beta): z_n1 = 22 / 0.633881 = 34.70684,
      z_n2 = 59 / 0.633881 = 93.07743;
    * q' = C1 + C2/z_n1 + C3/z_n2 + C4 x1 + C5 x1/z_n1 + C6 x2 + C7 x2/z_n2 + C8 x1^2
      + C9 x2^2 (Table 9: C1..C9 = 0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193,
      -0.24188, 0.00529, 0.00182)
      = 0.04723 + 0.00448067 + 0.00277092 - 0.00290703 - 0.00153722 + 0.00059830
      + 0.00080560 + 0.00110868 + 0.00017490 = 0.05272482 mm um/N;
    * c'_th = 1/q' = 18.966398 N/(mm um); C_M = 0.8, C_R = 1 (solid blanks),
      C_B = (1 + 0.5 (1.2 - 1.25)) (1 - 0.02 (20 - 18.5)) = 0.975 * 0.97 = 0.94575;
      c' = c'_th C_M C_R C_B cos beta = 18.966398 * 0.8 * 0.94575 * 0.848048 = 12.169471;
    * c_gamma_alpha = c' (0.75 eps_alpha + 0.25) with eps_alpha = 1.3134296 (checked from
      the tip pressure angles in test_contact_ratios_from_tip_pressure_angles): 12.169471 *
      1.2350722 = 15.030175,
      c_gamma_beta = 0.85 c_gamma_alpha = 12.775649.

    Tolerance 2e-7 relative: the hand values are rounded to 7-8 significant digits. The
    C5 x1/z_n1 and C7 x2/z_n2 terms are 2.9 % and 1.5 % of q'; taking the other gear's
    virtual tooth number in either moves q' by +1.8 % and +2.6 % (10^5 times the
    tolerance)."""
    iso = geo.iso6336()
    assert iso.virtual_teeth[0] == pytest.approx(34.70684, rel=2e-7)
    assert iso.virtual_teeth[1] == pytest.approx(93.07743, rel=2e-7)
    assert iso.q_prime == pytest.approx(0.05272482, rel=2e-7)
    assert iso.single_stiffness_theoretical == pytest.approx(18.966398, rel=2e-7)
    assert pytest.approx(0.94575, rel=1e-12) == iso.C_B
    assert iso.single_stiffness == pytest.approx(12.169471, rel=2e-7)
    assert geo.transverse_contact_ratio == pytest.approx(1.3134296, rel=2e-7)
    assert iso.mesh_stiffness_alpha == pytest.approx(15.030175, rel=2e-7)
    assert iso.mesh_stiffness_beta == pytest.approx(12.775649, rel=2e-7)


def test_blank_masses_positive_and_scale(geo):
    m1, m2 = geo.blank_mass(0), geo.blank_mass(1)
    assert 0.3 < m1 < 1.0 and 2.0 < m2 < 6.0
    # solid disc: J = m r^2 / 2
    rm = 0.25 * (geo.tip_diameter[0] + geo.root_diameter[0])
    assert geo.blank_polar_inertia(0) == pytest.approx(m1 * rm ** 2 / 2)


def test_geometry_cli_json(capsys):
    import json
    from gear_twin.cli.main import main
    assert main(["geometry", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("center_distance_mm", "transverse_pressure_angle_deg",
                "working_pressure_angle_deg", "base_helix_angle_deg", "pitch_diameter_mm",
                "base_diameter_mm", "tip_diameter_mm", "transverse_contact_ratio",
                "overlap_ratio", "gear_ratio", "iso6336"):
        assert key in data
    assert set(data["iso6336"]) >= {"single_stiffness_theoretical", "single_stiffness",
                                    "mesh_stiffness_alpha", "mesh_stiffness_beta"}
    assert np.allclose(data["pitch_diameter_mm"], [51.8838, 139.1431], atol=1e-4)
    assert main(["geometry"]) == 0
    assert "center distance" in capsys.readouterr().out
