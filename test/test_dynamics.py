"""Tests of the 12-DOF model, the harmonic-balance solver, the transient reference and the
time stepper (gear_twin.core.dynamics: model, harmonic_balance, transient, stepper). Mostly on synthetic stiffness curves (fast, independent
of the LTCA); one end-to-end test on the LTCA TVMS when gear_twin.core.contact.tvms is present."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_twin.config.loader import load_config
from gear_twin.core.dynamics.harmonic_balance import periodic_state, state_harmonics
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stepper import TimeStepper
from gear_twin.core.dynamics.stiffness import MeshStiffness, synthetic_stiffness
from gear_twin.core.dynamics.transient import integrate_to_periodic
from gear_twin.errors import GearTwinError


@pytest.fixture(scope="module")
def model(cfg):
    return DynamicModel(cfg)


def _load_curve(T: float) -> np.ndarray:
    """Load-dependent synthetic TVMS: rectangular-ish (spur-like, rich in harmonics),
    mean rising and ripple falling with load like an LTCA secant stiffness."""
    s = T / 250.0
    return synthetic_stiffness(48, 4.5e8 * s ** 0.1, 0.06 / s ** 0.3, "rectangular",
                               contact_ratio=1.31)


# --------------------------------------------------------------------------- matrices
def test_matrices_symmetric_and_reduction_exact(model):
    """M, K, C symmetric; the rigid rotation is the null space of K and C and g ⟂ it; the
    11-DOF reduction T has TᵀMT = diag(…, m_e) (Eq. 20) and Tᵀg has cos β on q (Eq. 19).
    Tolerance 1e-12 relative: pure linear algebra, round-off only."""
    km = 4.5e8
    mats = model.matrices(km)
    for name in ("M", "K", "C"):
        A = mats[name]
        assert np.allclose(A, A.T, rtol=0, atol=1e-12 * np.abs(A).max()), name
    Kmesh = model.mesh_stiffness_matrix(km)
    assert np.array_equal(Kmesh, Kmesh.T)
    phi = model.rigid_mode()
    assert abs(mats["g"] @ phi) < 1e-12
    assert np.abs(mats["K"] @ phi).max() < 1e-6 and np.abs(mats["C"] @ phi).max() < 1e-9
    assert np.linalg.matrix_rank(mats["K"]) == 11
    red = model.reduced_matrices(km)
    T = red["T"]
    Mr = T.T @ mats["M"] @ T
    assert np.allclose(Mr, red["M"], rtol=1e-12, atol=1e-15)
    I1, I2 = model.Ip
    R1, R2 = model.Rb
    assert red["M"][10, 10] == pytest.approx(I1 * I2 / (I1 * R2 ** 2 + I2 * R1 ** 2), rel=1e-12)
    assert red["g"][10] == pytest.approx(math.cos(model.beta), rel=1e-12)
    assert np.allclose(T.T @ mats["K"] @ T, red["K"], rtol=1e-12, atol=1e-3)
    # mass-orthogonality of the reduced basis to the rigid mode
    assert np.abs(T.T @ mats["M"] @ phi).max() < 1e-15
    # the input torque acts on q as T1/R1 (Eq. 19)
    assert red["f_per_Nm"][10] == pytest.approx(1.0 / R1, rel=1e-12)
    assert np.linalg.eigvalsh(red["K"]).min() > 0
    # Eq. 17 (consistent form) and the support dampers c = 2 ζ sqrt(k m)
    m_e = I1 * I2 / (I1 * R2 ** 2 + I2 * R1 ** 2)
    assert model.mesh_damping(km) == pytest.approx(2 * 0.1 * math.sqrt(km * m_e), rel=1e-12)
    assert mats["C_s"][0, 0] == pytest.approx(
        2 * 0.02 * math.sqrt(8.08e8 * model.m[0]), rel=1e-12)
    assert mats["C_s"][9, 9] == pytest.approx(
        2 * 0.02 * math.sqrt(0.995e6 * model.Id[1]), rel=1e-12)


def test_helix_projection_setting(cfg):
    """'base' projects with β_b, 'reference' with β: g and the static force differ by the
    cosines (exact); the mean force always balances the torque through cos β."""
    base = DynamicModel(cfg)
    ref = DynamicModel(load_config(overrides={"dynamics": {"helix_projection": "reference"}}))
    # sin β_b = sin β cos α_n (the base helix of an involute helicoid), β = 32°, α_n = 18.5°
    beta_b = math.asin(math.sin(math.radians(32.0)) * math.cos(math.radians(18.5)))
    assert base.beta == pytest.approx(beta_b, rel=1e-12)
    assert ref.beta == pytest.approx(math.radians(32.0), abs=1e-12)
    assert ref.static_force(100.0) / base.static_force(100.0) == \
        pytest.approx(math.cos(base.beta) / math.cos(ref.beta), rel=1e-12)
    k = synthetic_stiffness(48, 4.5e8, 0.05, "smooth")
    a = base.rms_accel(k, 250.0, 5000.0)
    b = ref.rms_accel(k, 250.0, 5000.0)
    assert a != pytest.approx(b, rel=1e-3)   # the setting matters (shown in the docs)


def _g_by_hand(m):
    """(n, r1, r2, g) of the kinematic derivation in the test below (β_b from β, α_n)."""
    beta = math.asin(math.sin(math.radians(32.0)) * math.cos(math.radians(18.5)))
    R1, R2 = m.Rb
    cb, sb, cp, sp = math.cos(beta), math.sin(beta), math.cos(m.phi), math.sin(m.phi)
    n = np.array([cb * sp, cb * cp, sb])
    r1 = R1 * np.array([cp, -sp, 0.0])
    r2 = -R2 * np.array([cp, -sp, 0.0])
    c1, c2 = np.cross(r1, n), np.cross(r2, n)
    return n, r1, r2, np.concatenate([n, c1, -n, [-c2[0], -c2[1], c2[2]]])


def test_projection_vector_by_hand_for_a_helical_pair(cfg):
    """g derived here from rigid-body kinematics, not copied from the model: the unit
    normal n = (cβ sφ, cβ cφ, sβ) (β = β_b by sin β_b = sin β cos α_n, φ = α_wt); the
    contact at the pinion's tangency point r1 = R1 (cφ, −sφ, 0) from O1 (its positive
    rotation e_z × r1 = R1 (sφ, cφ, 0) runs along the line of action) and at the gear's
    r2 = −R2 (cφ, −sφ, 0) from O2. A small rotation θ moves a point by θ × r, whose normal
    component is θ · (r × n); the approach is pinion minus gear, with the gear's torsion
    counted in its own sense (θz2 → −θz2):

        g = [n, r1 × n, −n, −(r2 × n)_x, −(r2 × n)_y, +(r2 × n)_z]

    i.e. swing entries −R_i sβ sφ, −R_i sβ cφ for BOTH gears (cross products evaluated by
    numpy here). A second path: the normal displacement of the contact points under
    finite rotations (scipy Rotation, 1e-7 rad) divided by the angle. Tolerances 1e-12
    (round-off) and 1e-6 of R (the second-order term of a 1e-7 rad rotation)."""
    from scipy.spatial.transform import Rotation

    m = DynamicModel(cfg)
    R1, R2 = m.Rb
    n, r1, r2, expected = _g_by_hand(m)
    sb = n[2]
    g = m.projection_vector()
    np.testing.assert_allclose(g, expected, rtol=1e-12, atol=1e-15 * R2)
    assert sb > 0.4 and abs(g[9]) > 0.1 * R2 and abs(g[10]) > 0.1 * R2  # β ≠ 0 matters
    assert np.sign(g[3]) == np.sign(g[9]) and np.sign(g[4]) == np.sign(g[10])
    eps = 1e-7
    for i, axis in ((3, 0), (4, 1), (5, 2)):
        rot = np.zeros(3)
        rot[axis] = eps
        d1 = Rotation.from_rotvec(rot).apply(r1) - r1
        assert g[i] == pytest.approx(n @ d1 / eps, abs=1e-6 * R1)
        rot2 = rot * (-1.0 if axis == 2 else 1.0)       # gear torsion in its own sense
        d2 = Rotation.from_rotvec(rot2).apply(r2) - r2
        assert g[i + 6] == pytest.approx(-(n @ d2) / eps, abs=1e-6 * R2)


# --------------------------------------------------------------------------- closed forms
def test_constant_stiffness_closed_form_frequency_response(model):
    """(1) The Sherman-Morrison receptance H/(1 + (k + iωc)H) equals gᵀ(K − ω²M + iωC)⁻¹g
    solved from the exposed 12-DOF matrices (1e-9 relative: round-off). (2) A constant
    stiffness with a tiny harmonic ripple ε: the first harmonic of the HB response equals
    the closed-form response to the force −(ε k0/2) Ȳ, Y_1 = −H_cl(ω_m) ε k0 Ȳ/2, within
    2e-3 relative (the neglected terms are O(ε) = 1e-4 relative, x margin). (3) The
    constant-stiffness response is static: no acceleration at all."""
    k0 = 4.5e8
    mats = model.matrices(k0)
    g = mats["g"]
    for w in (2 * np.pi * 300.0, 2 * np.pi * 1833.0, 2 * np.pi * 5600.0, 2 * np.pi * 2e4):
        Z = mats["K"] - w ** 2 * mats["M"] + 1j * w * mats["C"]
        full = g @ np.linalg.solve(Z, g)
        assert model.closed_loop_receptance(w, k0) == pytest.approx(full, rel=1e-9)
    ss0 = model.steady_state(np.full(48, k0), 250.0, 5000.0)
    assert ss0.rms_accel_m_s2 < 1e-9
    assert ss0.mean_disp_m == pytest.approx(model.static_force(250.0) / k0, rel=1e-12)
    eps = 1e-4
    for speed in (2000.0, 5000.0):
        ss = model.steady_state(k0 * (1 + eps * np.cos(2 * np.pi * np.arange(48) / 48)),
                                250.0, speed)
        wm = 2 * np.pi * ss.mesh_frequency_Hz
        Ybar = model.static_force(250.0) / k0
        expected = -model.closed_loop_receptance(wm, k0) * (eps * k0 / 2) * Ybar
        assert ss.harmonics_Y[1] == pytest.approx(expected, rel=2e-3)


def test_single_dof_natural_frequency(cfg):
    """With very stiff supports the only flexible mode is the torsional mesh mode:
    f = sqrt(k cos²β / m_e) / 2π (Eqs. 19-20). 1e-3 relative: the support compliance
    left (1e13 N/m vs 4.5e8) shifts it by ~1e-5."""
    stiff = load_config(overrides={"supports": {"radial_N_per_m": [1e13, 1e13],
                                                "axial_N_per_m": [1e13, 1e13],
                                                "tilt_Nm_per_rad": [1e11, 1e11]}})
    m = DynamicModel(stiff)
    k = 4.5e8
    f = m.natural_frequencies(k).min()
    assert f == pytest.approx(math.sqrt(k * math.cos(m.beta) ** 2 / m.m_e) / (2 * math.pi),
                              rel=1e-3)


def test_energy_balance_undamped_symmetric_mesh(cfg):
    """Undamped 12-DOF model integrated from the exposed matrices (independent code):
    E = ½ẋᵀMẋ + ½xᵀK_s x + ½k(t)y² − fᵀx changes only by the parametric work
    ∫ ½ k̇ y² dt. Holds to 1e-7 of the energy scale (integration tolerance 1e-11). A
    mesh force applied along a different vector than the displacement (the printed Eq. 13
    vs Eqs. 4-5/10-11 swing signs) breaks it by orders of magnitude — so the test can fail.
    g for force and displacement is the hand-derived one (_g_by_hand), not the model's;
    the stiffness K_s, mass and load are the model's (their entries are checked above)."""
    und = load_config(overrides={"supports": {"damping_ratio": 0.0},
                                 "dynamics": {"mesh_damping_ratio": 0.0}})
    m = DynamicModel(und)
    ks = MeshStiffness.from_samples(synthetic_stiffness(48, 4.5e8, 0.1, "smooth"))
    M, Ks, g = m.mass_matrix(), m.support_stiffness_matrix(), _g_by_hand(m)[3]
    f = m.load_vector(250.0)
    wm = m.z1 * 5000.0 * 2 * np.pi / 60
    Minv = 1.0 / np.diag(M)

    def kt(t):
        return float(ks.at_phase(wm * t / (2 * np.pi)))

    def dkt(t):
        return float(ks.derivative_at_phase(wm * t / (2 * np.pi))) * wm

    def run(g_force):
        def rhs(t, s):
            x, v = s[:12], s[12:24]
            y = g @ x
            a = Minv * (f - Ks @ x - g_force * kt(t) * y)
            return np.concatenate([v, a, [0.5 * dkt(t) * y * y]])

        x0 = np.linalg.lstsq(Ks + ks.mean * np.outer(g, g), f, rcond=None)[0]
        s0 = np.concatenate([x0, np.zeros(12), [0.0]])
        Tm = 2 * np.pi / wm
        sol = solve_ivp(rhs, (0, 3 * Tm), s0, method="DOP853", rtol=1e-11, atol=1e-16)
        s1 = sol.y[:, -1]

        def energy(s, t):
            x, v = s[:12], s[12:24]
            y = g @ x
            return 0.5 * v @ M @ v + 0.5 * x @ Ks @ x + 0.5 * kt(t) * y * y - f @ x

        scale = 0.5 * ks.mean * (g @ x0) ** 2
        return (energy(s1, sol.t[-1]) - energy(s0, 0.0) - s1[24]) / scale

    assert abs(run(g)) < 1e-7
    g_bad = g.copy()
    g_bad[[9, 10]] *= -1.0        # gear swing moments with the printed Eq. 13 signs
    assert abs(run(g_bad)) > 1e-4


