"""(a, b) <-> physical amounts, and the amounts measured on the generated surface.

The brief's tolerance for "printed amounts = measured deviation" is 0.1 um or 1 %; the
conversion is computed from the generated surface, so we assert 1 nm, measured on the
*full* (u, d1) generation (an independent path from the fast model the conversion uses).
Round trips are asserted to 1e-13 m on the amounts and 1e-9 relative on the coefficients
(the solver stops at 1e-14 m).
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from gear_twin.errors import GearTwinError
from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.flank.physical import crown_ends, from_physical, max_b, to_physical
from gear_twin.core.flank.surfaces import deviation_full


def _schemes(cfg):
    return [Modification.from_scheme(s) for s in cfg.schemes]


def test_printed_amounts_match_the_generated_surface(geo, cfg):
    """For every Table 3 scheme: tip relief at the end of the path of contact, root
    relief at the SAP (mid-face) and the crown at the pinion face ends (reference circle,
    relative to mid-face, mean of the two ends) equal the normal deviation measured on the
    fully generated flank (Eqs. 24-33) within 1 nm."""
    s_sap, s_tip = geo.path_of_contact
    s_ref = geo.base_radius[0] * math.tan(geo.transverse_pressure_angle)
    half = geo.face_width[0] / 2
    for mod in _schemes(cfg):
        phys = to_physical(mod, geo, cfg.modification)
        measured = deviation_full(geo, mod, cfg.modification,
                                  np.array([s_tip, s_sap, s_ref, s_ref, s_ref]),
                                  np.array([0.0, 0.0, -half, half, 0.0]))
        assert phys.tip_relief == pytest.approx(measured[0], abs=1e-9)
        assert phys.root_relief == pytest.approx(measured[1], abs=1e-9)
        crown = 0.5 * (measured[2] + measured[3]) - measured[4]
        assert phys.crown == pytest.approx(crown, abs=1e-9)
        lo, hi = crown_ends(mod, geo, cfg.modification)
        assert (lo, hi) == pytest.approx((measured[2] - measured[4],
                                          measured[3] - measured[4]), abs=1e-9)


def test_table3_physical_amounts_at_the_default_interpretation(geo, cfg):
    """The numbers listed in docs/surfaces-tca.md (cm for b): tip / root relief / crown in
    um, to 0.05 um (they are printed with one decimal there)."""
    expected = {"scheme1": (65.75, 12.27, 47.53), "scheme2": (53.47, 10.00, 102.08),
                "scheme3": (53.08, 9.93, 126.41), "scheme4": (46.05, 8.64, 65.62)}
    for s in cfg.schemes:
        um = to_physical(Modification.from_scheme(s), geo, cfg.modification).as_um()
        got = (um["tip_relief_um"], um["root_relief_um"], um["crown_um"])
        assert got == pytest.approx(expected[s.name], abs=0.05), s.name


def test_first_order_closed_forms_explain_the_amounts(geo, cfg):
    """Interpretation check with closed forms (independent of the surface code):
    tip relief ~ a u_E^2 (u_E = (s_E - s_ref) sin(alpha_t) / cos(alpha_n), mm) within 7 %
    (the generating point moves by the rack's normal tilt 2 a u: +5.6 % for scheme 1), and
    crown ~ b (z/L)^2 L cos(beta_b) cos(alpha_t) / cos(beta) at z = b_1/2 (Eq. 32 projected
    on the helicoid normal at the reference circle) within 1 %."""
    s_sap, s_tip = geo.path_of_contact
    at, an = geo.transverse_pressure_angle, geo.normal_pressure_angle
    s_ref = geo.base_radius[0] * math.tan(at)
    u_tip = (s_tip - s_ref) * math.sin(at) / math.cos(an) * 1e3  # mm
    half = geo.face_width[0] / 2
    for mod in _schemes(cfg):
        phys = to_physical(mod, geo, cfg.modification)
        assert phys.tip_relief == pytest.approx(mod.a * u_tip ** 2 * 1e-3, rel=0.07)
        crown = mod.b * (half / 1e-2) ** 2 * 1e-2 * math.cos(geo.base_helix_angle) * \
            math.cos(at) / math.cos(geo.helix_angle)
        assert phys.crown == pytest.approx(crown, rel=0.01)


def test_unit_of_b_scales_the_crown(geo, cfg):
    """Reading the same b in mm gives ~10x the cm crown, in m ~1/100 of it (1 %: Eq. 31
    is not exactly homogeneous in the unit)."""
    mod = Modification(0.0, 1.84e-3)
    crowns = {u: to_physical(mod, geo, replace(cfg.modification, axial_length_unit=u)).crown
              for u in ("mm", "cm", "m")}
    assert crowns["mm"] == pytest.approx(10 * crowns["cm"], rel=0.01)
    assert crowns["m"] == pytest.approx(crowns["cm"] / 100, rel=0.01)
    assert 4.5e-4 < crowns["mm"] < 5.5e-4     # ~0.5 mm: the reading DESIGN.md calls unphysical


def test_round_trip_coefficients_to_amounts_and_back(geo, cfg):
    """from_physical(to_physical(m)) == m for the Table 3 schemes and a = b = 0."""
    for mod in _schemes(cfg) + [Modification(0.0, 0.0), Modification(4e-3, 0.0),
                                Modification(0.0, 1e-3)]:
        phys = to_physical(mod, geo, cfg.modification)
        back = from_physical(phys.tip_relief, phys.crown, geo, cfg.modification)
        assert back.a == pytest.approx(mod.a, rel=1e-9, abs=1e-15)
        assert back.b == pytest.approx(mod.b, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("tip_um,crown_um", [(20.0, 8.0), (60.0, 30.0), (0.0, 12.0),
                                             (35.0, 0.0), (1.0, 0.5)])
def test_round_trip_amounts_to_coefficients_and_back(geo, cfg, tip_um, crown_um):
    """to_physical(from_physical(R, C)) == (R, C) to 1e-13 m over the GA's search box."""
    mod = from_physical(tip_um * 1e-6, crown_um * 1e-6, geo, cfg.modification)
    phys = to_physical(mod, geo, cfg.modification)
    assert phys.tip_relief == pytest.approx(tip_um * 1e-6, abs=1e-13)
    assert phys.crown == pytest.approx(crown_um * 1e-6, abs=1e-13)
    assert phys.root_relief >= 0 and (phys.root_relief < phys.tip_relief or tip_um == 0)


@pytest.mark.parametrize("tip_um,crown_um", [(20.0, 8.0), (60.0, 30.0), (3.0, 140.0)])
def test_first_guess_of_the_table_is_close_and_the_answer_unchanged(geo, cfg, monkeypatch,
                                                                    tip_um, crown_um):
    """The table's first guess (physical._first_guess, splines of the exact amounts) is
    within 1e-8 m of the asked amounts (measured <= 4.4e-10 m over 23 designs in the box), and from_physical gives the
    same (a, b) as from the old chord guesses (the guess failing over to them) to 1e-9
    relative: the two secants stop within SOLVE_TOL = 1e-14 m of the same amounts, and
    dT/da, dC/db ~ 6e-3 m·mm, 3e-2 m·cm bound the coefficient difference far below."""
    from gear_twin.core.flank import physical
    unit = cfg.modification.axial_length_unit
    a, b, _, _ = physical._first_guess(tip_um * 1e-6, crown_um * 1e-6, geo, unit)
    t, c = physical._amounts(a, b, geo, unit)
    assert abs(t - tip_um * 1e-6) <= 1e-8 and abs(c - crown_um * 1e-6) <= 1e-8
    fast = from_physical(tip_um * 1e-6, crown_um * 1e-6, geo, cfg.modification)
    monkeypatch.setattr(physical, "_first_guess", lambda *a: (math.nan,) * 4)
    slow = from_physical(tip_um * 1e-6, crown_um * 1e-6, geo, cfg.modification)
    assert fast.a == pytest.approx(slow.a, rel=1e-9) and fast.b == pytest.approx(slow.b, rel=1e-9)


def test_amounts_grow_monotonically(geo, cfg):
    """Tip and root relief grow with a, crown with b (the GA relies on a 1:1 map)."""
    tips = [to_physical(Modification(a, 0.0), geo, cfg.modification).tip_relief
            for a in np.linspace(0, 0.03, 7)]
    crowns = [to_physical(Modification(0.0, b), geo, cfg.modification).crown
              for b in np.linspace(0, 0.02, 7)]
    assert np.all(np.diff(tips) > 0) and np.all(np.diff(crowns) > 0)


@pytest.mark.parametrize("a,b,match", [(-1e-3, 0.0, r"^a = "), (0.2, 0.0, r"^a = "),
                                       (float("nan"), 0.0, r"^a = "),
                                       (0.0, -1.0, r"^b = "), (0.0, float("inf"), r"^b = "),
                                       ("0.1", 0.0, r"^a = ")])
def test_bad_coefficients_are_one_line_errors(a, b, match):
    with pytest.raises(GearTwinError, match=match) as exc:
        Modification(a, b)
    assert "\n" not in str(exc.value)


def test_bad_amounts_are_one_line_errors(geo, cfg):
    for tip, crown, match in ((-1e-6, 0.0, "^tip relief"), (0.0, float("nan"), "^crown"),
                              (1e-3, 0.0, "^tip relief .*reachable"),
                              (0.0, 1.0, "^crown .*reachable")):
        with pytest.raises(GearTwinError, match=match) as exc:
            from_physical(tip, crown, geo, cfg.modification)
        assert "\n" not in str(exc.value)


def test_max_b_is_the_eq31_or_crown_limit(geo, cfg):
    """max_b: 2 mm of Delta_y at the face end (cm: b = 0.0735) or the Eq. 31 real-root
    limit (cm: 0.174, mm: 0.0174), whichever is smaller; every Table 3 b is admissible in
    every reading (mm: 0.00735 > 0.00489)."""
    assert max_b(geo, cfg.modification) == pytest.approx(2e-3 / 1e-2 / 1.65 ** 2, rel=1e-9)
    b_mm = max_b(geo, replace(cfg.modification, axial_length_unit="mm"))
    assert b_mm == pytest.approx(2e-3 / 1e-3 / 16.5 ** 2, rel=1e-9)
    assert b_mm > max(s.b for s in cfg.schemes)
    b_m = max_b(geo, replace(cfg.modification, axial_length_unit="m"))
    assert b_m == pytest.approx(2e-3 / 0.0165 ** 2, rel=1e-9)


def test_physical_modification_as_um():
    p = PhysicalModification(tip_relief=2e-5, crown=1e-5, root_relief=4e-6, lead_slope=-3e-6)
    assert p.as_um() == pytest.approx({"tip_relief_um": 20, "root_relief_um": 4,
                                       "crown_um": 10, "lead_slope_um": -3})
