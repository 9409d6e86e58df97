"""``motor_torque``: the rig's drive motor and brake (set-points, ramps, programme, ripple).

Publishes ``/rig/drive`` (sensor_msgs/JointState, names ``['input', 'output']``):
velocity = [pinion, gear] (rad/s), effort = [drive torque on the pinion, brake torque on
the gear shaft] (N·m), stamped with the node's clock (simulated time with
``use_sim_time``). The brake holds the balanced torque T2 = i12 · T1 (lossless pair).

Set-points come from the parameters ``torque_Nm`` / ``speed_rpm`` (changing them publishes
at once) or from a load programme (``program_*`` arrays: ramp to each (torque, speed) and
dwell there; ``~/start_program`` restarts it). Ramps: ``torque_ramp_Nm_per_s``,
``speed_ramp_rpm_per_s`` (0: steps). Optional torque ripple: amplitude
``ripple_amplitude_Nm`` at ``ripple_order`` per pinion revolution, on the published drive
torque, which gear_dynamics takes as its torque (``drive_source: topic``): a quasi-static
ripple at the drive rate; the brake torque stays ripple-free (docs/ros-graph.md).

The ramps, the programme and the ripple are :class:`gear_twin.core.rig.drive.DriveProgram`.

Run: ``ros2 run gear_twin motor_torque --ros-args --params-file config/twin_params.yaml``.
"""
from __future__ import annotations

import sys
from collections import Counter

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from gear_twin.config import load_config
from gear_twin.core.rig import DriveProgram
from gear_twin.io import topics as T
from gear_twin.nodes.diagnostics import DiagnosticsPublisher
from gear_twin.nodes.names import node_kwargs
from gear_twin.nodes.params import (
    array_param,
    bool_param,
    check_array_range,
    float_param,
    result,
    str_param,
    validate_startup,
)
from gear_twin.nodes.qos import status_qos
from gear_twin.nodes.spin import spin_main

#: tachometer range of the paper's rig (Section 3.1): 8500 rpm, 2000 N·m full scale
MAX_SPEED_RPM = 8500.0
MAX_TORQUE_NM = 2000.0


