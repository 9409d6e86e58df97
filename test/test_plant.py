"""The gear_dynamics plant without ROS (gear_twin.core.rig.plant.DynamicsPlant): stepping
against the independent solvers of the core (solve_ivp transient, harmonic balance), the
state through operating-point changes and model rebuilds, the gratings through the Eq. 36
estimator, the build counters the node reports, and the errors naming the quantity.

The TVMS is the LTCA one of the config's schemes (as in the node), built through the
plant's GearPair; the references are computed here from a separate GearPair / model."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin.config.loader import config_with
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.transient import integrate_to_periodic
from gear_twin.core.lte.estimator import LteEstimator
from gear_twin.core.pair import GearPair
from gear_twin.core.rig.plant import MIN_SPEED_RPM, MIN_TORQUE_NM, DynamicsPlant, ModelSettings
from gear_twin.errors import GearTwinError
from gear_twin.units import ARCSEC, from_um, to_um

S = 48
IDEAL = dict(systematic=False, noise=False, quantise=False)


def _plant(cfg, torque=200.0, speed=5000.0, scheme='scheme1', gratings=None, **settings):
    p = DynamicsPlant(cfg)
    p.set_model(ModelSettings(steps_per_mesh=settings.pop('steps_per_mesh', S), **settings))
    p.set_modification(scheme)
    p.set_gratings(**(gratings or {}))
    p.set_operating_point(torque, speed)
    p.apply()
    return p


@pytest.fixture(scope="module")
def reference(cfg):
    """An independent GearPair and model of the default config (the references)."""
    return GearPair(cfg), DynamicModel(cfg)


def _curve(reference, scheme, torque, cfg):
    pair, _ = reference
    return pair.tvms(pair.modification(cfg.scheme(scheme))).stiffness(torque)


def test_stepping_from_static_equilibrium_reaches_the_transient_reference(cfg, reference):
    """Started from static equilibrium (initial 'static'), after 150 mesh periods at a
    constant 250 N m / 5000 rpm the plant's last period status (RMS of ÿ over the S step
    points) equals the solve_ivp transient reference run to the periodic state on the same
    S points within 0.5 % (the requirement of the dynamics; observed ~1e-6), and equals the
    harmonic-balance value the plant reports (rms_accel_hb_sampled_m_s2) within 1e-4
    (the deviation from the periodic state has decayed to round-off)."""
    p = _plant(cfg, torque=250.0, initial='static')
    out = p.advance(150 * S)
    last = out.periods[-1]
    assert last.index == 150 * S - 1 and last.samples == S and last.periods == 1
    k = _curve(reference, 'scheme1', 250.0, cfg)
    tr = integrate_to_periodic(reference[1], k, 250.0, 5000.0, points=S)
    assert tr['converged']
    assert last.rms_accel_m_s2 == pytest.approx(tr['rms_accel_m_s2'], rel=5e-3)
    assert last.rms_accel_m_s2 == pytest.approx(p.rms_hb_sampled, rel=1e-4)
    # the first period is still a transient: the check can fail (its deviation from the
    # periodic value is > 10x the last period's; 0.58 % against < 0.01 % measured)
    first = abs(out.periods[0].rms_accel_m_s2 / p.rms_hb_sampled - 1)
    assert first > 10 * abs(last.rms_accel_m_s2 / p.rms_hb_sampled - 1) and first > 1e-3


def test_periodic_start_is_the_harmonic_balance_response(cfg, reference):
    """Started at the periodic state, one mesh period of LOA displacement and
    acceleration equals the harmonic-balance steady state of the independent model on
    the same TVMS (samples at the END of each step: phases 1/S … 1), y within 1e-7 of its
    peak-to-peak (round-off), ÿ within 1e-6 (the plant projects the per-DOF accelerations
    synthesised from the reduced state harmonics, the reference differentiates Y_n: equal
    up to the conditioning of the support solve), and the status RMS equals the HB's
    Eq. 35 over S points (1e-6)."""
    p = _plant(cfg, torque=300.0, scheme='scheme2')
    out = p.advance(S)
    _, model = reference
    ss = model.steady_state(_curve(reference, 'scheme2', 300.0, cfg), 300.0, 5000.0, points=S)
    y_ref, a_ref = np.roll(ss.loa_disp_m, -1), np.roll(ss.loa_accel_m_s2, -1)
    assert np.abs(out.loa_disp_m - y_ref).max() < 1e-7 * np.ptp(y_ref)
    assert np.abs(out.loa_accel_m_s2 - a_ref).max() < 1e-6 * np.ptp(a_ref)
    assert out.periods[0].rms_accel_m_s2 == pytest.approx(ss.rms_discrete(), rel=1e-6)
    assert p.rms_hb == pytest.approx(ss.rms_accel_m_s2, rel=1e-12)


def _angle_step(p):
    return 2 * math.pi / (p.model.z1 * S)


def _continues(p, a, b, new_state: bool = False) -> None:
    """The first angles of batch ``b`` follow the last of batch ``a`` by one rigid step,
    up to 3× the largest step-to-step change of the torsional vibration in ``a``; with
    ``new_state`` (a restart at another model's periodic state) up to the two states'
    vibration envelopes (the peak-to-peak of angle − rigid ramp over ``a``'s last period
    plus over ``b``): the vibration itself changes at the restart."""
    step = _angle_step(p)
    for name, rigid in (('pinion_angle_rad', step), ('gear_angle_rad', step / p.model.ratio)):
        before, after = getattr(a, name), getattr(b, name)
        typical = np.abs(np.diff(before[-S:]) - rigid).max()
        assert 0 < typical < 0.1 * rigid
        bound = 3 * typical
        if new_state:
            ramp = rigid * np.arange(S)
            bound = np.ptp(before[-S:] - ramp) + np.ptp(after[:S] - ramp[:after[:S].size])
            assert bound < 0.5 * rigid
        assert abs(after[0] - before[-1] - rigid) < bound, name


def _twist_jump(p, a, b, name='pinion_angle_rad', ratio=1.0) -> float:
    """How much the first angle of batch ``b`` departs from the last of ``a`` beyond one
    rigid step (rad): the jump of the torsional part."""
    return abs(getattr(b, name)[0] - getattr(a, name)[-1] - _angle_step(p) / ratio)


def test_torque_change_keeps_the_state_continuous(cfg):
    """200 -> 350 N m with transient on: a new op_id; time continues by one step; y moves
    by less than 3× its largest step-to-step change of the steady period (no jump), and
    the angles' torsional part moves by less than a tenth of the jump the same change
    makes with transient off (a restart at the new periodic state: the mean twist jumps
    by the load step) — so both checks can fail."""
    runs = {}
    for transient in (True, False):
        p = _plant(cfg)
        p.transient = transient
        a = p.advance(3 * S)
        op = p.op_id
        p.set_operating_point(350.0, 5000.0)
        applied = p.apply()
        assert applied.new_operating_point and p.op_id == op + 1
        b = p.advance(S)
        assert b.time_s[0] == pytest.approx(a.time_s[-1] + p.dt_s, rel=1e-12)
        typical = np.abs(np.diff(a.loa_disp_m[-S:])).max()
        runs[transient] = (abs(b.loa_disp_m[0] - a.loa_disp_m[-1]), typical,
                           _twist_jump(p, a, b),
                           _twist_jump(p, a, b, 'gear_angle_rad', p.model.ratio))
    jump, typical, pinion, gear = runs[True]
    assert jump < 3 * typical
    assert runs[False][0] > 3 * typical
    assert pinion < 0.1 * runs[False][2] and gear < 0.1 * runs[False][3]


def test_model_rebuild_restarts_at_the_new_periodic_state(cfg, reference):
    """mesh_damping_ratio 0.1 -> 0.05 rebuilds the model (model_builds 2) without a new
    TVMS build (the GearPair cache: tvms_builds stays 1); the stepper restarts at the new
    periodic state — its first period equals the HB state of an independent model with
    ξ = 0.05 (1e-6 of the peak-to-peak: y ~ 20× its ptp, round-off of the mean; the old
    ξ = 0.1 state differs by > 1e-3) — while the time continues by one step and the
    rigid angle carries on (pinion angle +1 step within the vibration, 1e-6 rad)."""
    p = _plant(cfg, torque=250.0)
    a = p.advance(2 * S + 5)                  # mid-period: the restart is at a new phase 0
    p.set_model(ModelSettings(steps_per_mesh=S, mesh_damping_ratio=0.05))
    applied = p.apply()
    assert applied.model_rebuilt and applied.tvms_build_s is None
    assert (p.model_builds, p.tvms_builds) == (2, 1)
    b = p.advance(S)
    assert b.time_s[0] == pytest.approx(a.time_s[-1] + p.dt_s, rel=1e-12)
    _continues(p, a, b, new_state=True)
    model = DynamicModel(config_with(cfg, {'dynamics': {'mesh_damping_ratio': 0.05}}))
    ss = model.steady_state(_curve(reference, 'scheme1', 250.0, cfg), 250.0, 5000.0,
                            points=S)
    y_ref = np.roll(ss.loa_disp_m, -1)
    assert np.abs(b.loa_disp_m - y_ref).max() < 1e-6 * np.ptp(y_ref)
    old = reference[1].steady_state(_curve(reference, 'scheme1', 250.0, cfg), 250.0, 5000.0,
                                    points=S)
    assert np.abs(np.roll(old.loa_disp_m, -1) - y_ref).max() > 1e-3 * np.ptp(y_ref)


def test_ideal_gratings_give_the_quasistatic_lte_by_eq36(cfg):
    """At 1 rpm (quasi-static) the ideal gratings' angles, through the Eq. 36 estimator,
    give per mesh cycle the plant's quasi-static LTE, ptp(F̄/k(θ))/(R_b2 cos β), within
    1e-3 relative (the dynamic part at 1 rpm is ~1e-4 of the ptp; the support deflection
    is constant because the mesh force is). With the realistic gratings (systematic
    error, noise, quantisation) the per-cycle ptp stays within the gratings' error bound
    plus 6σ of the noise; at 5000 rpm the dynamic LTE clearly differs (> 5 %)."""
    p = _plant(cfg, speed=1.0, gratings=IDEAL)
    out = p.advance(6 * S)
    est = LteEstimator((22, 59))
    est.push(out.time_s, out.pinion_grating_rad, out.gear_grating_rad)
    s = est.summary()
    assert s.mesh_cycles >= 5
    assert s.ptp_per_mesh_arcsec == pytest.approx(p.lte_ptp_quasistatic_arcsec, rel=1e-3)
    assert np.array_equal(out.pinion_grating_rad, out.pinion_angle_rad)

    real = _plant(cfg, speed=1.0)
    out = real.advance(6 * S)
    est = LteEstimator((22, 59))
    est.push(out.time_s, out.pinion_grating_rad, out.gear_grating_rad)
    s = est.summary()
    bound = real.gratings.lte_error_bound(real.model.ratio) / ARCSEC + \
        6 * real.gratings.spec.noise_arcsec * (1 + 1 / real.model.ratio)
    assert abs(s.ptp_per_mesh_max_arcsec - real.lte_ptp_quasistatic_arcsec) < bound

    fast = _plant(cfg, speed=5000.0, gratings=IDEAL)
    out = fast.advance(6 * S)
    est = LteEstimator((22, 59))
    est.push(out.time_s, out.pinion_grating_rad, out.gear_grating_rad)
    assert est.summary().ptp_per_mesh_arcsec != pytest.approx(
        fast.lte_ptp_quasistatic_arcsec, rel=0.05)


def test_modification_changes_count_builds_like_the_node(cfg):
    """What test_nodes checks on the node's status, on the plant: scheme1 -> scheme2 ->
    custom (a, b) -> mesh damping change: each change is a new op_id, scheme 'custom' for
    (a, b), tvms_builds 3 and model_builds 2 at the end, times strictly increasing, a
    positive HB RMS; a modification_a update while a scheme is in effect changes nothing
    in effect (same op_id)."""
    p = _plant(cfg)
    times = [p.advance(S).time_s]
    ops = [p.op_id]
    for change in (lambda: p.set_modification('scheme2'),
                   lambda: p.set_modification('', 0.005, 0.002),
                   lambda: p.set_model(ModelSettings(steps_per_mesh=S,
                                                     mesh_damping_ratio=0.05))):
        change()
        p.apply()
        ops.append(p.op_id)
        times.append(p.advance(S).time_s)
    assert p.scheme_name == 'custom' and (p.mod.a, p.mod.b) == (0.005, 0.002)
    assert (p.tvms_builds, p.model_builds) == (3, 2)
    assert all(b > a for a, b in zip(ops, ops[1:]))
    t = np.concatenate(times)
    assert np.all(np.diff(t) > 0)
    assert p.rms_hb > 0
    p.set_modification('scheme2', 0.001, 0.0)
    p.apply()
    before = p.op_id
    p.set_modification('scheme2', 0.002, 0.0)
    assert not p.apply().new_operating_point and p.op_id == before


def test_hold_and_duration_step_counts(cfg):
    """steps_to_boundary lands on a mesh-period boundary at or after the hold time (to
    the nearest step) and is 0 on it; steps_before counts the whole steps up to a time."""
    p = _plant(cfg)
    p.advance(S + 7)
    hold = p.time_s + 10.3 * p.dt_s
    k = p.steps_to_boundary(hold)
    assert (p.stepper.count + k) % S == 0 and p.time_s + k * p.dt_s >= hold - 0.5 * p.dt_s
    p.advance(k)
    assert p.steps_to_boundary(hold) == 0
    assert p.steps_before(p.time_s + 5 * p.dt_s) == 5
    assert p.steps_before(p.time_s) == 0


def test_errors_name_the_quantity_and_leave_the_plant_running(cfg):
    """steps_per_mesh = 2 (below the stepper's 4), an unknown scheme and a torque below
    the TVMS fit's range (negative stiffness) are GearTwinErrors naming the quantity; the
    failed request is dropped, the plant keeps stepping at the operating point in effect
    (a later change applies with the settings in effect); set-points below the minimum
    are raised to it."""
    p = _plant(cfg)
    p.set_model(ModelSettings(steps_per_mesh=2))
    with pytest.raises(GearTwinError, match=r'steps_per_mesh = 2: must be >= 4'):
        p.apply()
    assert not p.pending
    p.set_modification('schem1')
    with pytest.raises(GearTwinError, match="did you mean 'scheme1'"):
        p.apply()
    p.set_operating_point(MIN_TORQUE_NM / 2, 5000.0)
    with pytest.raises(GearTwinError, match='torque = 0.1 N m: the three-load TVMS fit .* below its range'):
        p.apply()
    n = p.stepper.count
    p.advance(3)
    assert p.stepper.count == n + 3 and p.stepper.torque_Nm == 200.0
    p.transient = False                      # a restart: with steps_per_mesh in effect
    p.set_operating_point(250.0, 0.0)
    p.apply()
    assert (p.stepper.torque_Nm, p.stepper.speed_rpm) == (250.0, MIN_SPEED_RPM)
    assert p.stepper.steps_per_mesh == S and p.scheme_name == 'scheme1'


def test_drive_programme_ramps_dwells_and_ripples():
    """The drive without ROS, as test_nodes' motor programme on the node: 100 N m /
    1000 rpm then 200 N m / 2000 rpm, ramps 500 N m/s and 5000 rpm/s, dwell 0.3 s, 5 ms
    ticks: the torque rises at 500 N m/s (exact: no tick is cut by the target within the
    ramp), the programme ends, brake = i12 · drive, ω2 = ω1/i12, and the pinion angle is
    the trapezoidal integral of the speed (1e-12 relative); the ripple (order 2, 5 N m) is
    5 sin(2 φ1) on the drive torque only."""
    from gear_twin.core.rig.drive import DriveProgram
    i12 = 59 / 22
    d = DriveProgram(i12, 100.0, 1000.0)
    d.load_programme([100.0, 200.0], [1000.0, 2000.0], [0.3, 0.3])
    torques, angle, w_prev = [], 0.0, 1000.0 * math.pi / 30
    for k in range(1, 241):
        d.advance(k * 0.005, 0.005, (0.0, 0.0), torque_ramp=500.0, speed_ramp=5000.0)
        w = d.velocities()[0]
        angle += 0.5 * (w_prev + w) * 0.005
        w_prev = w
        torques.append(d.torque_Nm)
    assert d.programme_done and d.torque_Nm == 200.0
    assert d.pinion_angle_rad == pytest.approx(angle, rel=1e-12)
    rising = np.diff([t for t in torques if 100.0 < t < 200.0])
    assert rising.size > 5 and np.allclose(rising, 500.0 * 0.005)
    w1, w2 = d.velocities()
    assert w1 == pytest.approx(2000 * math.pi / 30) and w2 == pytest.approx(w1 / i12)
    e1, e2 = d.efforts(5.0, 2.0)
    assert e2 == pytest.approx(200.0 * i12)
    assert e1 - 200.0 == pytest.approx(5.0 * math.sin(2.0 * d.pinion_angle_rad))
    assert d.efforts()[0] == 200.0


def test_a_lead_slope_correction_reaches_the_plant(cfg):
    """Issue 12 item 2 on the twin: a custom modification with a lead slope correction C_β
    (and a config scheme carrying ``lead_slope_um``) is the modification the plant runs —
    its TVMS is the pair's for Modification(a, b, C_β), so its harmonic-balance RMS equals
    the core's (1e-9: the same code on the same curve) and differs from the uncorrected
    one; the status reports C_β in µm."""
    from gear_twin.config.loader import config_with
    from gear_twin.core.flank.modification import Modification
    from gear_twin.core.pair import GearPair

    s1 = cfg.scheme('scheme1')
    mod = Modification(s1.a, s1.b, from_um(20.0))
    p = DynamicsPlant(cfg)
    p.set_model(ModelSettings(steps_per_mesh=S))
    p.set_modification('', s1.a, s1.b, from_um(20.0))
    p.set_operating_point(200.0, 5000.0)
    p.apply()
    assert p.modification() == ('custom', mod)
    pair = GearPair(cfg)
    ref = p.model.rms_accel(pair.tvms(mod).stiffness(200.0), 200.0, 5000.0)
    plain = p.model.rms_accel(pair.tvms(Modification(s1.a, s1.b)).stiffness(200.0), 200.0,
                              5000.0)
    assert p.rms_hb == pytest.approx(ref, rel=1e-9)
    assert abs(ref - plain) > 1e-3 * plain
    assert to_um(p.mod.lead_slope) == pytest.approx(20.0, rel=1e-12)
    named = config_with(cfg, {'schemes': [{'name': 'scheme1', 'a': s1.a, 'b': s1.b,
                                           'lead_slope_um': 20.0}]})
    q = DynamicsPlant(named)
    q.set_modification('scheme1')
    assert q.modification() == ('scheme1', mod)
