"""The shafts model (dynamics.model: shafts) in the time domain: the twin's time stepper,
the drive line and its stepper, the plant — against independent second methods.

References: ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-9) on the full modal model
(every mode; the steppers propagate in the truncated Ritz basis of
:mod:`gear_twin.core.dynamics.shafts_time`), the harmonic balance of the same model (its
steady state), and the lumped 12-DOF model (the rigid, massless-shaft limit).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin.config.loader import config_with, load_config
from gear_twin.core.dynamics.driveline import DriveLineModel
from gear_twin.core.dynamics.driveline_stepper import DriveLineStepper
from gear_twin.core.dynamics.harmonic_balance import periodic_state
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stepper import TimeStepper
from gear_twin.core.dynamics.stiffness import synthetic_stiffness
from gear_twin.core.dynamics.transient import integrate_to_periodic
from gear_twin.core.rig.plant import DynamicsPlant, ModelSettings
from gear_twin.errors import GearTwinError
from gear_twin.units import rpm_to_rad_s
from test_shafts import K_MESH, rigid_massless, shafts_cfg

S = 48
TORQUE = 250.0


@pytest.fixture(scope="module")
def model():
    return DynamicModel(config_with(load_config(), {"dynamics": {"model": "shafts"}}))


@pytest.fixture(scope="module")
def curve():
    return synthetic_stiffness(48, mean=K_MESH, ripple=0.08)


def test_stepper_follows_the_transient_reference_from_static_equilibrium(model, curve):
    """From static equilibrium (initial 'static': far from the periodic state, every mode
    excited) the stepper's LOA acceleration over the 20th mesh period at 5000 rpm equals
    solve_ivp's on the full modal model (83 coordinates; the stepper propagates 51 Ritz
    coordinates) sample by sample within 1e-4 of the RMS (the integrator's rtol 1e-9 and
    the CF4 Magnus step error; measured 1.1e-6: the dropped modes above
    shafts.frequency_limit_Hz act quasi-statically through the residual vectors), and y
    within 1e-6 of its largest value (measured 5e-11)."""
    P = 20
    st = TimeStepper(model, curve, TORQUE, 5000.0, steps_per_mesh=S, initial="static")
    assert st._prop.size < model.reduced_mass.size          # the truncation is in play
    out = st.advance(S * P)
    ref = integrate_to_periodic(model, curve, TORQUE, 5000.0, points=S, max_periods=P,
                                chunk=P)
    last = slice(S * (P - 1) - 1, S * P - 1)                 # the same S instants
    a, y = out["loa_accel_m_s2"][last], out["loa_disp_m"][last]
    assert np.abs(a - ref["loa_accel_m_s2"]).max() < 1e-4 * ref["rms_accel_m_s2"]
    assert np.abs(y - ref["loa_disp_m"]).max() < 1e-6 * np.abs(ref["loa_disp_m"]).max()
    # the transient from the static start has not decayed: 30x the tolerance from the
    # periodic state (measured 0.72 % of the RMS), so the check can fail
    per = TimeStepper(model, curve, TORQUE, 5000.0, steps_per_mesh=S).advance(S * P)
    assert np.abs(per["loa_accel_m_s2"][last] - a).max() > 3e-3 * ref["rms_accel_m_s2"]


@pytest.mark.parametrize("speed", [3000.0, 5000.0, 7000.0])
def test_harmonic_balance_is_the_transient_periodic_state(model, curve, speed):
    """solve_ivp started at the harmonic-balance state is periodic after its first chunk
    (10 mesh periods: the state at successive period boundaries within 1e-6 relative),
    and its RMS along the line of action over the last period equals the harmonic
    balance's at the same S points within 1e-5 (the integrator's tolerance; measured
    1.3e-7). A wrong periodic state — before this check, its mean left out the
    couplings' wind-up under the drive torques — does not converge in 4000 periods."""
    ss = model.steady_state(curve, TORQUE, speed, points=S)
    ref = integrate_to_periodic(model, curve, TORQUE, speed, points=S,
                                initial=periodic_state(model, ss, 0.0))
    assert ref["converged"] and ref["periods"] == 10
    assert ref["rms_accel_m_s2"] == pytest.approx(ss.rms_discrete(), rel=1e-5)
    st = TimeStepper(model, curve, TORQUE, speed, steps_per_mesh=S)
    a = st.advance(S)["loa_accel_m_s2"]
    assert math.sqrt(np.mean(a ** 2)) == pytest.approx(ss.rms_discrete(), rel=1e-9)