# --------------------------------------------------------------------------- HB vs transient
@pytest.mark.parametrize("speed", [2000.0, 5000.0])
def test_hb_matches_transient_reference(model, speed):
    """HB RMS acceleration = solve_ivp transient run to the periodic state, within 0.5 %
    (the requirement; observed ~1e-6), at three loads, on the same M = 4N points; the
    dynamic factor agrees too (1e-3).

    The transient of 250 N·m at 2000 rpm starts from the static state (50 mesh periods to
    converge); the others start from the HB state at phase 0 (``periodic_state``) and run
    until two successive periods agree to 1e-6 like the first. The ODE alone decides
    where they end: a wrong HB state is not periodic, so the run goes on to the true
    orbit and the RMS comparison fails (10 periods when it is right, instead of 50 - 110:
    28 s -> 3 s for the six runs on the shared machine)."""
    for T in (100.0, 250.0, 400.0):
        k = _load_curve(T)
        ss = model.steady_state(k, T, speed)
        start = None if (T, speed) == (250.0, 2000.0) else periodic_state(model, ss, 0.0)
        tr = integrate_to_periodic(model, k, T, speed, rtol=1e-8, tol=1e-6, initial=start)
        assert tr["converged"] and tr["periods"] >= 10
        assert tr["rms_accel_m_s2"] == pytest.approx(ss.rms_discrete(), rel=5e-3)
        assert ss.rms_discrete() == pytest.approx(ss.rms_accel_m_s2, rel=1e-9)  # Parseval
        assert tr["dynamic_factor"] == pytest.approx(ss.dynamic_factor, rel=1e-3)


