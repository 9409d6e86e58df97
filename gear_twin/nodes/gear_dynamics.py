"""``gear_dynamics``: the simulated gear pair — owner of ``/clock``.

The ROS side of :class:`gear_twin.core.rig.plant.DynamicsPlant` (the 12-DOF model stepped
at 1/``steps_per_mesh`` of a mesh cycle on the LTCA TVMS of the current modification and
load, the gratings, operating-point changes and restarts — see there). The operating
point follows ``/rig/drive`` (``drive_source: topic``; the torque and speed set-points of
motor_torque) or the ``torque_Nm`` / ``speed_rpm`` parameters.

Per step it publishes, stamped with the simulated time of the step's end:

* ``/rig/gratings`` — the two circular-grating readings (RPN 886 model,
  :mod:`gear_twin.core.rig.grating`: 90 000 lines, interpolation, ±accuracy systematic error,
  noise; seedable, each part switchable by parameters);
* ``/rig/truth`` — true pinion / gear angles (rad), LOA displacement y (m); velocities
  (rad/s: the model's, rigid + torsional vibration; m/s: ẏ); effort [0, 0, mesh force N];
* ``/rig/loa_accel`` — AccelStamped, ``accel.linear.x`` = ÿ (m/s², Eq. 35's Ÿ);

then ``/clock`` (once per batch), and per ``status_every_mesh`` mesh periods
``/rig/dynamics/status`` (RMS acceleration of those periods, the harmonic-balance value of
the operating point, load, speed, scheme, counts, flow state).

Modification and model parameters apply before the next step; time runs as fast as the
flow control lets it (``real_time_factor`` 0) or at ``real_time_factor`` × wall time.
``plant: drive_line``: the run-up plant instead (:mod:`gear_twin.nodes.drive_line`).
"""
from __future__ import annotations

import math
import sys
import time
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from gear_twin.config import load_config
from gear_twin.core import checked
from gear_twin.core.flank import check_coefficients
from gear_twin.core.rig import DynamicsPlant, ModelSettings, PeriodStatus
from gear_twin.errors import GearTwinError
from gear_twin.io import topics as T
from gear_twin.nodes.delivery import deliver_tail
from gear_twin.nodes.diagnostics import DiagnosticsPublisher, diagnostic
from gear_twin.nodes.drive_line import DriveLineStepping
from gear_twin.nodes.dynamics_params import (GRATING_PARAMS, MOD_PARAMS, MODEL_PARAMS,
                                             OP_PARAMS, PARAMETER_OF_FIELD,
                                             PARAMETER_OF_QUANTITY, PARAMETERS,
                                             PLANT_PARAMS, declare_dynamics_params)
from gear_twin.nodes.flow import declare_flow_params, make_gate
from gear_twin.nodes.names import node_kwargs
from gear_twin.nodes.params import (check_choices, parameter_error, request, result,
                                    validate_startup)
from gear_twin.nodes.qos import clock_qos, sample_qos, status_qos, steady_clock, to_stamp
from gear_twin.nodes.spin import spin_main
from gear_twin.units import rad_s_to_rpm

STATUS_NAME = 'gear_dynamics: mesh period'
STATE_NAME = 'gear_dynamics: state'