def test_harmonic_balance_state_returns_to_itself_after_one_period(model, curve):
    """The cheap form of the check above (the mutation check's covering test): solve_ivp
    (DOP853, rtol 1e-9) started at the harmonic-balance state at 5000 rpm is back at it
    after one mesh period, within integrate_to_periodic's tolerance (1e-6 relative,
    displacements and velocities apart). A mean state without the couplings' wind-up
    fails it at once (where the full check runs 4000 periods to say so)."""
    ss = model.steady_state(curve, TORQUE, 5000.0, points=S)
    ref = integrate_to_periodic(model, curve, TORQUE, 5000.0, points=S, max_periods=1,
                                chunk=1, initial=periodic_state(model, ss, 0.0))
    assert ref["converged"] and ref["periods"] == 1


def test_rigid_massless_shafts_step_like_the_lumped_model(curve):
    """The lumped model is the limit in the time domain too: from static equilibrium,
    30 mesh periods at 4000 rpm, the shafts stepper's LOA acceleration, mesh force and
    rotation error (Eq. 36 on the gear nodes' angles) equal the lumped stepper's sample by
    sample within 3e-3 of their RMS / range (the frequency-domain bound of test_shafts:
    the shafts' residual compliance 1e-5 and mass 1e-6 shift the lightly damped modes);
    the default, flexible shafts differ by more than 5 %."""
    cfg = load_config()
    lumped = TimeStepper(DynamicModel(cfg), curve, TORQUE, 4000.0, steps_per_mesh=S,
                         initial="static").advance(30 * S)
    rigid = TimeStepper(DynamicModel(rigid_massless(cfg)), curve, TORQUE, 4000.0,
                        steps_per_mesh=S, initial="static").advance(30 * S)
    for key in ("loa_accel_m_s2", "mesh_force_N", "rotation_error_rad"):
        scale = math.sqrt(np.mean(lumped[key] ** 2)) if key == "loa_accel_m_s2" \
            else np.ptp(lumped[key])
        assert np.abs(rigid[key] - lumped[key]).max() < 3e-3 * scale, key
    np.testing.assert_allclose(rigid["pinion_angle_rad"], lumped["pinion_angle_rad"],
                               rtol=0, atol=3e-3 * np.ptp(lumped["rotation_error_rad"]))
    flex = TimeStepper(DynamicModel(shafts_cfg(cfg)), curve, TORQUE, 4000.0,
                       steps_per_mesh=S, initial="static").advance(30 * S)
    rms = math.sqrt(np.mean(lumped["loa_accel_m_s2"] ** 2))
    assert np.abs(flex["loa_accel_m_s2"] - lumped["loa_accel_m_s2"]).max() > 0.05 * rms


def test_drive_line_stepper_lands_on_the_shafts_harmonic_balance(model):
    """The drive line on the shafts (their couplings and rotors, PI on the motor rotor's
    speed) at a constant set-point: the stepper (65 536 steps/s, the Ritz basis of the
    reduced shafts, 52 of 84 coordinates) reaches the drive-line harmonic balance of all
    84 coordinates: X over the last 1/8 s within 1 % (measured 0.32 % at 5000 rpm, 0.21 %
    at 3000 rpm: CF4 step, stiffness levels, truncation), the motor at the set speed
    within 1e-4."""
    dlm = DriveLineModel(model, model.cfg.drive_line)
    assert dlm.time_basis.shape[1] < dlm.n
    k = synthetic_stiffness(48, mean=K_MESH, ripple=0.1, kind="smooth")
    st = DriveLineStepper(dlm, k, 1 / 65536, torque_Nm=TORQUE, ripple=False)
    for speed in (5000.0, 3000.0):
        w = rpm_to_rad_s(speed)
        st.state = dlm.to_time(dlm.static_state(TORQUE, st.ks.mean, speed_rad_s=w))
        out = st.advance(np.full(32768, w), TORQUE * model.ratio)
        a = out["loa_accel_m_s2"][-8192:]
        X = math.sqrt(float(np.mean((a - a.mean()) ** 2)))
        assert pytest.approx(dlm.rms_accel(k, TORQUE, speed), rel=0.01) == X
        assert st.motor_speed_rad_s == pytest.approx(w, rel=1e-4)
        assert out["motor_speed_rad_s"][-1] == pytest.approx(st.motor_speed_rad_s, rel=1e-12)