class MotorTorque(Node):
    """DriveProgram motor + brake of the test rig."""

    def __init__(self, **kwargs) -> None:
        super().__init__('motor_torque', **node_kwargs(kwargs))
        str_param(self, 'config_file', '', 'gear_twin config YAML (empty: the embedded '
                    'default) - gives the gear ratio', read_only=True)
        float_param(self, 'gear_ratio', 0.0, 0.0, 100.0,
                      'i12 = z2/z1 for the gear speed and brake torque (0: from the config)')
        float_param(self, 'torque_Nm', 100.0, 0.0, MAX_TORQUE_NM,
                      'drive torque set-point on the pinion (N m)')
        float_param(self, 'speed_rpm', 5000.0, 0.0, MAX_SPEED_RPM,
                      'pinion speed set-point (rpm)')
        float_param(self, 'torque_ramp_Nm_per_s', 0.0, 0.0, 1e7,
                      'torque ramp rate in simulated time (0: step change)')
        float_param(self, 'speed_ramp_rpm_per_s', 0.0, 0.0, 1e8,
                      'speed ramp rate in simulated time (0: step change)')
        array_param(self, 'program_torques_Nm', [], 'double',
                      'load programme: torque of each step (N m); empty: no programme',
                      constraints=f'each in [0, {MAX_TORQUE_NM:g}]')
        array_param(self, 'program_speeds_rpm', [], 'double',
                      'load programme: speed of each step (rpm), same length',
                      constraints=f'each in [0, {MAX_SPEED_RPM:g}]')
        array_param(self, 'program_dwell_s', [], 'double',
                      'load programme: dwell of each step after its ramp (s, simulated)',
                      constraints='each in [0, 1e6]')
        bool_param(self, 'program_loop', False, 'repeat the programme')
        float_param(self, 'ripple_order', 0.0, 0.0, 1000.0,
                      'torque ripple order per pinion revolution (0: none)')
        float_param(self, 'ripple_amplitude_Nm', 0.0, 0.0, 500.0,
                      'torque ripple amplitude (N m)')
        float_param(self, 'publish_rate_hz', 100.0, 0.1, 1e5,
                      'drive state rate in simulated time (Hz)')
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._applied)
        validate_startup(self, self._validate)

        ratio = self.get_parameter('gear_ratio').value
        if not ratio:
            cfg = load_config(self.get_parameter('config_file').value or None)
            ratio = cfg.pair.teeth[1] / cfg.pair.teeth[0]
        self.gear_ratio = float(ratio)
        self.published: Counter[str] = Counter()
        self.drive = DriveProgram(self.gear_ratio, float(self.get_parameter('torque_Nm').value),
                           float(self.get_parameter('speed_rpm').value))
        self._last_ns: int | None = None

        self.pub = self.create_publisher(JointState, T.relative(T.DRIVE), status_qos(1000))
        self._msg = JointState()
        self._msg.header.frame_id = T.FRAME_ID
        self._msg.name = list(T.DRIVE_NAMES)
        self.diagnostics = DiagnosticsPublisher(self)
        self.timer = self.create_timer(1.0 / self.get_parameter('publish_rate_hz').value,
                                       self._tick)
        self.create_service(Trigger, '~/start_program', self._on_start_program)
        self._load_program()
        self.publish_state()

    # ------------------------------------------------------------------ parameters
    def _validate(self, params):
        p = {q.name: q.value for q in params}
        for name, hi in (('program_torques_Nm', MAX_TORQUE_NM),
                         ('program_speeds_rpm', MAX_SPEED_RPM),
                         ('program_dwell_s', 1e6)):
            if name in p:
                reason = check_array_range(name, p[name], 0.0, hi)
                if reason:
                    return result(reason)
        lengths = {n: len(p.get(n, self.get_parameter(n).value) or [])
                   for n in ('program_torques_Nm', 'program_speeds_rpm', 'program_dwell_s')}
        if len(set(lengths.values())) > 1:
            return result('program_torques_Nm, program_speeds_rpm and program_dwell_s '
                            f'must have the same length, got {lengths}')
        return result(None)

    def _applied(self, params) -> None:
        names = {q.name for q in params}
        if names & {'program_torques_Nm', 'program_speeds_rpm', 'program_dwell_s'}:
            self._load_program()
        if names & {'publish_rate_hz'}:
            self.timer.cancel()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(
                1.0 / self.get_parameter('publish_rate_hz').value, self._tick)
        if names & {'torque_Nm', 'speed_rpm'} and not self.drive.programme:
            if not self.get_parameter('torque_ramp_Nm_per_s').value:
                self.drive.torque_Nm = float(self.get_parameter('torque_Nm').value)
            if not self.get_parameter('speed_ramp_rpm_per_s').value:
                self.drive.speed_rpm = float(self.get_parameter('speed_rpm').value)
            self.publish_state()

    def _load_program(self) -> None:
        self.drive.load_programme(self.get_parameter('program_torques_Nm').value or [],
                                  self.get_parameter('program_speeds_rpm').value or [],
                                  self.get_parameter('program_dwell_s').value or [])

    def _on_start_program(self, request, response):
        del request
        self._load_program()
        n = len(self.drive.programme)
        response.success = bool(n)
        response.message = (f'programme of {n} steps started'
                            if n else 'no programme set (program_* parameters)')
        return response

    # ------------------------------------------------------------------ behaviour
    @property
    def program_done(self) -> bool:
        """True when the load programme has run its last step (or there is none)."""
        return self.drive.programme_done

    def targets(self) -> tuple[float, float]:
        """Current (torque N·m, speed rpm) target: programme step or parameters."""
        return self.drive.targets(self._set_point())

    def _set_point(self) -> tuple[float, float]:
        return (float(self.get_parameter('torque_Nm').value),
                float(self.get_parameter('speed_rpm').value))

    def _tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        dt = 0.0 if self._last_ns is None else max(0.0, (now - self._last_ns) * 1e-9)
        self._last_ns = now
        p = self.get_parameter
        self.drive.advance(now * 1e-9, dt, self._set_point(),
                           torque_ramp=p('torque_ramp_Nm_per_s').value,
                           speed_ramp=p('speed_ramp_rpm_per_s').value,
                           loop=bool(p('program_loop').value))
        self.publish_state()

    def publish_state(self) -> None:
        """Publish the drive state now."""
        m = self._msg
        m.header.stamp = self.get_clock().now().to_msg()
        m.velocity = self.drive.velocities()
        m.effort = self.drive.efforts(self.get_parameter('ripple_amplitude_Nm').value,
                                      self.get_parameter('ripple_order').value)
        self.pub.publish(m)
        self.published[T.DRIVE] += 1


def main(args=None) -> None:
    sys.exit(spin_main(MotorTorque, args, prog='motor_torque'))


if __name__ == '__main__':
    main()
