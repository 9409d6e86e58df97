"""``gear_dynamics``: the simulated gear pair — owner of ``/clock``.

Integrates the 12-DOF model (:class:`gear_twin.core.dynamics.stepper.TimeStepper`: fixed steps of
1/``steps_per_mesh`` of a mesh cycle, exact transition matrices) with the TVMS of the
current modification and load (:mod:`gear_twin.core.contact.tvms` through
:class:`gear_twin.core.optimize.objective.TvmsProvider`: LTCA at the three fit loads, Eq. 23). The
operating point follows ``/rig/drive`` (``drive_source: topic``; the torque and speed
set-points of motor_torque) or the ``torque_Nm`` / ``speed_rpm`` parameters.

Per step it publishes, stamped with the simulated time of the step's end:

* ``/rig/gratings`` — the two circular-grating readings (RPN 886 model,
  :mod:`gear_twin.core.rig.grating`: 90 000 lines, interpolation, ±accuracy systematic error,
  noise; seedable, each part switchable by parameters);
* ``/rig/truth`` — true pinion / gear angles (rad), LOA displacement y (m); velocities
  (rad/s: the imposed rigid speeds; m/s: ẏ); effort [0, 0, mesh force N];
* ``/rig/loa_accel`` — AccelStamped, ``accel.linear.x`` = ÿ (m/s², Eq. 35's Ÿ);

then ``/clock`` (once per batch of steps), and per ``status_every_mesh`` mesh periods
``/rig/dynamics/status`` (RMS acceleration of those periods, the harmonic-balance value
of the current operating point, load, speed, scheme, counts, flow state).

Modification (``scheme`` or ``modification_a`` / ``modification_b``) and model parameters
(``mesh_damping_ratio``, ``helix_projection``, ``steps_per_mesh``, ``substeps``) are ROS
parameters; changing them rebuilds the TVMS (cached per modification) or the model before
the next step. The state carries on continuously through torque / speed / TVMS changes
(a physical transient); a model rebuild restarts the vibration at the new periodic state
(time and angles continue). Time advances as fast as the flow control lets it
(``real_time_factor`` 0) or paced at ``real_time_factor`` × wall time.
"""
from __future__ import annotations

import math
import sys
import time
from collections import Counter, OrderedDict

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from gear_twin.config.loader import config_with, load_config
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.stepper import TimeStepper
from gear_twin.core.flank.modification import A_MAX, Modification
from gear_twin.core.flank.physical import max_b
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.optimize.objective import TvmsProvider
from gear_twin.core.pair import GearPair
from gear_twin.core.rig.grating import GratingPair, GratingSpec
from gear_twin.errors import GearTwinError
from gear_twin.io import topics as T
from gear_twin.nodes.diagnostics import diagnostic
from gear_twin.nodes.flow import declare_flow_params, make_gate
from gear_twin.nodes.params import (
    bool_param,
    check_choice,
    float_param,
    int_param,
    result,
    str_param,
    validate_startup,
)
from gear_twin.nodes.qos import (
    clock_qos,
    sample_qos,
    status_qos,
    steady_clock,
    to_stamp,
)
from gear_twin.nodes.spin import spin_main

STATUS_NAME = 'gear_dynamics: mesh period'
STATE_NAME = 'gear_dynamics: state'
#: parameters whose change rebuilds the dynamic model (and restarts the stepper)
MODEL_PARAMS = {'mesh_damping_ratio', 'helix_projection', 'steps_per_mesh', 'substeps',
                'config_file'}
MOD_PARAMS = {'scheme', 'modification_a', 'modification_b'}
GRATING_PARAMS = {'grating_error', 'grating_noise', 'grating_quantise',
                  'grating_accuracy_arcsec', 'grating_noise_arcsec', 'grating_lines',
                  'grating_interpolation', 'grating_seed'}