def test_drive_line_on_rigid_massless_shafts_is_the_lumped_drive_line():
    """Rigid, massless shafts with the couplings at their ends are the lumped drive line,
    with supports.damping_ratio 0 (the shafts damp every elastic mode by 2ζω, the lumped
    drive line its couplings by their dashpots alone; with ζ = 0 both have the couplings'
    dashpots and the mesh damping only): natural frequencies within 1e-4, X by the
    harmonic balance at 1000 / 5000 / 8000 rpm within 1e-4 (measured 6e-6), and the
    steppers (16 384 steps from a steady rotation at 3000 rpm, a ramp to 4000 rpm, motor
    ripple on) give the mesh force and y within 1 % of their range (measured 0.40 %,
    0.29 %: the undamped modes' ringing from the start drifts in phase with the 1e-6
    frequency differences) and the motor speed and gear angle within 1e-4 (9e-6, 2e-6)."""
    cfg = config_with(load_config(), {"supports": {"damping_ratio": 0.0}})
    lumped = DriveLineModel.from_config(cfg)
    shafts = DriveLineModel(DynamicModel(rigid_massless(cfg, couplings=True)),
                            cfg.drive_line)
    np.testing.assert_allclose(shafts.natural_frequencies(K_MESH)[:12],
                               lumped.natural_frequencies(K_MESH)[:12], rtol=1e-4)
    k = synthetic_stiffness(48, mean=K_MESH, ripple=0.1, kind="smooth")
    for speed in (1000.0, 5000.0, 8000.0):
        assert shafts.rms_accel(k, TORQUE, speed) == pytest.approx(
            lumped.rms_accel(k, TORQUE, speed), rel=1e-4)
    w = rpm_to_rad_s(3000.0)
    ramp = np.linspace(w, rpm_to_rad_s(4000.0), 16384)
    out = []
    for d in (lumped, shafts):
        st = DriveLineStepper(d, k, 1 / 65536, torque_Nm=TORQUE, k_levels=1024)
        st.state = d.to_time(d.static_state(TORQUE, st.ks.mean, speed_rad_s=w))
        out.append(st.advance(ramp, TORQUE * d.model.ratio))
    for key, tol in (("mesh_force_N", 1e-2), ("loa_disp_m", 1e-2),
                     ("motor_speed_rad_s", 1e-4), ("gear_angle_rad", 1e-4)):
        a, b = out[0][key], out[1][key]
        assert np.abs(a - b).max() < tol * np.ptp(a), key


def test_drive_line_rigid_mode_and_speed_loop_on_the_shafts(model):
    """The rigid rotation is a null vector of the shafts' stiffness (1e-6 of its scale),
    and the speed loop's inertia is the rotors' + blanks' + shafts' polar inertia
    referred to the pinion: above the lumped drive line's (the shafts add their own) by
    less than 2 % (the shafts' polar inertia, 5e-4 kg m² of the 0.072)."""
    dlm = DriveLineModel(model, model.cfg.drive_line)
    r = dlm.rigid_mode()
    K = dlm.matrices.K_s
    assert np.abs(K @ r).max() < 1e-6 * np.abs(K).max() * np.abs(r).max()
    lumped = DriveLineModel.from_config(load_config())
    ratio = dlm.rigid_inertia / lumped.rigid_inertia
    assert 1.0 < ratio < 1.02


def test_drive_line_needs_the_shafts_couplings():
    """A shafts config without the motor coupling cannot drive the drive line: one line
    naming the key."""
    cfg = config_with(load_config(), {"dynamics": {"model": "shafts"},
                                      "shafts": {"pinion": {"coupling_at_mm": None}}})
    with pytest.raises(GearTwinError) as e:
        DriveLineModel(DynamicModel(cfg), cfg.drive_line)
    assert str(e.value).startswith("shafts.pinion.coupling_at_mm") and "\n" not in str(e.value)


def test_plant_steps_the_shafts_model(tmp_path):
    """The twin's plant with a config of dynamics.model: shafts: its status RMS over a mesh
    period at the periodic start equals its own harmonic-balance reference at the S step
    points within 1e-6 (the periodic part is the harmonic balance, synthesised from its
    state harmonics; measured 3.4e-8), and differs from the
    lumped plant's by more than 5 %."""
    path = tmp_path / "shafts.yaml"
    path.write_text("dynamics: {model: shafts}\n")
    rms = {}
    for name, file in (("shafts", str(path)), ("lumped", None)):
        p = DynamicsPlant(load_config())
        p.set_model(ModelSettings(config=load_config(file), steps_per_mesh=S))
        p.set_modification("scheme4")
        p.set_gratings(systematic=False, noise=False, quantise=False)
        p.set_operating_point(TORQUE, 5000.0)
        p.apply()
        assert (p.model.system is not None) == (name == "shafts")
        last = p.advance(3 * S).periods[-1]
        assert last.rms_accel_m_s2 == pytest.approx(p.rms_hb_sampled, rel=1e-6)
        rms[name] = last.rms_accel_m_s2
    assert abs(rms["shafts"] / rms["lumped"] - 1) > 0.05