def test_hb_converged_in_harmonics(model):
    """N = 48 (the default) vs N = 192: RMS within 1e-3 relative — the truncation of the
    harmonic balance is not what limits the accuracy."""
    k = _load_curve(250.0)
    for speed in (1000.0, 5000.0):
        a = model.rms_accel(k, 250.0, speed, receptance=model.receptance(speed, 48))
        b = model.rms_accel(k, 250.0, speed, receptance=model.receptance(speed, 192))
        assert a == pytest.approx(b, rel=1e-3)


def test_mean_displacement_equals_static_deflection(model):
    """The mean mesh force is exactly F̄ = T/(R1 cos β) (1e-9); with a constant stiffness
    the mean LOA displacement equals the static deflection gᵀx of K x = f from the
    12-DOF matrices (1e-9); with a TVMS the mean displacement equals the mean static
    deflection F̄/k(θ) up to the second-order ripple term (< 2 ripple² = 0.5 %)."""
    T = 250.0
    k0 = 4.5e8
    ss = model.steady_state(np.full(48, k0), T, 5000.0)
    x = np.linalg.lstsq(model.stiffness_matrix(k0), model.load_vector(T), rcond=None)[0]
    assert ss.mean_disp_m == pytest.approx(model.projection_vector() @ x, rel=1e-9)
    ripple = 0.05
    k = synthetic_stiffness(48, k0, ripple, "smooth")
    for speed in (500.0, 5000.0):
        ss = model.steady_state(k, T, speed)
        assert ss.mean_force_N == pytest.approx(ss.static_force_N, rel=1e-9)
        assert np.mean(ss.mesh_force_N) == pytest.approx(ss.static_force_N, rel=1e-9)
        assert ss.mean_disp_m == pytest.approx(np.mean(ss.static_deflection_m),
                                               rel=2 * ripple ** 2)


