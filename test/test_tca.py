"""Unloaded TCA: geometric transmission error, contact points, gap field, CLI.

Why the helical pair behaves differently from a spur pair (tested below): with the
profile parabola alone the gap is zero on the vertex row s = s_ref (reference circle) at
every face position. Contact lines are inclined by beta_b and span b tan(beta_b) =
epsilon_beta p_bt = 2.66 base pitches of roll, so at every instant at least one line
crosses s_ref inside the face and closes with zero approach: TE = 0 exactly (the
continuous minimum), whatever a is. Likewise crowning alone leaves the mid-face row
z = 0 unmodified and epsilon_alpha = 1.31 > 1 guarantees a line through it at every
instant: TE = 0 again, and contact sits at mid-face. On a spur variant (beta = 0) the
line is parallel to the axis at one roll, TE is the profile parabola sampled at the line
nearest to s_ref: a periodic parabola in the mesh phase whose peak-to-peak is
proportional to a.

Tolerances: TE "zero" < 0.01 arcsec (brief; observed < 0.002 arcsec, the parabolic
refinement of the minimum along a line). Spur ptp against the first-order closed form
a (k p_bt / 2)^2 / r_b2 within 5 % (the exact profile departs from a u^2 by 2-3 % there,
see test_surfaces). Gap-field values are those of deviation_map exactly (same model).
"""
import json
import math

import numpy as np
import pytest

from gear_twin.cli import main as cli
from gear_twin.config.loader import load_config
from gear_twin.core.contact.contact_grid import ContactGrid
from gear_twin.core.flank.deviation import deviation_map
from gear_twin.core.flank.modification import Modification
from gear_twin.core.flank.surfaces import deviation_full
from gear_twin.core.flank.tca import gap_field, run_tca
from gear_twin.core.geometry import GearGeometry
from gear_twin.units import ARCSEC_PER_RAD, CM, MM, to_um


@pytest.fixture(scope="module")
def spur():
    c = load_config(overrides={"gear_pair": {"helix_angle_deg": 0.0}})
    return c, GearGeometry.from_config(c)


def test_unmodified_te_is_zero(geo, cfg):
    """a = b = 0 (generated surfaces, not a shortcut): TE ptp and |TE| < 0.01 arcsec."""
    res = run_tca(geo, Modification(0.0, 0.0), cfg.modification)
    assert res.te_ptp_arcsec < 0.01 and np.max(np.abs(res.te_arcsec)) < 0.01
    assert np.all(res.point_in_contact)  # every line touches along its whole length


def test_te_is_the_approach_converted_to_gear_arcsec(geo, cfg):
    """TE = Z_n / (cos(beta_b) r_b2) with Z_n the minimum gap of the pairs in mesh."""
    res = run_tca(geo, Modification.from_scheme(cfg.scheme("scheme4")), cfg.modification)
    expected = res.approach / (math.cos(geo.base_helix_angle) * geo.base_radius[1]) * \
        ARCSEC_PER_RAD
    assert np.allclose(res.te_arcsec, expected, rtol=1e-12)
    for k in range(res.phases.size):
        gaps = res.point_gap[res.point_position == k]
        assert res.approach[k] == pytest.approx(gaps.min(), abs=1e-15)


def test_helical_profile_only_te_vanishes_because_lines_cross_the_vertex_row(geo, cfg):
    """Helical, profile only: TE ptp < 0.01 arcsec for every a, since (module docstring)
    at every position some contact line crosses s_ref inside the face; the in-contact
    points lie on that row. The old fixed cells alone showed a 0.7 arcsec artefact
    (cell spacing 0.76 mm of roll along the line) that the continuous minimum removes;
    the rolling cells sit at the same roll stations at every phase, so the minimum over
    the cells is flat too (measured 0.006 arcsec at 48 x 48)."""
    s_ref = geo.base_radius[0] * math.tan(geo.transverse_pressure_angle)
    for a in (0.004, 0.0105):
        res = run_tca(geo, Modification(a, 0.0), cfg.modification)
        assert res.te_ptp_arcsec < 0.01
        on = res.point_in_contact
        # "in contact" = within CONTACT_TIE (0.1 nm) of the minimum: on the parabola
        # 0.15 a (s - s_ref)^2 that is up to ~13 um of roll from the row at a = 0.004
        assert np.allclose(res.point_roll[on], s_ref, atol=2e-5)
    assert np.ptp(res.te_cells_arcsec) < 0.01
    assert geo.overlap_ratio > 1


