"""``gear_dynamics`` with ``plant: drive_line``: the run-up plant on the ROS graph.

With the read-only parameter ``plant`` = ``drive_line`` the node steps a
:class:`gear_twin.core.rig.driveline_plant.DriveLinePlant` (motor rotor, couplings,
brake, PI speed loop, motor ripple; fixed steps of 1/``drive_line.sample_rate_Hz``)
instead of the imposed-speed pair. Its inputs come from ``/rig/drive`` (motor_torque):
``velocity[0]`` is the PI's speed set-point ω_ref (rad/s, held to first order between
messages: :meth:`DriveLineStepping.set_point`), ``effort[1]`` the brake torque (N m). Per block of ``block_samples`` steps it publishes

* ``/rig/runup`` — the block (JointState: ``name`` = RUNUP_CHANNELS, ``position`` the
  n × C samples row-major, stamp = the last sample's time): gratings, true angles, the
  model's speeds, ÿ, mesh force, motor torque of every step;
* ``/rig/truth`` — the block's last sample, velocities the model's (rad/s, m/s);
* ``/clock``.

Flow control as for the per-step streams (:mod:`gear_twin.nodes.flow`), counted in
blocks: at most ``MAX_BLOCKS_AHEAD`` blocks ahead of the slowest flow consumer. At
``duration_s`` the node finishes and ``done`` completes (the run-up scenario ends).
"""
from __future__ import annotations

import array
import math

import numpy as np

from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from gear_twin.core.flank import Modification
from gear_twin.core.rig import RUNUP_CHANNELS, DriveLinePlant
from gear_twin.io import topics as T
from gear_twin.nodes.params import int_param, str_param
from gear_twin.nodes.qos import from_stamp, sample_qos, status_qos, to_stamp
from gear_twin.units import RPM, from_um

#: blocks the producer may be ahead of its slowest flow consumer
MAX_BLOCKS_AHEAD = 16