@pytest.mark.ros
def test_twin_runs_the_shafts_model_end_to_end(tmp_path, capfd):
    """The twin graph with a config of dynamics.model: shafts (real DDS, loopback): a
    sweep point (scheme 4, 250 N m, 5000 rpm, periodic start, 5 mesh periods) records the
    shafts model's harmonic-balance RMS within 1 % (the sweep's bound), and a 2 s run-up
    (0 -> 8000 rpm, 250 N m) records every sample with nothing lost; its mesh orders of ÿ
    agree with the core's drive-line harmonic balance of the same shafts model above
    2000 rpm: every difference within 6 % of the window's largest (the lumped 2 s
    run-up's bound; measured 3.5 %), 70 % of the large orders within 2 % (measured 79 %;
    lumped: >= 95 %. The shafts' many lightly damped modes ring longer after the ramp
    passes them than the steady-state reference allows for; a 10 s run-up measured
    90 % within 2 %, worst 2.0 %); ``gear-twin analyze --config`` gives the same."""
    import json

    from gear_twin.analysis.order_tracking import analyze_runup
    from gear_twin.cli.main import main
    from gear_twin.core.pair import GearPair
    from gear_twin.io.bag.reader import bag_counts
    from gear_twin.nodes.rig import run_scenario
    from test_runup_twin import _judge

    path = tmp_path / "shafts.yaml"
    path.write_text("dynamics: {model: shafts}\n")
    cfg = load_config(str(path))
    res = run_scenario("sweep", out=tmp_path / "sweep", config=path, loads=[TORQUE],
                       speeds_rpm=[5000.0], schemes=["scheme4"], collect_periods=5,
                       settle_periods=1, params={"gear_dynamics": {"transient": False}},
                       timeout_s=300)
    assert res.ok, res.error
    (row,) = res.rows
    pair = GearPair(cfg)
    curve = pair.tvms(pair.modification(cfg.scheme("scheme4"))).stiffness(TORQUE)
    core = DynamicModel(cfg, pair.geo).rms_accel(curve, TORQUE, 5000.0)
    assert row["rms_accel_m_s2"] == pytest.approx(core, rel=0.01)
    res = run_scenario("run-up", out=tmp_path / "runup", config=path, runup_duration_s=2.0)
    assert res.ok, res.error
    assert res.lost == {}, res.lost
    assert {t: n for t, n in bag_counts(res.bag).items() if n} == res.published
    assert res.rows[0]["samples"] == round(2.0 * res.rows[0]["sample_rate_Hz"])
    assert res.rows[0]["final_speed_rpm"] > 7500.0
    ru = analyze_runup(res.bag, cfg=cfg).to_dict()
    within, worst = _judge(ru)
    assert within >= 0.7 and worst <= 0.06, (within, worst)
    # `gear-twin analyze --config` compares the run-up with that config's model
    capfd.readouterr()
    assert main(["analyze", str(res.bag), "--json", "--config", str(path)]) == 0
    assert json.loads(capfd.readouterr().out)["run_up"]["agreement"] == ru["agreement"]


@pytest.mark.parametrize("speed", [3000.0, 6000.0])
def test_ripple_on_the_motor_rotor_is_the_lti_forced_response(model, speed):
    """The motor torque ripple (orders 6, 12; 2, 1 N m) acts on the motor rotor of the
    shafts model; at a constant mesh stiffness the imposed-speed pair is LTI, so the ÿ
    order amplitudes equal ω²|gᵀZ(ω)⁻¹ f| of all 83 modal coordinates (f the modal load of
    the motor rotor) within 0.1 % after the first 10-revolution window (the stepper starts
    without the ripple: 2.2 % in the first window at 6000 rpm; afterwards measured <= 1e-3,
    the same with every mode propagated: the Ritz truncation costs nothing here)."""
    from gear_twin.analysis.order_tracking import track_orders

    k0 = K_MESH
    st = TimeStepper(model, synthetic_stiffness(48, mean=k0, kind="constant"), TORQUE,
                     speed, steps_per_mesh=48, ripple=[(6.0, 2.0), (12.0, 1.0)])
    out = st.advance(48 * 22 * 40)
    ot = track_orders(out["time_s"], out["pinion_angle_rad"], out["loa_accel_m_s2"],
                      [6, 12], revolutions=10)
    r = model.reduced_matrices(k0)
    w = rpm_to_rad_s(speed)
    for j, (o, A) in enumerate(((6, 2.0), (12, 1.0))):
        om = o * w
        f = model.system.modal_pinion_load * A
        y = r["g"] @ np.linalg.solve(r["K"] - om ** 2 * r["M"] + 1j * om * r["C"], f)
        got = ot.amplitudes[1:, j].mean()          # the first window holds the start
        assert got == pytest.approx(om ** 2 * abs(y), rel=1e-3)