def test_spur_profile_only_te_is_a_parabola_growing_with_a(spur):
    """Spur variant: TE(phase) is the periodic parabola a' (phase - phase_0)^2 p_bt^2
    (R^2 > 0.995 against a quadratic in the wrapped phase) and its ptp is proportional
    to a: ratio 2 +- 5 % per doubling, and equal to the first-order closed form
    a (tan(alpha_n) p_bt / 2)^2 / r_b2 within 5 %."""
    c, g = spur
    ptps = []
    for a in (0.0025, 0.005, 0.01):
        res = run_tca(g, Modification(a, 0.0), c.modification, n_positions=64)
        te = res.te_arcsec
        k0 = int(np.argmin(te))
        x = np.remainder(res.phases - res.phases[k0] + 0.5, 1.0) - 0.5
        coef = np.polyfit(x, te, 2)
        fit = np.polyval(coef, x)
        r2 = 1 - np.sum((te - fit) ** 2) / np.sum((te - te.mean()) ** 2)
        assert r2 > 0.995 and coef[0] > 0
        ptps.append(res.te_ptp_arcsec)
    assert ptps[1] / ptps[0] == pytest.approx(2.0, rel=0.05)
    assert ptps[2] / ptps[1] == pytest.approx(2.0, rel=0.05)
    u_half = math.tan(g.normal_pressure_angle) * g.transverse_base_pitch / 2 * 1e3  # mm
    closed = 0.01 * u_half ** 2 * 1e-3 / g.base_radius[1] * ARCSEC_PER_RAD
    assert ptps[2] == pytest.approx(closed, rel=0.05)


def test_crowning_only_localises_contact_at_mid_face(geo, cfg):
    """Crown only: TE ~ 0 (a line crosses mid-face at every instant, eps_alpha > 1), the
    in-contact points are at |face| < 0.05 mm, and every pair's contact point is the
    point of its line nearest to mid-face (within 0.05 mm)."""
    res = run_tca(geo, Modification(0.0, 3e-3), cfg.modification)
    assert res.te_ptp_arcsec < 0.01
    assert np.max(np.abs(res.point_face[res.point_in_contact])) < 5e-5
    half = geo.common_face_width / 2
    tb = math.tan(geo.base_helix_angle)
    s_a, s_e = geo.path_of_contact
    for s, z in zip(res.point_roll, res.point_face):
        c = s + z * tb                               # the line s = c - z tan(beta_b)
        lo, hi = max(-half, (c - s_e) / tb), min(half, (c - s_a) / tb)
        nearest = min(max(0.0, lo), hi)
        assert abs(z - nearest) < 5e-5
    assert geo.transverse_contact_ratio > 1


def test_spur_crowning_only_contact_at_mid_face(spur):
    """Spur variant, crown only: every pair touches at mid-face, TE = 0."""
    c, g = spur
    res = run_tca(g, Modification(0.0, 3e-3), c.modification)
    assert res.te_ptp_arcsec < 0.01
    assert np.max(np.abs(res.point_face)) < 5e-5


def test_table3_schemes_give_localised_contact_and_te(geo, cfg):
    """Profile + crown: contact near the pitch-circle / mid-face corner of the flank
    (the only place both reliefs vanish), and TE ptp against a closed form: near the
    vertex the gap is the quadratic form A d² + B z² (d = s − s_ref roll from the vertex
    row, z along the face) with A = a (sin α_t / cos α_n)² (the rack parabola a u², u =
    d sin α_t / cos α_n) and B = b cos β_b cos α_t / (cos β · 1 cm) (Eq. 32 on the normal,
    b per cm), both as in test_modification's first-order closed forms. A contact line
    d = d0 + z tan β_b has the minimum gap A B d0² / (A tan² β_b + B); the approach is the
    minimum over the lines d0 = d + k p_bt, largest when the vertex lies midway between
    two lines (d0 = p_bt / 2), zero when one crosses it: TE ptp = A B (p_bt/2)² /
    ((A tan² β_b + B) cos β_b r_b2) — 17.0, 26.1, 29.0, 19.0 arcsec for schemes 1-4
    (17-29 arcsec read in docs/surfaces-tca.md). Within 1.5 %: the two first-order forms
    are each within 1 % of the generated flank at the vertex (observed here 0.3-0.4 %)."""
    s_ref = geo.base_radius[0] * math.tan(geo.transverse_pressure_angle)
    at, an = geo.transverse_pressure_angle, geo.normal_pressure_angle
    bb, tb = geo.base_helix_angle, math.tan(geo.base_helix_angle)
    ptp = {}
    for s in cfg.schemes:
        mod = Modification.from_scheme(s)
        res = run_tca(geo, mod, cfg.modification)
        on = res.point_in_contact
        assert np.max(np.abs(res.point_roll[on] - s_ref)) < 2.5e-3
        assert np.max(np.abs(res.point_face[on])) < 6e-3
        ptp[s.name] = res.te_ptp_arcsec
        A = mod.a / MM * (math.sin(at) / math.cos(an)) ** 2          # 1/m
        B = mod.b / CM * math.cos(bb) * math.cos(at) / math.cos(geo.helix_angle)
        z_n = A * B * (geo.transverse_base_pitch / 2) ** 2 / (A * tb ** 2 + B)
        expected = z_n / (math.cos(bb) * geo.base_radius[1]) * ARCSEC_PER_RAD
        assert ptp[s.name] == pytest.approx(expected, rel=0.015), s.name
    assert ptp["scheme1"] < ptp["scheme2"] < ptp["scheme3"]


