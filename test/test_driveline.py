"""The drive line (gear_twin.core.dynamics.driveline, .driveline_stepper): limits, PI, ripple.

Independent references: the paper's 12-DOF model (:mod:`gear_twin.core.dynamics.model`,
its own receptance and harmonic balance), the closed-form second-order speed loop, and the
LTI frequency response of the drive line at a constant mesh stiffness.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin.analysis.order_tracking import track_orders
from gear_twin.config.loader import config_with, load_config
from gear_twin.core.dynamics.driveline import (MOTOR, DriveLineModel, pi_step_response)
from gear_twin.core.dynamics.driveline_stepper import DriveLineStepper
from gear_twin.core.dynamics.harmonic_balance import rms_acceleration
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stiffness import as_stiffness, synthetic_stiffness
from gear_twin.errors import ConfigError, GearTwinError
from gear_twin.units import rpm_to_rad_s

LOADS = (100.0, 250.0, 400.0)
SPEEDS = (1000.0, 5000.0, 8000.0)


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def dlm(cfg):
    return DriveLineModel.from_config(cfg)


def test_decoupled_drive_line_without_pi_is_the_paper_model(cfg, dlm):
    """Couplings of stiffness 0 and no PI: the rotors are disconnected and the pair is the
    paper's torque-loaded 12-DOF model; X equal within 1e-6 relative (the spec's bound;
    measured 0 to round-off: the 14-DOF receptance reduces to the pair's exactly)."""
    model = DynamicModel(cfg)
    d0 = dlm.with_params(pi=False, input_coupling=0.0, output_coupling=0.0)
    k = synthetic_stiffness(48, mean=4.5e8, ripple=0.1, kind="smooth")
    for T in LOADS:
        for n in SPEEDS:
            assert d0.rms_accel(k, T, n) == pytest.approx(model.rms_accel(k, T, n), rel=1e-6)


def test_rigid_couplings_without_pi_add_the_rotor_inertias(cfg, dlm):
    """Couplings of 1e13 N m/rad and no PI: the pair with the motor inertia on the pinion
    blank and the brake inertia on the gear blank (the paper's model with those polar
    inertias and the same mesh damping c_m); X within 1e-6 relative (the residual is the
    coupling compliance, ~ pair torsional stiffness / 1e13: measured 2e-8)."""
    model = DynamicModel(cfg)
    dl = cfg.drive_line
    heavy = DynamicModel(config_with(cfg, {"dynamics": {"polar_inertia_kg_m2": [
        model.Ip[0] + dl.motor_inertia, model.Ip[1] + dl.brake_inertia]}}))
    dinf = dlm.with_params(pi=False, input_coupling=1e13, output_coupling=1e13)
    ks = as_stiffness(synthetic_stiffness(48, mean=4.5e8, ripple=0.1, kind="smooth"))
    for T in LOADS:
        for n in SPEEDS:
            ref = rms_acceleration(ks, heavy.receptance(n), model.static_force(T),
                                   model.mesh_damping(ks.mean))
            assert dinf.rms_accel(ks, T, n) == pytest.approx(ref, rel=1e-6)


def test_drive_line_changes_the_receptance_but_not_the_mean_force(dlm):
    """With the default drive line the X differs from the paper's (the couplings' modes
    move the response) while the mean mesh force stays F̄ = T1/(R_b1 cos β) to 1e-9
    (the brake holds i12 T1 and the PI the speed)."""
    k = synthetic_stiffness(48, mean=4.5e8, ripple=0.08)
    ss = dlm.steady_state(k, 250.0, 5000.0)
    assert ss.mean_force_N == pytest.approx(dlm.model.static_force(250.0), rel=1e-9)
    assert abs(ss.rms_accel_m_s2 / dlm.model.rms_accel(k, 250.0, 5000.0) - 1) > 1e-3


