"""Rack-generated flanks (Eqs. 24-33) against the involute helicoid and against each other.

Tolerances: the brief's 0.01 um for "generated a = b = 0 flank = involute helicoid"; the
generation is closed-form (the meshing equation is linear in phi_2), so the observed
distances are round-off (< 1e-12 m) and the asserted 1e-8 m leaves room only for a real
error (a wrong sign or phase gives micrometres to millimetres). Fast-model-vs-full
comparisons use 1e-11 m: both are exact, the difference is the iteration tolerances
(1e-14..1e-15 m) and the cubic spline of a 241-node section (< 1e-13 m observed).
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gear_twin.core.flank import deviation as D
from gear_twin.core.flank import rack as R
from gear_twin.core.flank import surfaces as S
from gear_twin.core.flank.modification import Modification


def _flank_grid(geo, member, frame, n_u=15, n_d=11):
    """(u, d1) covering the active flank of ``member`` over its whole face width."""
    k = math.sin(frame.alpha_t) / math.cos(frame.alpha_n)
    s_a, s_e = geo.path_of_contact
    if member == 0:
        rolls = (s_a, s_e)
    else:  # gear: active from its SAP (pinion tip) to its tip (pinion SAP)
        L = geo.line_of_action_length
        rolls = (L - s_e, L - s_a)
    u = np.linspace((rolls[0] - frame.roll_ref) * k, (rolls[1] - frame.roll_ref) * k, n_u)
    half = frame.half_face / math.cos(frame.beta) + 2e-3
    d1 = np.linspace(-half, half, n_d)
    return np.meshgrid(u, d1)


@pytest.mark.parametrize("member", [0, 1])
@pytest.mark.parametrize("flank", ["drive", "coast"])
def test_unmodified_generated_flank_is_the_involute_helicoid(geo, member, flank):
    """a = b = 0: every generated point (Eqs. 24-26, full (u, d1) parametrisation) lies on
    the analytic involute helicoid (distance by Newton projection) within 0.01 um, over
    the active profile and the whole face width; pinion and gear, both flanks."""
    frame = R.flank_frame(geo, member, flank)
    U, D1 = _flank_grid(geo, member, frame)
    pts = S.generate_flank(geo, U, D1, None, "cm", member, flank).reshape(-1, 3)
    r = np.hypot(pts[:, 0], pts[:, 1])
    # coverage: active radii and the face
    s_a, s_e = geo.path_of_contact
    rb = geo.base_radius[member]
    if member == 0:
        need = (math.hypot(rb, s_a), geo.tip_radius[0])
    else:
        need = (math.hypot(rb, geo.line_of_action_length - s_e), geo.tip_radius[1])
    assert r.min() <= need[0] * (1 + 1e-9) and r.max() >= need[1] * (1 - 1e-9)
    assert pts[:, 2].min() < -frame.half_face and pts[:, 2].max() > frame.half_face
    dist = S.point_to_helicoid_distance(geo, pts, member, flank)
    assert np.max(np.abs(dist)) < 1e-8


def test_helicoid_phase_error_would_be_detected(geo):
    """The distance check above can fail: the same generated points against a helicoid
    whose tooth is turned by 1e-5 rad (0.2 um of normal distance) are rejected."""
    frame = R.flank_frame(geo, 0, "drive")
    U, D1 = _flank_grid(geo, 0, frame, 5, 5)
    pts = S.generate_flank(geo, U, D1).reshape(-1, 3)
    c, s = math.cos(1e-5), math.sin(1e-5)
    turned = pts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    dist = S.point_to_helicoid_distance(geo, turned)
    expected = frame.r_base * math.cos(frame.beta_b) * 1e-5
    assert np.allclose(np.abs(dist), expected, rtol=1e-3)
    assert np.min(np.abs(dist)) > 1e-8


def test_meshing_equation_is_satisfied_and_matches_a_root_finder(geo):
    """Eq. 26: the closed-form phi_2 zeroes n . v (checked with a numerical root of the
    residual, brentq, independent of the closed form), for a modified rack."""
    frame = R.flank_frame(geo, 0, "drive")
    u = np.linspace(-1.2e-3, 2.6e-3, 7)
    d1 = np.linspace(-0.01, 0.01, 7)
    pc, nc = R.rack_surface(frame, u, d1, 0.0105)
    phi = R.meshing_angle(frame, pc, nc)
    res = R.meshing_residual(frame, pc, nc, phi)
    assert np.max(np.abs(res)) < 1e-15
    for i in range(u.size):
        root = brentq(lambda p: float(R.meshing_residual(frame, pc[i], nc[i], np.array(p))),
                      -1.5, 1.5, xtol=1e-15)
        assert root == pytest.approx(phi[i], abs=1e-12)


def test_profile_section_equals_brute_force_envelope(geo):
    """The generated transverse section for a = 0.0105 (Eqs. 24-26 via the meshing
    equation) equals the envelope found by brute force: sweep the rack through 1500
    rolling positions and take, at each radius, the largest polar angle the rack tooth
    reaches (the pinion flank is the boundary of the swept space). Agreement in normal
    distance within 0.005 um (the brute force's discretisation, refined parabolically)."""
    a = 0.0105
    frame = R.flank_frame(geo, 0, "drive")
    r_sec, eps = D.transverse_section(geo, a)
    s_a, s_e = geo.path_of_contact
    radii = np.hypot(frame.r_base, np.linspace(s_a, s_e, 9))
    u = np.linspace(-1.6e-3, 3.2e-3, 1500)
    d1 = R.frame_d1_for_zero(frame, u, a)
    pc, _ = R.rack_surface(frame, u, d1, a)
    phis = np.linspace(-0.25, 0.45, 1500)
    theta = np.full((phis.size, radii.size), -np.inf)
    for i, phi in enumerate(phis):
        pe = pc + np.array([-frame.r_ref, frame.r_ref * phi, 0.0])
        c, s = math.cos(phi), math.sin(phi)
        x, y = c * pe[:, 0] - s * pe[:, 1], s * pe[:, 0] + c * pe[:, 1]
        r = np.hypot(x, y)
        ang = np.unwrap(np.arctan2(y, x))
        if np.all(np.diff(r) > 0):
            theta[i] = np.interp(radii, r, ang, left=-np.inf, right=-np.inf)
    best = np.argmax(theta, axis=0)
    assert np.all((best > 0) & (best < phis.size - 1))
    cols = np.arange(radii.size)
    t0, t1, t2 = theta[best - 1, cols], theta[best, cols], theta[best + 1, cols]
    peak = t1 + 0.125 * (t0 - t2) ** 2 / (2 * t1 - t0 - t2)
    alpha = np.arccos(frame.r_base / radii)
    inv = frame.theta_ref + np.tan(alpha) - alpha - (math.tan(frame.alpha_t) -
                                                        frame.alpha_t)
    eps_brute = np.remainder(peak - inv + math.pi, 2 * math.pi) - math.pi
    Rb = frame.r_base * math.cos(frame.beta_b)
    eps_model = np.interp(radii, r_sec, eps)
    assert np.max(np.abs(Rb * (eps_brute - eps_model))) < 5e-9
    assert np.max(Rb * eps_model) > 5e-5  # ~66 um at the tip: the check is not vacuous


@pytest.mark.parametrize("unit", ["cm", "mm", "m"])
@pytest.mark.parametrize("flank", ["drive", "coast"])
def test_fast_deviation_model_equals_full_generation(geo, cfg, unit, flank):
    """The fast model (transverse section + screw property + exact parallel-surface
    relation) equals the deviation measured on the fully generated surface r(u, d1)
    (Eqs. 24-33, Newton intersection with the helicoid normal), over the active flank
    and the pinion face, for a Table 3 scheme and each unit of b (1e-11 m)."""
    from dataclasses import replace
    mcfg = replace(cfg.modification, axial_length_unit=unit)
    b = {"cm": 2.54e-3, "mm": 2.54e-4, "m": 0.254}[unit]  # ~66 um crown in every unit
    mod = Modification(7.45e-3, b)
    s_a, s_e = geo.path_of_contact
    R, F = np.meshgrid(np.linspace(s_a, s_e, 6), np.linspace(-16.5e-3, 16.5e-3, 5))
    fast = D.deviation_map(geo, mod, mcfg, R, F, flank)
    full = S.deviation_full(geo, mod, mcfg, R, F, flank)
    assert np.max(np.abs(fast - full)) < 1e-11
    assert fast.max() > 4e-5 and fast.min() >= 0.0


def test_profile_generated_surface_is_a_screw_surface(geo, cfg):
    """Profile modification only: the deviation is the same at every face position (the
    rack generates a screw surface with the helicoid's lead), measured on the full
    generation at five face positions; 1e-11 m."""
    mod = Modification(0.0105, 0.0)
    rolls = np.linspace(*geo.path_of_contact, 5)
    base = S.deviation_full(geo, mod, cfg.modification, rolls, 0.0)
    for z in (-16e-3, -8e-3, 8e-3, 16e-3):
        assert np.allclose(S.deviation_full(geo, mod, cfg.modification, rolls, z), base,
                           atol=1e-11, rtol=0)


def test_profile_deviation_is_the_rack_parabola(geo, cfg):
    """The pinion point generated by rack point u deviates from the involute by a u^2
    (the printed parabola, mm) in the limit of small a; for finite a the rack normal turns
    by 2 a u and the generating point moves, a first-order correction: the relative
    departure from a u^2 scales with a (0.7 % at a = 0.001, ~6 % at a = 0.01 at the tip).
    Checked: within 1 % at a = 1e-3, and the departure at a = 1e-2 is ~10x that at 1e-3
    (8.5-12.3x observed over the profile: linear in a plus a smaller quadratic term;
    asserted 10x within 30 %)."""
    frame = R.flank_frame(geo, 0, "drive")
    u = np.array([-1.0, -0.5, 0.5, 1.0, 1.5, 2.0, 2.4]) * 1e-3
    ratios = []
    for a in (1e-3, 1e-2):
        d1 = R.frame_d1_for_zero(frame, u, a)
        pts = S.generate_flank(geo, u, d1, Modification(a, 0.0))
        s = np.sqrt(np.hypot(pts[:, 0], pts[:, 1]) ** 2 - frame.r_base ** 2)
        dev = D.deviation_map(geo, Modification(a, 0.0), cfg.modification, s, 0.0)
        ratios.append(dev / (a * 1e3 * u * u))
    assert np.max(np.abs(ratios[0] - 1)) < 0.01
    assert np.allclose((ratios[1] - 1) / (ratios[0] - 1), 10.0, rtol=0.3)


def test_crown_is_eq32_projected_on_the_normal(geo, cfg):
    """Crown only, reference circle: the normal deviation is Delta_y (Eq. 32) times
    cos(beta_b) r_b / r (the circumferential-to-normal projection of an involute helicoid)
    to 1 %: the exact value differs because the normal through the flank point meets the
    crowned flank t sin(beta_b) ~ 40 um further along the face (+-0.5 % at the ends);
    zero at mid-face."""
    mod = Modification(0.0, 3e-3)
    frame = R.flank_frame(geo, 0, "drive")
    z = np.linspace(-16.5e-3, 16.5e-3, 7)
    dev = D.deviation_map(geo, mod, cfg.modification, frame.roll_ref, z)
    dy = S.crown_offset(S.face_to_zd(frame, z), frame.r_ref, frame, mod.b, "cm")
    expected = dy * math.cos(frame.beta_b) * frame.r_base / frame.r_ref
    assert dev[3] == 0.0
    assert np.allclose(dev, expected, rtol=1e-2, atol=1e-12)
    # Eq. 31 makes the crown slightly asymmetric (~0.3-1 %), but not more than 2 %
    assert abs(dev[0] - dev[-1]) < 0.02 * dev[0]


def test_crown_direction_literal_eq33_skews_the_crown(geo, cfg):
    """Eq. 33 applied literally along y_d (documented alternative) gives a crown whose
    two face ends differ by more than 10 % (the y_d axis turns by ~25 deg against the
    tooth across the face); the default circumferential reading keeps them within 2 %."""
    mod = Modification(0.0, 3e-3)
    frame = R.flank_frame(geo, 0, "drive")
    ends = np.array([-16.5e-3, 16.5e-3])
    lit = S.deviation_full(geo, mod, cfg.modification, frame.roll_ref, ends,
                           crown_direction="y_d")
    circ = S.deviation_full(geo, mod, cfg.modification, frame.roll_ref, ends)
    assert abs(lit[0] - lit[1]) > 0.10 * lit.mean()
    assert abs(circ[0] - circ[1]) < 0.02 * circ.mean()


def test_coast_flank_equals_drive_flank_in_plane_of_action_coordinates(geo, cfg):
    """By the tooth's symmetry the coast flank (mirrored rack) has the same deviation at
    the same (roll, face) of its own plane of action (full generation of both, 1e-11 m)."""
    mod = Modification(8.6e-3, 3.95e-3)
    R, F = np.meshgrid(np.linspace(*geo.path_of_contact, 4), np.linspace(-0.016, 0.016, 4))
    drive = S.deviation_full(geo, mod, cfg.modification, R, F, "drive")
    coast = S.deviation_full(geo, mod, cfg.modification, R, F, "coast")
    assert np.allclose(drive, coast, atol=1e-11, rtol=0)


def test_unmodified_deviation_map_is_zero(geo, cfg):
    """a = b = 0 through the fast model (computed from the generated section): < 0.01 um."""
    R, F = np.meshgrid(np.linspace(*geo.path_of_contact, 30), np.linspace(-0.0165, 0.0165, 9))
    assert np.max(np.abs(D.deviation_map(geo, Modification(0, 0), cfg.modification, R, F))) \
        < 1e-8


def test_too_large_a_is_an_undercut_error(geo):
    """Above a_limit the parabolic rack undercuts the active profile (the envelope folds
    back above the SAP): a one-line GearTwinError naming a; just below it builds."""
    from gear_twin.errors import GearTwinError
    lim = D.a_limit(geo)
    assert 0.02 < lim < 0.05
    D.DeviationModel.build(geo, Modification(0.99 * lim, 0.0))
    with pytest.raises(GearTwinError, match=r"^a = .*undercuts") as exc:
        D.DeviationModel.build(geo, Modification(min(1.05 * lim, 0.1), 0.0))
    assert "\n" not in str(exc.value)


def test_building_a_model_for_a_new_modification_is_fast(geo, cfg):
    """The GA builds one model per candidate: median build + gaps on the 48 x 24 grid
    < 25 ms (measured ~1.6 ms on the 2-core dev machine; 15x margin for a loaded CI)."""
    import time

    from gear_twin.core.contact.contact_grid import ContactGrid
    from gear_twin.core.flank.tca import GapField
    grid = ContactGrid.build(geo, 48, 24)
    times = []
    for i in range(12):
        t0 = time.perf_counter()
        model = D.DeviationModel.build(geo, Modification(5e-3 + 1e-4 * i, 2e-3 + 1e-5 * i))
        GapField(model).padded(grid)
        times.append(time.perf_counter() - t0)
    assert float(np.median(times)) < 0.025


def test_bad_arguments_are_errors_naming_the_quantity(geo):
    """member, crown_direction and a modified gear are GearTwinErrors naming the value."""
    from gear_twin.errors import GearTwinError
    for call, start in (
            (lambda: R.flank_frame(geo, "wheel"), "member = 'wheel': must be"),
            (lambda: R.flank_frame(geo, 2), "member = 2: must be"),
            (lambda: S.generate_flank(geo, 0.0, 0.0, Modification(0.01, 0.002),
                                      crown_direction="x_d"), "crown_direction = 'x_d'"),
            (lambda: S.generate_flank(geo, 0.0, 0.0, Modification(0.01, 0.0), member=1),
             "modification (a, b) = (0.01, 0) of member 1")):
        with pytest.raises(GearTwinError) as err:
            call()
        assert str(err.value).startswith(start), str(err.value)