def test_low_speed_tends_to_lte(model):
    """At 1 rpm the dynamic LOA displacement equals the quasi-static one F̄/k(θ) = Z (the
    LTE of the secant TVMS, Eq. 21) pointwise within 1e-4 of its peak-to-peak; at
    5000 rpm it clearly does not (> 5 %), so the test discriminates."""
    k = synthetic_stiffness(48, 4.5e8, 0.05, "smooth")
    slow = model.steady_state(k, 250.0, 1.0)
    err = np.abs(slow.loa_disp_m - slow.static_deflection_m).max()
    assert err < 1e-4 * np.ptp(slow.static_deflection_m)
    fast = model.steady_state(k, 250.0, 5000.0)
    err = np.abs(fast.loa_disp_m - fast.static_deflection_m).max()
    assert err > 0.05 * np.ptp(fast.static_deflection_m)


# --------------------------------------------------------------------------- time stepper
@pytest.mark.parametrize("speed", [14.0, 5000.0])
def test_timestepper_converges_to_hb(model, speed):
    """Started from static equilibrium, the stepper's last mesh period matches the HB
    periodic state: RMS acceleration within 0.5 % (requirement; observed < 1e-6) on the
    same S = 128 points (> 2N, so also the Parseval value), displacement within 1e-4 of
    its peak-to-peak."""
    T, S = 300.0, 128
    k = _load_curve(T)
    st = TimeStepper(model, k, T, speed, steps_per_mesh=S, initial="static")
    out = st.advance(S * 150)
    ss = model.steady_state(k, T, speed, points=S)
    acc = out["loa_accel_m_s2"][-S:]
    assert math.sqrt(np.mean(acc ** 2)) == pytest.approx(ss.rms_accel_m_s2, rel=5e-3)
    y = out["loa_disp_m"][-S:]
    # outputs are at the END of each step: phases 1/S … 1
    assert np.abs(y - np.roll(ss.loa_disp_m, -1)).max() < 1e-4 * np.ptp(ss.loa_disp_m)
    assert out["mesh_phase"][-1] == 0.0