def test_contact_path_follows_one_tooth_through_the_mesh(geo, cfg):
    """The contact path (ordered by tooth_cycle = pair + phase) of scheme 4 climbs the
    pinion flank: roll increases along the passage on each line's point set."""
    res = run_tca(geo, Modification.from_scheme(cfg.scheme("scheme4")), cfg.modification)
    path = res.contact_path()
    assert np.all(np.diff(path["tooth_cycle"]) >= 0)
    assert np.allclose(path["radius"], np.hypot(geo.base_radius[0], path["roll"]))
    on = res.contact_path(only_in_contact=True)
    assert on["in_contact"].all() and on["roll"].size >= res.phases.size


def test_gap_field_matches_the_deviation_map_on_the_grid(geo, cfg):
    """gap_field(grid): per-position arrays aligned with the grid's cells, equal to
    deviation_map at the cells; padded() aligned with grid.padded(); the cell minimum is
    never below the continuous TCA minimum (cells are points of the lines)."""
    mod = Modification.from_scheme(cfg.scheme("scheme2"))
    grid = ContactGrid.build(geo, 24, 16)
    field = gap_field(geo, mod, cfg.modification)
    per_pos = field(grid)
    assert len(per_pos) == grid.n_positions
    for pos, gaps in zip(grid.positions, per_pos):
        assert gaps.shape == pos.roll.shape
        assert np.array_equal(gaps, deviation_map(geo, mod, cfg.modification, pos.roll,
                                                  pos.face))  # bitwise: per-point solve
    pad = field.padded(grid, fill=-1.0)
    mask = grid.padded()["mask"]
    assert pad.shape == mask.shape and np.all(pad[~mask] == -1.0) and np.all(pad[mask] >= 0)
    res = run_tca(geo, mod, cfg.modification, grid=grid)
    assert np.all(field.grid_minimum(grid) >= res.approach - 1e-15)


def test_coast_flank_tca_equals_drive(geo, cfg):
    """Same modification on the coast flank: the same TE (symmetric tooth)."""
    mod = Modification.from_scheme(cfg.scheme("scheme1"))
    d = run_tca(geo, mod, cfg.modification, 16, 12, "drive")
    c = run_tca(geo, mod, cfg.modification, 16, 12, "coast")
    assert np.allclose(d.te_arcsec, c.te_arcsec, atol=1e-9)


# --------------------------------------------------------------------------- CLI
def test_cli_tca_json_keys(capsys, geo, cfg):
    """The JSON keys; the tip relief of scheme 4 (a = 7.45e-3) is the normal deviation
    measured on the fully generated flank at the end of the path of contact (mid-face) -
    the independent path of test_modification - within 1 nm (the solver's tolerance)."""
    assert cli.main(["tca", "--scheme", "scheme4", "--positions", "16", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("te_ptp_arcsec", "te_arcsec", "contact_path", "a", "b", "tip_relief_um",
                "root_relief_um", "crown_um", "phases"):
        assert key in data
    assert len(data["te_arcsec"]) == 16 and data["a"] == 7.45e-3
    scheme4 = next(s for s in cfg.schemes if s.name == "scheme4")
    tip = deviation_full(geo, Modification.from_scheme(scheme4), cfg.modification,
                         np.array([geo.path_of_contact[1]]), np.array([0.0]))[0]
    assert data["tip_relief_um"] == pytest.approx(to_um(tip), abs=1e-3)
    assert {"roll_mm", "radius_mm", "face_mm", "in_contact"} <= set(data["contact_path"])


def test_cli_tca_physical_amounts_round_trip(capsys):
    assert cli.main(["tca", "--tip-relief-um", "20", "--crown-um", "8", "--positions", "8",
                     "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tip_relief_um"] == pytest.approx(20, abs=1e-6)
    assert data["crown_um"] == pytest.approx(8, abs=1e-6)


def test_cli_tca_table(capsys):
    assert cli.main(["tca", "--a", "0.005", "--b", "0.002", "--positions", "8"]) == 0
    out = capsys.readouterr().out
    assert "geometric TE peak-to-peak" in out and "tip relief" in out


@pytest.mark.parametrize("argv,option", [
    (["--a", "-0.1"], "--a"), (["--a", "0.5"], "--a"), (["--a", "nan"], "--a"),
    (["--b", "-1"], "--b"), (["--b", "5"], "--b"), (["--tip-relief-um", "-3"], "--tip-relief-um"),
    (["--tip-relief-um", "900"], "--tip-relief-um"), (["--crown-um", "1e7"], "--crown-um"),
    (["--scheme", "nope"], "--scheme"), (["--a", "0.01", "--crown-um", "3"], "--a"),
    (["--positions", "2"], "--positions"), (["--a", "abc"], "--a")])
def test_cli_tca_bad_option_is_one_line_exit_2(capsys, argv, option):
    try:
        rc = cli.main(["tca", *argv])
    except SystemExit as exc:  # argparse type errors exit through the parser
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("gear-twin: error:") and option in err