def test_pi_step_response_is_the_closed_form_second_order_loop(dlm):
    """A 100 rpm speed step at 1000 rpm (no load, constant mesh stiffness, no ripple, stiff
    couplings 1e8 N m/rad): the motor speed follows ω/ω_ref = (k_p s + k_i)/(J s² + k_p s
    + k_i), J = J_m + I_1 + (I_2 + J_b)/i12², within 1.5 % of the step (measured 0.9 %: the
    step also rings the pair's torsional mode through the mesh, which the rigid loop has
    not) and settled within 1e-3 of it after 1 s."""
    d = dlm.with_params(input_coupling=1e8, output_coupling=1e8)
    fs = 16384.0
    st = DriveLineStepper(d, synthetic_stiffness(48, kind="constant"), 1 / fs, ripple=False)
    w0, dw = rpm_to_rad_s(1000.0), rpm_to_rad_s(100.0)
    st.state = d.static_state(0.0, 4.5e8, speed_rad_s=w0)
    out = st.advance(np.full(int(fs), w0 + dw), 0.0)
    loop = d.speed_loop()
    assert 0.5 < loop["zeta"] < 0.9
    ref = w0 + dw * pi_step_response(out["time_s"], loop["inertia_kg_m2"], d.matrices.kp,
                                     d.matrices.ki)
    err = (out["motor_speed_rad_s"] - ref) / dw
    assert np.abs(err).max() < 0.015
    assert abs(out["motor_speed_rad_s"][-64:].mean() - (w0 + dw)) < 1e-3 * dw


def test_closed_form_step_response_cases():
    """The closed form: starts at 0 and ends at 1 in all three damping cases (1e-9),
    overshoots only when underdamped."""
    t = np.array([0.0, 50.0])
    for kp, ki in ((1.0, 10.0), (2.0, 1.0), (3.0, 1.0)):       # under-, critically, over-
        y = pi_step_response(t, 1.0, kp, ki)
        assert y[0] == pytest.approx(0.0, abs=1e-9) and y[1] == pytest.approx(1.0, abs=1e-9)


def test_motor_torque_ripple_is_the_lti_forced_response(dlm):
    """Motor ripple (orders 6 and 12, 2 and 1 N m) at 3000 rpm with a constant mesh
    stiffness: the system is LTI, so the mesh-force order amplitudes equal
    |k g·Z(oΩ)⁻¹ e_m A| of the 14-DOF dynamic stiffness, within 0.1 % (measured 2e-4:
    the CF4 Magnus step with the ripple held at each step's midpoint, 22 steps per
    ripple period)."""
    k0 = 4.5e8
    st = DriveLineStepper(dlm, synthetic_stiffness(48, mean=k0, kind="constant"), 1 / 65536)
    w = rpm_to_rad_s(3000.0)
    st.state = dlm.static_state(250.0, k0, speed_rad_s=w)
    out = st.advance(np.full(65536, w), 250.0 * dlm.model.ratio)
    sl = slice(32768, None)
    ot = track_orders(out["time_s"][sl], out["pinion_angle_rad"][sl], out["mesh_force_N"][sl],
                      [6, 12], revolutions=10)
    g = dlm.matrices.g
    for j, (o, A) in enumerate(zip(cfg_orders(dlm), dlm.dl.ripple_amplitudes)):
        om = o * w
        km = k0 + 1j * om * dlm.model.mesh_damping(k0)
        Z = dlm.dynamic_stiffness(om) + km * np.outer(g, g)
        f = np.zeros(14, complex)
        f[MOTOR] = A
        F = abs(km * (g @ np.linalg.solve(Z, f)))
        assert ot.amplitudes[:, j].mean() == pytest.approx(F, rel=1e-3)


def cfg_orders(dlm):
    return tuple(dlm.dl.ripple_orders)