#: descriptor bound of modification_b; the geometry's own limit (max_b) is checked too
B_LIMIT = 1.0
MIN_TORQUE_NM = 0.1
MIN_SPEED_RPM = 0.01
#: on a stop, wall s the per-step publishers are still waited for (acknowledgments of
#: readers that are not flow consumers) after the flow consumers confirmed the tail
ACK_GRACE_S = 1.0


class GearDynamics(Node):
    """The twin's gear pair: dynamics, gratings, clock."""

    def __init__(self, **kwargs) -> None:
        super().__init__('gear_dynamics', **kwargs)

        str_param(self, 'config_file', '', 'gear_twin config YAML (empty: the embedded '
                    'default): pair, supports, damping, grating defaults')
        cfg = load_config(self.get_parameter('config_file').value or None)
        str_param(self, 'scheme', cfg.lte_experiment.scheme,
                    'named modification of the config (scheme1..4, unmodified); empty: '
                    'use modification_a / modification_b')
        float_param(self, 'modification_a', 0.0, 0.0, A_MAX,
                      'profile modification coefficient a (1/mm, Eq. 24), when scheme is empty')
        float_param(self, 'modification_b', 0.0, 0.0, B_LIMIT,
                      'axial modification coefficient b (1/unit of '
                      'modification.axial_length_unit, Eq. 27), when scheme is empty; the '
                      'geometry admits less (gear_twin.core.flank.physical.max_b)')
        int_param(self, 'steps_per_mesh', 48, 8, 1024, 'integration steps per mesh cycle')
        int_param(self, 'substeps', 0, 0, 64,
                    'Magnus substeps per step (0: automatic from the highest natural frequency)')
        float_param(self, 'mesh_damping_ratio', cfg.dynamics.mesh_damping_ratio, 0.0, 1.0,
                      'mesh damping ratio xi of Eq. 17')
        str_param(self, 'helix_projection', cfg.dynamics.helix_projection,
                    'helix angle of the mesh projection (Eq. 13)',
                    choices=('base', 'reference'))
        str_param(self, 'drive_source', 'topic',
                    'operating point from /rig/drive (topic) or from torque_Nm / speed_rpm',
                    choices=('topic', 'parameters'))
        float_param(self, 'torque_Nm', cfg.lte_experiment.torque, MIN_TORQUE_NM, 2000.0,
                      'pinion torque when drive_source is parameters (N m)')
        float_param(self, 'speed_rpm', cfg.lte_experiment.speed_rpm, MIN_SPEED_RPM, 8500.0,
                      'pinion speed when drive_source is parameters (rpm)')
        str_param(self, 'initial', 'periodic', 'initial state: the periodic steady state '
                    'or static equilibrium', choices=('periodic', 'static'), read_only=True)
        bool_param(self, 'transient', True,
                     'on a change of load, speed or modification carry the state on (the '
                     'physical transient); false: restart at the new periodic state')
        float_param(self, 'tvms_torque_step_Nm', 0.0, 0.0, 1000.0,
                      'new TVMS curve only when the torque moved this much (0: always)')
        g = cfg.grating
        bool_param(self, 'grating_error', True, 'add the gratings\' systematic error')
        bool_param(self, 'grating_noise', True, 'add the gratings\' position noise')
        bool_param(self, 'grating_quantise', True, 'quantise to the interpolation step')
        float_param(self, 'grating_accuracy_arcsec', g.accuracy_arcsec, 0.0, 100.0,
                      '+- system accuracy of each grating (arcsec)')
        float_param(self, 'grating_noise_arcsec', g.noise_arcsec, 0.0, 10.0,
                      'position noise, 1 sigma (arcsec)')
        int_param(self, 'grating_lines', g.lines, 1, 10_000_000, 'lines per revolution')
        int_param(self, 'grating_interpolation', g.interpolation, 1, 1_000_000,
                    'interpolation steps per signal period')
        int_param(self, 'grating_seed', g.seed, 0, 2**31 - 1, 'seed of the grating errors')
        int_param(self, 'batch_steps', 256, 1, 100_000, 'most steps per timer tick')
        float_param(self, 'real_time_factor', 0.0, 0.0, 1e9,
                      'simulated / wall time (0: as fast as the flow control allows)')
        float_param(self, 'duration_s', 0.0, 0.0, 1e9,
                      'stop after this simulated time (0: run until shut down)')
        int_param(self, 'status_every_mesh', 1, 1, 1_000_000,
                    'mesh periods per /rig/dynamics/status message')
        bool_param(self, 'paused', False, 'hold the simulation (time stops)')
        float_param(self, 'hold_at_s', 0.0, 0.0, 1e9,
                      'hold when the simulated time reaches this (0: no hold); the optimizer '
                      'sets it to the end of a collection window')
        bool_param(self, 'publish_truth', True, 'publish /rig/truth and /rig/loa_accel')
        declare_flow_params(self, ['recorder', 'lte_estimator'])
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._applied)
        self.cfg = cfg
        self.geo = None
        validate_startup(self, self._validate)

        self.published: Counter[str] = Counter()
        qs = sample_qos()
        self.pub_clock = self.create_publisher(Clock, T.CLOCK, clock_qos())
        self.pub_gratings = self.create_publisher(JointState, T.GRATINGS, qs)
        self.pub_truth = self.create_publisher(JointState, T.TRUTH, qs)
        self.pub_accel = self.create_publisher(AccelStamped, T.LOA_ACCEL, qs)
        self.pub_status = self.create_publisher(DiagnosticArray, T.DYNAMICS_STATUS,
                                                status_qos())
        self.gate = make_gate(self)
        self.drive: tuple[float, float] | None = None
        self.create_subscription(JointState, T.DRIVE, self._on_drive, status_qos())

        self._tvms_cache: OrderedDict = OrderedDict()
        self.tvms_builds = 0
        self.model_builds = 0
        self.op_id = 0
        self.stepper = None
        self.finished = False
        self._t_off = 0.0
        self._p_off = 0.0
        self._last_t = 0.0
        self._last_stamp: int | None = None   # ns of the newest published step
        self._wall0: float | None = None
        self._sim0 = 0.0
        self.wall_stepping = 0.0
        self.wall_building = 0.0       # wall s spent applying changes (TVMS, transitions)
        self._dirty_model = True
        self._dirty_mod = True
        self._dirty_grating = True
        self._dirty_op = False
        self._held_for: float | None = None
        self.scheme_name = ''
        self.mod = None
        self._started = False
        self._build()
        self._msgs()
        self.timer = self.create_timer(0.001, self._tick, clock=steady_clock())
        self.pub_clock.publish(Clock(clock=to_stamp(0)))
        self.published[T.CLOCK] += 1

    # ------------------------------------------------------------------ parameters
    def _validate(self, params):
        p = {q.name: q.value for q in params}
        if 'scheme' in p and p['scheme']:
            try:
                self.cfg.scheme(p['scheme'])
            except GearTwinError as exc:
                return result(f'parameter scheme: {exc}')
        if 'config_file' in p:
            try:
                load_config(p['config_file'] or None)
            except GearTwinError as exc:
                return result(f'parameter config_file: {exc}')
        for name in ('helix_projection', 'drive_source'):
            if name in p:
                choices = ('base', 'reference') if name == 'helix_projection' else \
                    ('topic', 'parameters')
                reason = check_choice(name, p[name], choices)
                if reason:
                    return result(reason)
        if p.keys() & {'modification_a', 'modification_b'}:
            a = p.get('modification_a', self.get_parameter('modification_a').value)
            b = p.get('modification_b', self.get_parameter('modification_b').value)
            try:
                Modification(float(a), float(b))
                if self.geo is None:
                    self.geo = GearGeometry.from_config(self.cfg)
                bmax = max_b(self.geo, self.cfg.modification)
            except GearTwinError as exc:
                return result(f'modification (a={a!r}, b={b!r}): {exc}')
            if b > bmax:
                return result(f'parameter modification_b = {b!r}: this geometry admits '
                                f'b <= {bmax:.6g} (1/{self.cfg.modification.axial_length_unit})')
        return result(None)

    def _applied(self, params) -> None:
        names = {q.name for q in params}
        if names & MODEL_PARAMS:
            self._dirty_model = True
        if names & MOD_PARAMS:
            self._dirty_mod = True
        if names & GRATING_PARAMS:
            self._dirty_grating = True
        if names & {'torque_Nm', 'speed_rpm', 'drive_source'}:
            self._dirty_op = True
        if 'real_time_factor' in names:
            self._wall0 = None
        if 'hold_at_s' in names:
            self._held_for = None

    def _param(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ building
    def modification(self):
        """(name, Modification) in effect: the scheme, or the a / b parameters."""
        name = self._param('scheme')
        if name:
            s = self.cfg.scheme(name)
            return name, Modification(s.a, s.b)
        return 'custom', Modification(float(self._param('modification_a')),
                                      float(self._param('modification_b')))

    def operating_point(self) -> tuple[float, float]:
        """(torque N·m, speed rpm) to simulate now (drive topic or parameters)."""
        if self._param('drive_source') == 'topic' and self.drive is not None:
            tq, sp = self.drive
        else:
            tq, sp = self._param('torque_Nm'), self._param('speed_rpm')
        return max(float(tq), MIN_TORQUE_NM), max(float(sp), MIN_SPEED_RPM)

    def _build(self) -> None:
        """Apply pending model / modification / grating / operating-point changes."""

        rebuild = self._dirty_model
        if rebuild:
            cfg = load_config(self._param('config_file') or None)
            cfg = config_with(cfg, {'dynamics': {
                'mesh_damping_ratio': float(self._param('mesh_damping_ratio')),
                'helix_projection': self._param('helix_projection')}})
            geo = GearGeometry.from_config(cfg)
            same_geo = getattr(self, 'geo', None) is not None and \
                cfg.raw.get('gear_pair') == self.cfg.raw.get('gear_pair') and \
                cfg.raw.get('ltca') == self.cfg.raw.get('ltca')
            self.cfg, self.geo = cfg, geo
            self.model = DynamicModel(cfg, geo)
            if not same_geo or not hasattr(self, 'provider'):
                self.provider = TvmsProvider(GearPair(cfg, geo))
                self._tvms_cache.clear()
            self.model_builds += 1
            self._dirty_mod = True
        mod_changed = False
        if self._dirty_mod:
            name, mod = self.modification()
            mod_changed = rebuild or getattr(self, 'mod', None) is None or \
                (name, mod.a, mod.b) != (self.scheme_name, self.mod.a, self.mod.b)
        if mod_changed:
            self.scheme_name, self.mod = name, mod
            key = (self.mod.a, self.mod.b)
            tv = self._tvms_cache.get(key)
            if tv is None:
                t0 = time.monotonic()
                tv = self.provider.tvms_model(self.mod)
                self.tvms_builds += 1
                self.get_logger().info(
                    f'TVMS of {self.scheme_name} (a={self.mod.a:.5g}, b={self.mod.b:.5g}) '
                    f'built in {time.monotonic() - t0:.2f} s')
                self._tvms_cache[key] = tv
                if len(self._tvms_cache) > 16:
                    self._tvms_cache.popitem(last=False)
            self.tvms = tv
            self._curve_torque = None
        if self._dirty_grating:
            spec = GratingSpec(
                lines=int(self._param('grating_lines')),
                interpolation=int(self._param('grating_interpolation')),
                accuracy_arcsec=float(self._param('grating_accuracy_arcsec')),
                error_harmonics=tuple(self.cfg.grating.error_harmonics),
                noise_arcsec=float(self._param('grating_noise_arcsec')),
                seed=int(self._param('grating_seed')),
                systematic=bool(self._param('grating_error')),
                noise=bool(self._param('grating_noise')),
                quantise=bool(self._param('grating_quantise')))
            self.gratings = GratingPair(spec)
        torque, speed = self.operating_point()
        step = float(self._param('tvms_torque_step_Nm'))
        curve_changed = self._curve_torque is None or abs(torque - self._curve_torque) > step \
            or (step == 0.0 and torque != self._curve_torque)
        if curve_changed:
            self._curve_torque = torque
            self.curve = self.tvms.stiffness(torque)
        if self.stepper is None:
            changed = True
        else:
            changed = curve_changed or torque != self.stepper.torque_Nm or \
                speed != self.stepper.speed_rpm
        restart = rebuild or self.stepper is None or \
            (changed and not self._param('transient'))
        if restart:
            if self.stepper is not None:
                self._t_off = self._last_t
                self._p_off += 2 * math.pi * self.stepper.count / \
                    (self.model.z1 * self.stepper.steps_per_mesh)
            sub = int(self._param('substeps')) or None
            initial = self._param('initial') if self.stepper is None else 'periodic'
            self.stepper = TimeStepper(self.model, self.curve, torque, speed,
                                       steps_per_mesh=int(self._param('steps_per_mesh')),
                                       substeps=sub, initial=initial)
        elif changed:
            self.stepper.set_operating_point(torque, speed,
                                             self.curve if curve_changed else None)
        if changed or mod_changed:
            # a new operating point (load, speed, modification or model): a new op_id;
            # a parameter update that changes nothing in effect keeps it
            self.op_id += 1
            self.rms_hb = self.model.rms_accel(self.curve, torque, speed)
            ss = self.model.steady_state(self.curve, torque, speed,
                                         points=self.stepper.steps_per_mesh)
            self.rms_hb_sampled = ss.rms_discrete()
            self.lte_ptp_quasistatic_arcsec = float(
                (ss.static_deflection_m.max() - ss.static_deflection_m.min())
                / (self.geo.base_radius[1] * math.cos(self.model.beta))
                / (math.pi / 648000.0))
            self._reset_period()
        self._dirty_model = self._dirty_mod = self._dirty_grating = False
        self._dirty_op = False

    def _reset_period(self) -> None:
        self._acc_sum = 0.0
        self._acc_n = 0
        self._periods = 0
        self._period_start = self._last_t
        self.period_index = 0

    def _msgs(self) -> None:
        self._mg = JointState()
        self._mg.header.frame_id = T.FRAME_ID
        self._mg.name = list(T.GRATING_NAMES)
        self._mt = JointState()
        self._mt.header.frame_id = T.FRAME_ID
        self._mt.name = list(T.TRUTH_NAMES)
        self._ma = AccelStamped()
        self._ma.header.frame_id = T.FRAME_ID

    # ------------------------------------------------------------------ inputs
    def _on_drive(self, msg: JointState) -> None:
        if len(msg.effort) < 1 or len(msg.velocity) < 1:
            return
        tq = float(msg.effort[0])
        sp = float(msg.velocity[0]) * 30.0 / math.pi
        if not (math.isfinite(tq) and math.isfinite(sp)):
            return
        new = (tq, sp)
        if new != self.drive:
            self.drive = new
            self._dirty_op = True

    # ------------------------------------------------------------------ stepping
    def waiting_for(self) -> str:
        """Why the simulation does not advance now ('' if it does)."""
        if self.finished:
            return 'finished'
        if self._param('paused'):
            return 'paused'
        if self._param('drive_source') == 'topic' and self.drive is None:
            return 'drive'
        if not self.gate.ready():
            return 'flow consumers'
        return ''

    def _tick(self) -> None:
        if self.waiting_for():
            return
        if self._dirty_model or self._dirty_mod or self._dirty_grating or \
                getattr(self, '_dirty_op', False):
            try:
                t_b = time.perf_counter()
                self._build()
                self.wall_building += time.perf_counter() - t_b
            except GearTwinError as exc:
                self.get_logger().error(f'cannot rebuild the model: {exc}')
                self._dirty_model = self._dirty_mod = self._dirty_op = False
                return
        if not self._started:
            self._started = True
            self._continue_time()
        n = min(int(self._param('batch_steps')), self.gate.allowance())
        dt = self.stepper._dt
        rtf = float(self._param('real_time_factor'))
        now = time.monotonic()
        if rtf > 0:
            if self._wall0 is None:
                self._wall0, self._sim0 = now, self._last_t
            allowed = self._sim0 + rtf * (now - self._wall0)
            n = min(n, int((allowed - self._last_t) / dt))
        hold = float(self._param('hold_at_s'))
        if hold > 0:
            # run to the first mesh-period boundary at or after hold_at_s, then hold
            S, c = self.stepper.steps_per_mesh, self.stepper.count
            m = max(0, math.ceil((hold - self._last_t) / dt - 0.5))
            k = m + (-(c + m)) % S
            if k == 0:
                if self._held_for != hold:
                    self._held_for = hold
                    self._publish_state('held', hold)
                return
            n = min(n, k)
        dur = float(self._param('duration_s'))
        if dur > 0:
            left = int(math.floor((dur - self._last_t) / dt + 1e-9))
            if left <= 0:
                self.finished = True
                self.get_logger().info(f'duration {dur:g} s reached')
                return
            n = min(n, left)
        if n <= 0:
            return
        t0 = time.perf_counter()
        self._step(n)
        self.wall_stepping += time.perf_counter() - t0

    def drain(self, executor, timeout_s: float | None = None) -> bool:
        """Stop stepping, then wait until the tail of every per-step topic is delivered -
        called by the node's main on SIGINT / SIGTERM, so a stopped simulation loses
        nothing in flight.

        Delivered means that every active flow consumer has reported on /rig/flow the
        stamp of the last step published (the recorder reports the oldest of the newest
        stamps of all its sample topics, so /rig/gratings, /rig/truth and /rig/loa_accel
        must all have arrived). The per-step publishers stay alive meanwhile: a sample
        lost on the transport is repaired only on the writer's next heartbeat, seconds
        later on a loaded machine, with everything behind it held back in order. Then
        their acknowledgments (``wait_for_all_acked``) are waited for at most
        ``ACK_GRACE_S`` more (without flow consumers they are the criterion). At most
        ``timeout_s`` wall seconds in all (default: ``flow_timeout_s``); on giving up a
        warning names the consumers, how many samples each lacks, and the published
        counts. Returns True when the tail was delivered."""

        self.finished = True
        if timeout_s is None:
            timeout_s = float(self._param('flow_timeout_s'))
        t0 = time.monotonic()
        end = t0 + timeout_s
        last = self._last_stamp
        gate = self.gate
        per_step = [(T.GRATINGS, self.pub_gratings), (T.TRUTH, self.pub_truth),
                    (T.LOA_ACCEL, self.pub_accel)]
        unacked = {topic: pub for topic, pub in per_step if self.published[topic]}
        poll = Duration(nanoseconds=1_000_000)

        def behind() -> dict[str, int]:
            """Active consumers that have not confirmed ``last``: samples they lack."""
            return gate.unconfirmed(last)

        t_conf = t_ack = None
        while True:
            for topic in list(unacked):
                if unacked[topic].wait_for_all_acked(poll):
                    del unacked[topic]
            lacking = behind()
            now = time.monotonic()
            if not lacking and t_conf is None:
                t_conf = now
            if not unacked and t_ack is None:
                t_ack = now
            if not lacking and (not unacked or (gate.consumers and
                                                now - t_conf >= ACK_GRACE_S)):
                break
            if now >= end:
                break
            executor.spin_once(timeout_sec=0.01)
        for pub in (self.pub_status, self.pub_clock):   # briefly: not per-step samples
            pub.wait_for_all_acked(Duration(seconds=max(0.01, min(0.2, end - time.monotonic()))))
        waited = time.monotonic() - t0
        counts = ', '.join(f'{t} {self.published[t]}' for t, _ in per_step)
        tail = f'the tail up to {(last or 0) * 1e-9:.6f} s'
        if lacking:
            parts = [f'{c} lacks {n} samples (confirmed up to '
                     f'{max(gate.progress.get(c, -1), 0) * 1e-9:.6f} s)'
                     for c, n in lacking.items()]
            if unacked:
                parts.append('not acknowledged by every reader: ' + ', '.join(unacked))
            self.get_logger().warning(
                f'stopping: gave up after {waited:.2f} s (flow_timeout_s) waiting for '
                f'{tail} to be delivered: {"; ".join(parts)}; published {counts}')
            return False
        if unacked and not gate.consumers:
            self.get_logger().warning(
                f'stopping: gave up after {waited:.2f} s (flow_timeout_s): {tail} not '
                f'acknowledged by every reader of {", ".join(unacked)}; published {counts}')
            return False
        dropped = f' (not waited for: {", ".join(sorted(gate.dropped))})' if gate.dropped \
            else ''
        acked = f'acknowledged by every reader in {t_ack - t0:.2f} s' if not unacked else (
            f'acknowledgments of {", ".join(unacked)} still pending after {waited:.2f} s '
            f'(a reader acknowledges on the writer\'s next heartbeat)')
        confirmed = f'confirmed by the flow consumers in {t_conf - t0:.2f} s{dropped}' \
            if gate.consumers else 'no flow consumers'
        self.get_logger().info(f'stopped: {tail} delivered: {confirmed}, {acked}; '
                               f'published {counts}')
        return True

    def _continue_time(self) -> None:
        """A gear_dynamics (re)started into a running graph continues its simulated time
        after the newest sample the flow consumers report (their transient-local
        /rig/flow reports), so /clock and every stamp stay monotonic for them."""
        newest = max(self.gate.progress.values(), default=0)
        if newest > 0 and self._last_t == 0.0:
            self._t_off = self._last_t = newest * 1e-9
            self._reset_period()
            self.get_logger().info(f'continuing the simulated time of the graph at '
                                   f'{self._t_off:.6f} s')

    def _step(self, n: int) -> None:
        st = self.stepper
        out = st.advance(n)
        t = out['time_s'] + self._t_off
        rigid_off = self._p_off
        p1 = out['pinion_angle_rad'] + rigid_off
        p2 = out['gear_angle_rad'] + rigid_off / self.model.ratio
        m1, m2 = self.gratings.measure(p1, p2)
        y, yd = out['loa_disp_m'], out['loa_vel_m_s']
        acc, force = out['loa_accel_m_s2'], out['mesh_force_N']
        w1 = st.speed_rpm * math.pi / 30.0
        w2 = w1 / self.model.ratio
        stamps = [int(round(x * 1e9)) for x in t.tolist()]
        truth = bool(self._param('publish_truth'))
        mg, mt, ma = self._mg, self._mt, self._ma
        S = st.steps_per_mesh
        count0 = st.count - n
        every = int(self._param('status_every_mesh'))
        m1l, m2l, p1l, p2l = m1.tolist(), m2.tolist(), p1.tolist(), p2.tolist()
        yl, ydl, al, fl = y.tolist(), yd.tolist(), acc.tolist(), force.tolist()
        gs, ts_, as_ = mg.header.stamp, mt.header.stamp, ma.header.stamp
        lin = ma.accel.linear
        pub_g, pub_t, pub_a = self.pub_gratings.publish, self.pub_truth.publish, \
            self.pub_accel.publish
        for i in range(n):
            sec, nsec = divmod(stamps[i], 1_000_000_000)
            gs.sec = sec
            gs.nanosec = nsec
            mg.position = [m1l[i], m2l[i]]
            pub_g(mg)
            if truth:
                ts_.sec = sec
                ts_.nanosec = nsec
                mt.position = [p1l[i], p2l[i], yl[i]]
                mt.velocity = [w1, w2, ydl[i]]
                mt.effort = [0.0, 0.0, fl[i]]
                pub_t(mt)
                as_.sec = sec
                as_.nanosec = nsec
                lin.x = al[i]
                pub_a(ma)
            self._acc_sum += al[i] * al[i]
            self._acc_n += 1
            if (count0 + i + 1) % S == 0:
                self._periods += 1
                self.period_index += 1
                if self._periods >= every:
                    self._publish_status(stamps[i], t[i])
        self.published[T.GRATINGS] += n
        if truth:
            self.published[T.TRUTH] += n
            self.published[T.LOA_ACCEL] += n
        self.gate.published(stamps)
        self._last_stamp = stamps[-1]
        self._last_t = float(t[-1])
        self.pub_clock.publish(Clock(clock=to_stamp(stamps[-1])))
        self.published[T.CLOCK] += 1

    def _publish_state(self, state: str, hold_at: float) -> None:
        """A ``gear_dynamics: state`` status (``held`` at ``sim_time_s``, a mesh-period
        boundary: the optimizer's collection windows end there)."""
        vals = [('state', state), ('hold_at_s', hold_at), ('sim_time_s', self._last_t),
                ('op_id', self.op_id), ('period_index', self.period_index),
                ('published_gratings', self.published[T.GRATINGS])]
        stamp = int(round(self._last_t * 1e9))
        self.pub_status.publish(diagnostic(stamp, STATE_NAME, vals))
        self.published[T.DYNAMICS_STATUS] += 1

    def _publish_status(self, stamp_ns: int, t_end: float) -> None:
        rms = math.sqrt(self._acc_sum / self._acc_n) if self._acc_n else math.nan
        st = self.stepper
        wall = self.wall_stepping
        vals = [
            ('op_id', self.op_id), ('scheme', self.scheme_name),
            ('modification_a', self.mod.a), ('modification_b', self.mod.b),
            ('torque_Nm', st.torque_Nm), ('speed_rpm', st.speed_rpm),
            ('steps_per_mesh', st.steps_per_mesh), ('period_index', self.period_index),
            ('periods', self._periods), ('period_start_s', self._period_start),
            ('period_end_s', t_end), ('samples', self._acc_n),
            ('rms_accel_m_s2', rms), ('rms_accel_hb_m_s2', self.rms_hb),
            ('rms_accel_hb_sampled_m_s2', self.rms_hb_sampled),
            ('lte_ptp_quasistatic_arcsec', self.lte_ptp_quasistatic_arcsec),
            ('sim_time_s', t_end), ('stepping_wall_s', wall),
            ('building_wall_s', self.wall_building),
            ('tvms_builds', self.tvms_builds), ('model_builds', self.model_builds),
            ('flow_lag', self.gate.lag()), ('flow_dropped', ','.join(sorted(self.gate.dropped))),
            ('published_gratings', self.published[T.GRATINGS]),
            ('published_truth', self.published[T.TRUTH]),
            ('published_loa_accel', self.published[T.LOA_ACCEL]),
            ('published_clock', self.published[T.CLOCK]),
            ('published_status', self.published[T.DYNAMICS_STATUS] + 1),
        ]
        self.pub_status.publish(diagnostic(stamp_ns, STATUS_NAME, vals))
        self.published[T.DYNAMICS_STATUS] += 1
        self._acc_sum = 0.0
        self._acc_n = 0
        self._periods = 0
        self._period_start = t_end


def main(args=None) -> None:
    sys.exit(spin_main(GearDynamics, args, prog='gear_dynamics'))


if __name__ == '__main__':
    main()
