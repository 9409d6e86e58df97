"""The rig's drive motor and brake without ROS: set-point ramps, the load programme, ripple.

:class:`DriveProgram` is what the ``motor_torque`` node publishes on ``/rig/drive``. The pinion
torque T1 (N·m) and speed n1 (rpm) follow their targets — the set-points, or the current
step of a load programme (ramp to each (torque, speed), then dwell there) — at the ramp
rates (0: a step change). The brake holds the balanced torque of a lossless pair and the
gear turns at the kinematic speed,

    T2 = i12 T1,      ω1 = 2π n1 / 60,      ω2 = ω1 / i12,

and the pinion angle integrates the speed by the trapezoidal rule,
φ1 += ½ (ω1(t−dt) + ω1(t)) dt. An optional torque ripple of amplitude A at order k per
pinion revolution is added to the published drive torque only: T1 + A sin(k φ1) (the
brake carries the ripple-free torque).

In a run-up the programme's linear speed ramp (``speed_ramp``) is the speed set-point of
the drive-line model's PI (the drive_line node,
:class:`~gear_twin.core.rig.driveline_plant.DriveLinePlant`); the brake holds i12 T1 and
the speeds are the model's.

>>> d = DriveProgram(gear_ratio=2.0, torque_Nm=100.0, speed_rpm=600.0)
>>> d.advance(0.0, 0.5, (200.0, 600.0), torque_ramp=100.0)
>>> d.torque_Nm, round(d.pinion_angle_rad, 6)      # 50 N m in 0.5 s; 10π rad in 0.5 s
(150.0, 31.415927)
"""
from __future__ import annotations

import math
from collections.abc import Sequence

from gear_twin.units import rpm_to_rad_s


def ramp(value: float, target: float, rate: float, dt: float) -> float:
    """``value`` moved towards ``target`` by at most ``rate`` · ``dt`` (rate 0: at once)."""
    if not rate or value == target:
        return target
    step = rate * dt
    if abs(target - value) <= step:
        return target
    return value + math.copysign(step, target - value)


class DriveProgram:
    """DriveProgram motor + brake: torque / speed state, the load programme, the published values.

    ``gear_ratio`` i12 = z2/z1; ``torque_Nm`` / ``speed_rpm`` the initial state."""

    def __init__(self, gear_ratio: float, torque_Nm: float, speed_rpm: float) -> None:
        self.gear_ratio = float(gear_ratio)
        self.torque_Nm = float(torque_Nm)
        self.speed_rpm = float(speed_rpm)
        self.pinion_angle_rad = 0.0
        self.programme: list[tuple[float, float, float]] = []
        self.step = -1
        self._dwell_until: float | None = None
        self.programme_done = False

    # ------------------------------------------------------------------ programme
    def load_programme(self, torques_Nm: Sequence[float], speeds_rpm: Sequence[float],
                       dwells_s: Sequence[float]) -> None:
        """A load programme of (torque, speed, dwell) steps (empty: none); restarts it."""
        self.programme = [(float(a), float(b), float(c))
                          for a, b, c in zip(torques_Nm, speeds_rpm, dwells_s)]
        self.step = 0 if self.programme else -1
        self._dwell_until = None
        self.programme_done = not self.programme

    def targets(self, set_point: tuple[float, float]) -> tuple[float, float]:
        """(torque N·m, speed rpm) to approach: the programme step, its last step when
        done, or ``set_point`` without a programme."""
        if self.programme and 0 <= self.step < len(self.programme):
            return self.programme[self.step][:2]
        if self.programme:
            return self.programme[-1][:2]
        return float(set_point[0]), float(set_point[1])

    # ------------------------------------------------------------------ time
    def advance(self, t_s: float, dt_s: float, set_point: tuple[float, float],
                torque_ramp: float = 0.0, speed_ramp: float = 0.0, loop: bool = False) -> None:
        """Move the state by ``dt_s`` to the time ``t_s`` (s): ramps (N·m/s, rpm/s) towards
        the targets, the pinion angle, and the programme's dwell and next step (``loop``:
        start the programme again after its last step)."""
        tq, sp = self.targets(set_point)
        self.torque_Nm = ramp(self.torque_Nm, tq, torque_ramp, dt_s)
        old_speed = self.speed_rpm
        self.speed_rpm = ramp(self.speed_rpm, sp, speed_ramp, dt_s)
        self.pinion_angle_rad += 0.5 * rpm_to_rad_s(old_speed + self.speed_rpm) * dt_s
        if self.programme and 0 <= self.step < len(self.programme):
            if self.torque_Nm == tq and self.speed_rpm == sp:
                if self._dwell_until is None:
                    self._dwell_until = t_s + self.programme[self.step][2]
                if t_s >= self._dwell_until:
                    self.step += 1
                    self._dwell_until = None
                    if self.step >= len(self.programme):
                        if loop:
                            self.step = 0
                        else:
                            self.programme_done = True

    # ------------------------------------------------------------------ outputs
    def velocities(self) -> list[float]:
        """[ω1, ω2] (rad/s): pinion and gear speed."""
        w1 = rpm_to_rad_s(self.speed_rpm)
        return [w1, w1 / self.gear_ratio]

    def efforts(self, ripple_amplitude_Nm: float = 0.0, ripple_order: float = 0.0) -> list[float]:
        """[T1 + ripple, T2 = i12 T1] (N·m): drive torque (with the ripple) and brake torque."""
        ripple = ripple_amplitude_Nm * math.sin(ripple_order * self.pinion_angle_rad) \
            if ripple_amplitude_Nm and ripple_order else 0.0
        return [self.torque_Nm + ripple, self.torque_Nm * self.gear_ratio]