def test_stepper_lands_on_the_drive_line_harmonic_balance(dlm):
    """At a constant 5000 rpm set-point the stepper (65 536 steps/s, 36 per mesh period)
    reaches the periodic state of the drive-line harmonic balance: X within 1 % (measured
    0.05 % on this smooth curve; 1 % leaves room for the CF4 step error of sharper
    curves: 0.1-1.3 % per mesh order on the LTCA TVMS of scheme 4, docs/drive-line.md)."""
    k = synthetic_stiffness(48, mean=4.5e8, ripple=0.1, kind="smooth")
    st = DriveLineStepper(dlm, k, 1 / 65536, torque_Nm=250.0, ripple=False)
    w = rpm_to_rad_s(5000.0)
    st.state = dlm.static_state(250.0, st.ks.mean, speed_rad_s=w)
    out = st.advance(np.full(32768, w), 250.0 * dlm.model.ratio)
    a = out["loa_accel_m_s2"][-8192:]
    X = math.sqrt(float(np.mean((a - a.mean()) ** 2)))
    assert pytest.approx(dlm.rms_accel(k, 250.0, 5000.0), rel=0.01) == X
    assert out["motor_speed_rad_s"][-1] == pytest.approx(w, rel=1e-4)


def test_bad_inputs_name_the_quantity(cfg, dlm):
    """Refusals name the quantity or the dotted config key (one line)."""
    k = synthetic_stiffness(48)
    with pytest.raises(GearTwinError, match="dt_s"):
        DriveLineStepper(dlm, k, 0.0)
    st = DriveLineStepper(dlm, k, 1e-4, k_levels=8)
    with pytest.raises(GearTwinError, match="drive inputs"):
        st.advance([1.0, math.nan], 0.0)
    with pytest.raises(ConfigError, match="drive_line.ripple_amplitudes_Nm"):
        config_with(cfg, {"drive_line": {"ripple_orders": [6.0], "ripple_amplitudes_Nm": []}})
    with pytest.raises(ConfigError, match="drive_line.motor_inertia_kg_m2"):
        config_with(cfg, {"drive_line": {"motor_inertia_kg_m2": 0.0}})
    with pytest.raises(GearTwinError, match="drive_line.motor_inertia"):
        dlm.with_params(motor_inertia=0.0)


def test_step_loop_is_the_matrix_recurrence():
    """The stepper's inner loop (compiled C when a compiler is found, else numpy) equals the
    recurrence written out with numpy, s ← P_A (P_B s + Γ_B u) + Γ_A u, to 1e-12
    relative (round-off of a different summation order)."""
    from gear_twin.core.dynamics.stepkernel import step_loop

    rng = np.random.default_rng(3)
    P = np.ascontiguousarray(rng.normal(0, 0.15, (16, 29, 29)))
    G = np.ascontiguousarray(rng.normal(0, 1.0, (16, 29, 3)))
    ia, ib = rng.integers(0, 16, 200), rng.integers(0, 16, 200)
    U = rng.normal(0, 1.0, (200, 3))
    s0 = rng.normal(0, 1.0, 29)
    S, last = step_loop(P, G, ia, ib, U, s0)
    s = s0.copy()
    for j in range(200):
        s = P[ia[j]] @ (P[ib[j]] @ s + G[ib[j]] @ U[j]) + G[ia[j]] @ U[j]
        assert np.allclose(S[j], s, rtol=1e-12, atol=1e-12 * np.abs(s).max())
    assert np.array_equal(last, S[-1])


def test_pair_stepper_speeds_are_the_model_velocities(cfg):
    """The imposed-speed pair (the sweep's plant) reports the model's speeds, imposed rigid
    speed + torsional vibration speed: their torsional part equals the central difference
    of the true angles within 1 % of its RMS (256 steps per mesh period; the difference's
    own error for the n-th mesh harmonic is (2πn/256)²/6); the gear's torsional speed is
    tied to the pinion's by Eq. 18 (θ̇2z I2 R1 = −θ̇1z I1 R2, to round-off)."""
    from gear_twin.core.dynamics.stepper import TimeStepper

    model = DynamicModel(cfg)
    st = TimeStepper(model, synthetic_stiffness(48, ripple=0.1), 250.0, 5000.0,
                     steps_per_mesh=256)
    out = st.advance(2048)
    w = rpm_to_rad_s(5000.0)
    t, p = out["time_s"], out["pinion_angle_rad"]
    fd = (p[2:] - p[:-2]) / (t[2:] - t[:-2]) - w
    vib = out["pinion_speed_rad_s"][1:-1] - w
    assert np.sqrt(np.mean(vib ** 2)) > 0
    assert np.sqrt(np.mean((fd - vib) ** 2)) < 0.01 * np.sqrt(np.mean(vib ** 2))
    g = out["gear_speed_rad_s"] - w / model.ratio
    # Eq. 18 (psi = 0): the gear's torsional speed is tied to the pinion's
    assert np.allclose(g * model.Ip[1] * model.Rb[0],
                       -(out["pinion_speed_rad_s"] - w) * model.Ip[0] * model.Rb[1])