def test_timestepper_transient_matches_solve_ivp(model):
    """From the same static state, the first 5 mesh periods (transient, not yet periodic)
    of the stepper equal solve_ivp: y within 1e-5 and ÿ within 1e-4 of their ranges —
    the transition matrices are an exact discretisation, not just the periodic state."""
    T, S = 250.0, 64
    k = _load_curve(T)
    st = TimeStepper(model, k, T, 5000.0, steps_per_mesh=S, initial="static")
    out = st.advance(5 * S)
    tr = integrate_to_periodic(model, k, T, 5000.0, points=S, max_periods=5, chunk=5,
                               tol=0.0, rtol=1e-10)
    y_ref, a_ref = tr["loa_disp_m"], tr["loa_accel_m_s2"]
    # stepper sample i is at step end (i+1) dt; the reference period starts at 4 Tm
    y, a = out["loa_disp_m"][4 * S - 1:5 * S - 1], out["loa_accel_m_s2"][4 * S - 1:5 * S - 1]
    assert np.abs(y - y_ref).max() < 1e-5 * np.ptp(y_ref)
    assert np.abs(a - a_ref).max() < 1e-4 * np.ptp(a_ref)


def test_timestepper_operating_point_change(model):
    """set_operating_point keeps the state continuous (no jump in y beyond a normal step
    change) and the stepper settles on the new HB state (0.5 %); time and angles continue."""
    S = 64
    k1, k2 = _load_curve(200.0), _load_curve(350.0)
    st = TimeStepper(model, k1, 200.0, 5000.0, steps_per_mesh=S)
    a = st.advance(S)
    y_before = a["loa_disp_m"][-1]
    st.set_operating_point(350.0, 4000.0, k2)
    assert st.dt_s == pytest.approx(60.0 / (4000.0 * 22 * S), rel=1e-12)
    b = st.advance(S * 200)
    typical = np.abs(np.diff(a["loa_disp_m"])).max()
    assert abs(b["loa_disp_m"][0] - y_before) < 3 * typical
    assert b["time_s"][0] > a["time_s"][-1]
    assert b["pinion_angle_rad"][0] > a["pinion_angle_rad"][-1]
    ss = model.steady_state(k2, 350.0, 4000.0, points=S)
    acc = b["loa_accel_m_s2"][-S:]
    assert math.sqrt(np.mean(acc ** 2)) == pytest.approx(ss.rms_discrete(), rel=5e-3)