class GearDynamics(Node):
    """The twin's gear pair: dynamics, gratings, clock."""

    def __init__(self, **kwargs) -> None:
        super().__init__('gear_dynamics', **node_kwargs(kwargs))

        cfg = declare_dynamics_params(self)
        declare_flow_params(self, ['recorder', 'lte_estimator'])
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._applied)
        self.plant = DynamicsPlant(cfg)
        validate_startup(self, self._validate)
        self.drive_line = DriveLineStepping.create(self, cfg)   # plant: drive_line (run-up)

        self.published: Counter[str] = Counter()
        qs = sample_qos()
        self.pub_clock = self.create_publisher(Clock, T.CLOCK, clock_qos())
        self.pub_gratings = self.create_publisher(JointState, T.relative(T.GRATINGS), qs)
        self.pub_truth = self.create_publisher(JointState, T.relative(T.TRUTH), qs)
        self.pub_accel = self.create_publisher(AccelStamped, T.relative(T.LOA_ACCEL), qs)
        self.pub_status = self.create_publisher(DiagnosticArray, T.relative(T.DYNAMICS_STATUS),
                                                status_qos())
        self.gate = make_gate(self)
        self.drive: tuple[float, float] | None = None
        self.create_subscription(JointState, T.relative(T.DRIVE), self._on_drive, status_qos())

        self.finished = False
        self._last_stamp: int | None = None   # ns of the newest published step
        self._wall0: float | None = None
        self._sim0 = 0.0
        self.wall_stepping = 0.0
        self.wall_building = 0.0       # wall s spent applying changes (TVMS, transitions)
        self._held_for: float | None = None
        self._started = False
        self._request(MODEL_PARAMS | MOD_PARAMS | GRATING_PARAMS | OP_PARAMS | PLANT_PARAMS)
        self._apply()
        self._msgs()
        self.timer = self.create_timer(0.001, self._tick, clock=steady_clock())
        self.diagnostics = DiagnosticsPublisher(self)          # status on /diagnostics
        self.pub_clock.publish(Clock(clock=to_stamp(0)))
        self.published[T.CLOCK] += 1

    # ------------------------------------------------------------------ parameters
    def _validate(self, params):
        p = {q.name: q.value for q in params}
        if 'scheme' in p and p['scheme']:
            try:
                self.plant.cfg.scheme(p['scheme'])
            except GearTwinError as exc:
                return result(f'parameter scheme: {exc}')
        if 'config_file' in p:
            try:
                checked(load_config(p['config_file'] or None))
            except GearTwinError as exc:
                return result(f'parameter config_file: {exc}')
        reason = check_choices(PARAMETERS, p)
        if reason:
            return result(reason)
        if p.keys() & {'modification_a', 'modification_b'}:
            a = p.get('modification_a', self.get_parameter('modification_a').value)
            b = p.get('modification_b', self.get_parameter('modification_b').value)
            try:   # the flank's own limits, as for --a / --b and a config's schemes
                check_coefficients(self.plant.geo, self.plant.cfg.modification, a, b)
            except GearTwinError as exc:
                return result(str(parameter_error(exc, PARAMETER_OF_FIELD)))
        return result(None)

    def _applied(self, params) -> None:
        names = {q.name for q in params}
        self._request(names)
        if 'real_time_factor' in names:
            self._wall0 = None
        if 'hold_at_s' in names:
            self._held_for = None

    def _param(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ the plant
    def _request(self, names: set[str]) -> None:
        """Hand the changed parameters ``names`` to the plant (applied before the next step)."""
        plant, p = self.plant, self._param
        if names & MODEL_PARAMS:
            plant.set_model(ModelSettings(**request(PARAMETERS, 'model', p)))
        if names & MOD_PARAMS:
            plant.set_modification(**request(PARAMETERS, 'modification', p))
        if names & GRATING_PARAMS:
            plant.set_gratings(**request(PARAMETERS, 'grating', p))
        if names & OP_PARAMS:
            plant.set_operating_point(*self.operating_point())
        for field, value in request(PARAMETERS, 'plant', p).items():
            if field in names:
                setattr(plant, field, value)

    def operating_point(self) -> tuple[float, float]:
        """(torque N·m, speed rpm) to simulate now (drive topic or parameters)."""
        if self._param('drive_source') == 'topic' and self.drive is not None:
            return self.drive
        return self._param('torque_Nm'), self._param('speed_rpm')

    def _apply(self) -> None:
        """Apply the pending changes; a core error names the node's parameter."""
        try:
            applied = self.plant.apply()
        except GearTwinError as exc:   # a core error names the key: say the parameter
            err = parameter_error(exc, PARAMETER_OF_QUANTITY)
            if err is exc:
                raise
            raise err from exc
        if applied.tvms_build_s is not None:
            pl = self.plant
            self.get_logger().info(
                f'TVMS of {pl.scheme_name} (a={pl.mod.a:.5g}, b={pl.mod.b:.5g}) '
                f'built in {applied.tvms_build_s:.2f} s')

    def _msgs(self) -> None:
        self._mg = JointState(name=list(T.GRATING_NAMES))
        self._mt = JointState(name=list(T.TRUTH_NAMES))
        self._ma = AccelStamped()
        for m in (self._mg, self._mt, self._ma):
            m.header.frame_id = T.FRAME_ID

    # ------------------------------------------------------------------ inputs
    def _on_drive(self, msg: JointState) -> None:
        if len(msg.effort) < 1 or len(msg.velocity) < 1:
            return
        tq = float(msg.effort[0])
        sp = rad_s_to_rpm(float(msg.velocity[0]))
        if not (math.isfinite(tq) and math.isfinite(sp)):
            return
        new = (tq, sp)
        if new != self.drive:
            self.drive = new
            self.plant.set_operating_point(*self.operating_point())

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
        if self.waiting_for() or self.drive_line is not None:
            return None if self.waiting_for() else self.drive_line.tick()
        plant = self.plant
        if plant.pending:
            try:
                t_b = time.perf_counter()
                self._apply()
                self.wall_building += time.perf_counter() - t_b
            except GearTwinError as exc:
                self.get_logger().error(f'cannot rebuild the model: {exc}')
                return
        if not self._started:
            self._started = True
            self._continue_time()
        n = min(int(self._param('batch_steps')), self.gate.allowance())
        rtf = float(self._param('real_time_factor'))
        now = time.monotonic()
        if rtf > 0:
            if self._wall0 is None:
                self._wall0, self._sim0 = now, plant.time_s
            allowed = self._sim0 + rtf * (now - self._wall0)
            n = min(n, int((allowed - plant.time_s) / plant.dt_s))
        hold = float(self._param('hold_at_s'))
        if hold > 0:
            # run to the first mesh-period boundary at or after hold_at_s, then hold
            k = plant.steps_to_boundary(hold)
            if k == 0:
                if self._held_for != hold:
                    self._held_for = hold
                    self._publish_state('held', hold)
                return
            n = min(n, k)
        dur = float(self._param('duration_s'))
        if dur > 0:
            left = plant.steps_before(dur)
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
        nothing in flight (:func:`gear_twin.nodes.delivery.deliver_tail`; at most
        ``timeout_s`` wall seconds, default ``flow_timeout_s``). Returns True when the
        tail was delivered."""
        self.finished = True
        if timeout_s is None:
            timeout_s = float(self._param('flow_timeout_s'))
        per_step = [(T.GRATINGS, self.pub_gratings), (T.TRUTH, self.pub_truth),
                    (T.LOA_ACCEL, self.pub_accel)]
        return deliver_tail(self, executor, self.gate, self._last_stamp, per_step,
                            (self.pub_status, self.pub_clock), self.published, timeout_s)

    def _continue_time(self) -> None:
        """A gear_dynamics (re)started into a running graph continues its simulated time
        after the newest sample the flow consumers report (their transient-local
        /rig/flow reports), so /clock and every stamp stay monotonic for them."""
        newest = max(self.gate.progress.values(), default=0)
        if newest > 0 and self.plant.time_s == 0.0:
            self.plant.continue_time(newest * 1e-9)
            self.get_logger().info(f'continuing the simulated time of the graph at '
                                   f'{self.plant.time_s:.6f} s')

    def _step(self, n: int) -> None:
        out = self.plant.advance(n, int(self._param('status_every_mesh')))
        stamps = [int(round(x * 1e9)) for x in out.time_s.tolist()]
        truth = bool(self._param('publish_truth'))
        mg, mt, ma = self._mg, self._mt, self._ma
        w1, w2 = out.pinion_speed_rad_s.tolist(), out.gear_speed_rad_s.tolist()
        m1l, m2l = out.pinion_grating_rad.tolist(), out.gear_grating_rad.tolist()
        p1l, p2l = out.pinion_angle_rad.tolist(), out.gear_angle_rad.tolist()
        yl, ydl = out.loa_disp_m.tolist(), out.loa_vel_m_s.tolist()
        al, fl = out.loa_accel_m_s2.tolist(), out.mesh_force_N.tolist()
        reports = {r.index: r for r in out.periods}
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
                mt.velocity = [w1[i], w2[i], ydl[i]]
                mt.effort = [0.0, 0.0, fl[i]]
                pub_t(mt)
                as_.sec = sec
                as_.nanosec = nsec
                lin.x = al[i]
                pub_a(ma)
            if i in reports:
                self._publish_status(stamps[i], reports[i])
        self.published[T.GRATINGS] += n
        if truth:
            self.published[T.TRUTH] += n
            self.published[T.LOA_ACCEL] += n
        self.gate.published(stamps)
        self._last_stamp = stamps[-1]
        self.pub_clock.publish(Clock(clock=to_stamp(stamps[-1])))
        self.published[T.CLOCK] += 1

    def _publish_state(self, state: str, hold_at: float) -> None:
        """A ``gear_dynamics: state`` status (``held`` at ``sim_time_s``, a mesh-period
        boundary: the optimizer's collection windows end there)."""
        pl = self.plant
        vals = [('state', state), ('hold_at_s', hold_at), ('sim_time_s', pl.time_s),
                ('op_id', pl.op_id), ('period_index', pl.period_index),
                ('published_gratings', self.published[T.GRATINGS])]
        stamp = int(round(pl.time_s * 1e9))
        self.pub_status.publish(diagnostic(stamp, STATE_NAME, vals))
        self.published[T.DYNAMICS_STATUS] += 1

    def _publish_status(self, stamp_ns: int, period: PeriodStatus) -> None:
        pl = self.plant
        vals = pl.status_values(period) + [
            ('stepping_wall_s', self.wall_stepping), ('building_wall_s', self.wall_building),
            ('tvms_builds', pl.tvms_builds), ('model_builds', pl.model_builds),
            ('flow_lag', self.gate.lag()), ('flow_dropped', ','.join(sorted(self.gate.dropped))),
            ('published_gratings', self.published[T.GRATINGS]),
            ('published_truth', self.published[T.TRUTH]),
            ('published_loa_accel', self.published[T.LOA_ACCEL]),
            ('published_clock', self.published[T.CLOCK]),
            ('published_status', self.published[T.DYNAMICS_STATUS] + 1),
        ]
        self.pub_status.publish(diagnostic(stamp_ns, STATUS_NAME, vals))
        self.published[T.DYNAMICS_STATUS] += 1


def main(args=None) -> None:
    sys.exit(spin_main(GearDynamics, args, prog='gear_dynamics'))


if __name__ == '__main__':
    main()