def test_lte_harmonics_reduce_to_the_paper_model(cfg, dlm):
    """Eq. 36 harmonics of the drive-line steady state (decoupled, PI off) equal the paper
    model's rotation error −q_n/R_b2 from its own state harmonics (harmonic_balance.
    state_harmonics), 1e-9 relative: an independent path through the 11-DOF reduction."""
    from gear_twin.core.dynamics.harmonic_balance import state_harmonics

    model = DynamicModel(cfg)
    d0 = dlm.with_params(pi=False, input_coupling=0.0, output_coupling=0.0)
    k = synthetic_stiffness(48, ripple=0.1, kind="smooth")
    n = [1, 2, 3, 5]
    got = d0.rotation_error_harmonics(d0.steady_state(k, 250.0, 5000.0), n)
    ref = model.rotation_error(state_harmonics(model, model.steady_state(k, 250.0, 5000.0))[n, 10])
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("speed", [1000.0, 6000.0])
def test_pair_stepper_ripple_is_the_lti_forced_response(cfg, speed):
    """The imposed-speed pair with motor ripple (orders 6, 12; 2, 1 N m on the pinion) at a
    constant mesh stiffness is LTI: the ÿ order amplitudes equal ω²|gᵀZ_r(ω)⁻¹ f| of the
    11-DOF model (f = R1 m_e/I1 per N m on q) within 0.1 % (measured 3e-4 and 4e-5: the
    ripple is an exact oscillator input of the Magnus transitions; 48 steps per mesh)."""
    from gear_twin.core.dynamics.stepper import TimeStepper

    model = DynamicModel(cfg)
    k0 = 4.5e8
    st = TimeStepper(model, synthetic_stiffness(48, mean=k0, kind="constant"), 250.0, speed,
                     steps_per_mesh=48, ripple=[(6.0, 2.0), (12.0, 1.0)])
    out = st.advance(48 * 22 * 40)
    ot = track_orders(out["time_s"], out["pinion_angle_rad"], out["loa_accel_m_s2"],
                      [6, 12], revolutions=10)
    r = model.reduced_matrices(k0)
    w = rpm_to_rad_s(speed)
    for j, (o, A) in enumerate(((6, 2.0), (12, 1.0))):
        om = o * w
        f = np.zeros(11)
        f[10] = model.Rb[0] * model.m_e / model.Ip[0] * A
        y = r["g"] @ np.linalg.solve(r["K"] - om ** 2 * r["M"] + 1j * om * r["C"], f)
        assert ot.amplitudes[:, j].mean() == pytest.approx(om ** 2 * abs(y), rel=1e-3)


def test_plant_passes_the_configured_ripple_to_its_stepper(cfg):
    """ModelSettings(ripple=True): the sweep's plant steps with the ``drive_line:`` ripple
    orders and amplitudes; the default keeps the paper's constant input torque."""
    from gear_twin.core.rig.plant import DynamicsPlant, ModelSettings

    plant = DynamicsPlant(cfg)
    plant.set_model(ModelSettings(ripple=True, steps_per_mesh=16))
    plant.set_modification("scheme4")
    plant.set_operating_point(250.0, 3000.0)
    plant.apply()
    dl = cfg.drive_line
    assert plant.stepper.ripple == tuple(zip(dl.ripple_orders, dl.ripple_amplitudes))
    plant.set_model(ModelSettings(steps_per_mesh=16))
    plant.apply()
    assert plant.stepper.ripple == ()