class DriveLineStepping:
    """The drive-line plant of a GearDynamics node (module docstring)."""

    @classmethod
    def create(cls, node, cfg) -> DriveLineStepping | None:
        """Declare ``plant`` / ``block_samples``; the stepping object when ``plant`` is
        ``drive_line``, else None."""
        str_param(node, 'plant', 'pair', 'pair: the imposed-speed 12-DOF pair; drive_line: '
                  'motor, couplings, brake, PI (the run-up)', choices=('pair', 'drive_line'),
                  read_only=True)
        int_param(node, 'block_samples', cfg.drive_line.block_samples, 1, 65536,
                  'steps per /rig/runup message (plant drive_line)')
        if node.get_parameter('plant').value != 'drive_line':
            return None
        return cls(node, cfg)

    def __init__(self, node, cfg) -> None:
        self.node = node
        p = node.get_parameter
        grating = dict(
            lines=int(p('grating_lines').value),
            interpolation=int(p('grating_interpolation').value),
            accuracy_arcsec=float(p('grating_accuracy_arcsec').value),
            noise_arcsec=float(p('grating_noise_arcsec').value),
            seed=int(p('grating_seed').value), systematic=bool(p('grating_error').value),
            noise=bool(p('grating_noise').value), quantise=bool(p('grating_quantise').value))
        self.plant = DriveLinePlant(cfg, p('scheme').value, float(p('torque_Nm').value),
                                    mod=None if p('scheme').value else _mod(node), **grating)
        self.block = int(p('block_samples').value)
        self.inputs: tuple[float, float] | None = None
        self._last, self._slope = (0.0, 0.0), 0.0
        self.pub = node.create_publisher(JointState, T.relative(T.RUNUP), sample_qos())
        node.create_subscription(JointState, T.relative(T.DRIVE), self._on_drive, status_qos())
        self.msg = JointState(name=list(RUNUP_CHANNELS))
        self.msg.header.frame_id = T.FRAME_ID
        self.done = Future()
        node.get_logger().info(
            f'drive-line plant: {self.plant.scheme} at {self.plant.torque_Nm:g} N m, '
            f'{1 / self.plant.dt_s:g} steps/s, {self.block} per /rig/runup block')

    def summary(self) -> dict:
        """The run's row: what was simulated (the analysis reads it from the bag)."""
        pl = self.plant
        st = pl.stepper
        return {'scenario': 'run-up', 'scheme': pl.scheme, 'modification_a': pl.mod.a,
                'modification_b': pl.mod.b, 'torque_Nm': pl.torque_Nm,
                'sample_rate_Hz': 1.0 / pl.dt_s, 'samples': st.count,
                'blocks': self.node.published[T.RUNUP], 'sim_time_s': st.time_s,
                'final_speed_rpm': st.motor_speed_rad_s / RPM}

    def _on_drive(self, msg: JointState) -> None:
        if len(msg.velocity) >= 1 and len(msg.effort) >= 2:
            w, tb = float(msg.velocity[0]), float(msg.effort[1])
            t = from_stamp(msg.header.stamp) * 1e-9
            if math.isfinite(w) and math.isfinite(tb):
                if self.inputs is not None and t > self._last[0]:
                    self._slope = (w - self._last[1]) / (t - self._last[0])
                elif self.inputs is None:
                    self._slope = 0.0
                self._last = (t, w)
                self.inputs = (w, tb)

    def set_point(self, n: int):
        """ω_ref (rad/s) at the midpoints of the next ``n`` steps: the drive's set-points
        held to first order, ω_k + (ω_k − ω_k−1)/(t_k − t_k−1) · (t − t_k) from the two
        newest /rig/drive messages (a linear ramp is reproduced exactly, whatever the
        drive's publishing rate and the /clock granularity), never below 0."""
        pl = self.plant
        t = pl.time_s + pl.dt_s * (np.arange(n) + 0.5)
        return np.maximum(self._last[1] + self._slope * (t - self._last[0]), 0.0)

    def tick(self) -> None:
        """One block if the inputs, the flow consumers and the duration allow it."""
        node, plant = self.node, self.plant
        if self.inputs is None or node.gate.lag() >= MAX_BLOCKS_AHEAD or \
                node.gate.allowance() <= 0:
            return
        n = self.block
        dur = float(node.get_parameter('duration_s').value)
        if dur > 0:
            left = int(math.floor((dur - plant.time_s) / plant.dt_s + 1e-9))
            if left <= 0:
                node.finished = True
                if not self.done.done():
                    node.get_logger().info(f'run-up: duration {dur:g} s reached')
                    self.done.set_result(True)
                return
            n = min(n, left)
        out = plant.advance(n, self.set_point(n), self.inputs[1])
        stamp = int(round(float(out['time_s'][-1]) * 1e9))
        m = self.msg
        m.header.stamp = to_stamp(stamp)
        buf = array.array('d')
        buf.frombytes(plant.block(out).tobytes())
        m.position = buf
        self.pub.publish(m)
        truth = JointState(name=list(T.TRUTH_NAMES))
        truth.header.stamp, truth.header.frame_id = m.header.stamp, T.FRAME_ID
        truth.position = [float(out[k][-1]) for k in
                          ('pinion_angle_rad', 'gear_angle_rad', 'loa_disp_m')]
        truth.velocity = [float(out[k][-1]) for k in
                          ('pinion_speed_rad_s', 'gear_speed_rad_s', 'loa_vel_m_s')]
        truth.effort = [0.0, 0.0, float(out['mesh_force_N'][-1])]
        node.pub_truth.publish(truth)
        node.pub_clock.publish(Clock(clock=to_stamp(stamp)))
        for t in (T.RUNUP, T.TRUTH, T.CLOCK):
            node.published[t] += 1
        node.gate.published([stamp])
        node._last_stamp = stamp


def _mod(node) -> Modification:
    p = node.get_parameter
    return Modification(float(p('modification_a').value), float(p('modification_b').value),
                        from_um(float(p('modification_lead_slope_um').value)))