def test_timestepper_angles_give_lte_by_eq36(model):
    """Eq. 36 on the true angles, δ = Δφ2 − Δφ1/i12, equals the returned rotation error
    −q/R_b2 (1e-9 rad: angles of ~1e2 rad carry ~1e-14 relative round-off); at 14 rpm its
    mean is the mean shaft twist of the HB periodic state (harmonic 0 of q, 1e-6
    relative: sampling of a smooth curve), close to the static twist −q_s/R_b2 of
    K(k̄) x = f (within 2 ripple² = 0.5 %); the gear lags (δ < 0)."""
    T, S = 100.0, 64
    k = synthetic_stiffness(48, 4.5e8, 0.05, "smooth")
    st = TimeStepper(model, k, T, 14.0, steps_per_mesh=S)
    out = st.advance(S * 22 * 2)                 # two pinion revolutions
    delta = out["gear_angle_rad"] - out["pinion_angle_rad"] / model.ratio
    # the rigid parts cancel exactly: i12 = z2/z1 and the pinion turns 2π/(z1 S) per step
    assert np.abs(delta - out["rotation_error_rad"]).max() < 1e-9
    assert np.all(out["rotation_error_rad"] < 0)
    q_mean = np.mean(-out["rotation_error_rad"] * model.Rb[1])
    ss = model.steady_state(k, T, 14.0, points=S)
    xh = state_harmonics(model, ss)
    assert q_mean == pytest.approx(xh[0, 10].real, rel=1e-6)
    q_static = model.static_state(T, float(np.mean(k)))[10]
    assert q_mean == pytest.approx(q_static, rel=2 * 0.05 ** 2)


# --------------------------------------------------------------------------- errors
def test_bad_inputs_name_the_value(model):
    """User errors are GearTwinError naming the option/value."""
    k = synthetic_stiffness(48)
    with pytest.raises(GearTwinError, match="torque_Nm"):
        model.steady_state(k, -1.0, 5000.0)
    with pytest.raises(GearTwinError, match="speed_rpm"):
        model.steady_state(k, 100.0, 0.0)
    with pytest.raises(GearTwinError, match="tvms curve value"):
        model.steady_state(np.r_[k[:-1], -1.0], 100.0, 5000.0)
    with pytest.raises(GearTwinError, match="steps_per_mesh"):
        TimeStepper(model, k, 100.0, 5000.0, steps_per_mesh=2)


# --------------------------------------------------------------------------- end to end
def test_end_to_end_ltca_tvms(cfg, model):
    """With the LTCA TVMS (unmodified pair, 250 N m): HB vs transient within 0.5 %, and
    at 1 rpm the LOA displacement tends to the LTCA's static approach Z (the secant TVMS
    is F_n/Z with F_n = T/(r_b1 cos β_b) = our F̄ for the 'base' projection): 1e-3 of
    the mean (the TVMS is a fit, Eq. 23; the dynamics is exact on it)."""
    from gear_twin.core.geometry import GearGeometry
    from gear_twin.core.flank.modification import Modification
    from gear_twin.core.pair import GearPair

    geo = GearGeometry.from_config(cfg)
    tm = GearPair(cfg, geo).tvms(Modification(0.0, 0.0))
    k = np.asarray(tm.stiffness(250.0))
    ss = model.steady_state(k, 250.0, 5000.0)
    tr = integrate_to_periodic(model, k, 250.0, 5000.0)
    assert tr["rms_accel_m_s2"] == pytest.approx(ss.rms_discrete(), rel=5e-3)
    slow = model.steady_state(k, 250.0, 1.0, points=k.size)
    Z = np.asarray(tm.deflection(250.0))
    assert np.abs(slow.loa_disp_m - Z).max() < 1e-3 * Z.mean()
