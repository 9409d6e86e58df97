"""Longitudinal vehicle model: a speed trace -> pinion (motor) torque and speed.

At every sample of a trace (speed v, acceleration a = dv/dt, m/s, m/s²) the tractive
force at the wheels is road load plus inertia (flat road)

    F = c_rr m g [v > 0] + ½ ρ C_dA v² + f_rot m a                           (N)

with m the test mass, f_rot the rotating-mass factor, g = 9.80665 m/s². The motor drives
the pinion directly through the overall ratio i (motor / wheel speed) and the drive-line
efficiency η:

    n_pinion = 60/(2π) · i v / r_w                                            (rpm)
    T_pinion = F r_w / (i η)   driving (F > 0),   F r_w η / i   braking (F < 0)   (N·m)
    P = T_pinion · i v / r_w                                                  (W)

Driving samples must be within the motor limits T ≤ T_max, P ≤ P_max, n ≤ n_max;
otherwise the vehicle cannot follow the trace and :func:`operating_points` names the
limit and the first row that breaks it. Braking beyond the motor limits is left to the
friction brakes (the regenerative torque is clipped); braking loads the coast flank,
which is not the flank the modification is designed for (see :mod:`.histogram`).

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.duty.trace import trace_from_arrays
>>> veh = load_config().vehicle
>>> op = operating_points(veh, trace_from_arrays([0, 10, 20], [20, 20, 20]))
>>> by_hand = float(road_load_N(veh, 20.0)) * veh.wheel_radius / (
...     veh.overall_ratio * veh.driveline_efficiency)
>>> round(float(op.torque_Nm[1]) / by_hand, 12)
1.0
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_twin.core.duty.trace import SpeedTrace
from gear_twin.errors import ConfigError, GearTwinError
from gear_twin.units import KMH, KW, KWH, RPM

#: standard gravity (m/s²)
STANDARD_GRAVITY = 9.80665
#: relative slack on the motor limits (round-off of a trace exactly at the limit)
LIMIT_REL_TOL = 1e-9


def road_load_N(veh, speed_m_s, grade: float = 0.0):
    """Rolling resistance + aerodynamic drag (N) at a constant speed (m/s), flat road."""
    v = np.asarray(speed_m_s, dtype=float)
    roll = veh.rolling_resistance * veh.mass * STANDARD_GRAVITY * (v > 0)
    return roll + 0.5 * veh.air_density * veh.drag_area * v ** 2


@dataclass(frozen=True)
class OperatingPoints:
    """Pinion torque and speed at every sample of a trace (SI, speeds in rpm)."""

    trace: SpeedTrace
    speed_rpm: np.ndarray
    torque_Nm: np.ndarray          # > 0 drive flank, < 0 coast (regenerative braking)
    power_W: np.ndarray
    wheel_force_N: np.ndarray

    @property
    def dt_s(self) -> np.ndarray:
        return self.trace.dt_s

    @property
    def driving(self) -> np.ndarray:
        return self.torque_Nm > 0

    def to_dict(self) -> dict:
        dt, P = self.dt_s, self.power_W
        T = self.trace.duration_s
        moving = self.trace.speed_m_s > 0
        return {"trace": self.trace.to_dict(),
                "max_torque_Nm": float(self.torque_Nm.max()),
                "min_torque_Nm": float(self.torque_Nm.min()),
                "max_speed_rpm": float(self.speed_rpm.max()),
                "max_power_kW": float(P.max() / KW),
                "drive_energy_kWh": float(np.sum(dt * np.clip(P, 0, None)) / KWH),
                "regen_energy_kWh": float(-np.sum(dt * np.clip(P, None, 0)) / KWH),
                "time_share": {"driving": float(np.sum(dt[self.driving]) / T),
                               "braking": float(np.sum(dt[self.torque_Nm < 0]) / T),
                               "standstill": float(np.sum(dt[~moving]) / T)}}


def check_vehicle(veh) -> None:
    if veh is None:
        raise ConfigError("vehicle: section missing (mass_kg, wheel_radius_mm, ...)")


def operating_points(veh, trace: SpeedTrace) -> OperatingPoints:
    """Pinion torque / speed / power at each sample of ``trace`` for the vehicle ``veh``
    (:class:`~gear_twin.config.schema.VehicleConfig`); raises GearTwinError naming the
    motor limit and the first row the motor cannot drive."""
    check_vehicle(veh)
    v, a = trace.speed_m_s, trace.accel_m_s2
    F = road_load_N(veh, v) + veh.rotating_mass_factor * veh.mass * a
    F = np.where(v > 0, F, np.clip(F, 0, None))      # standing still: no braking force
    i, eta, r = veh.overall_ratio, veh.driveline_efficiency, veh.wheel_radius
    w_motor = i * v / r
    Tw = F * r
    T = np.where(Tw > 0, Tw / (i * eta), Tw * eta / i)
    # braking beyond the motor's limits goes to the friction brakes
    T_regen_max = np.minimum(veh.motor_max_torque,
                             veh.motor_max_power / np.maximum(w_motor, 1e-300))
    T = np.where(T < 0, np.maximum(T, -T_regen_max), T)
    P = T * w_motor
    n = w_motor / RPM
    slack = 1.0 + LIMIT_REL_TOL
    for bad, why in ((n > veh.motor_max_speed_rpm * slack,
                      lambda k: f"needs {n[k]:.0f} rpm > vehicle.motor_max_speed_rpm = "
                                f"{veh.motor_max_speed_rpm:g}"),
                     (veh.motor_max_torque * slack < T,
                      lambda k: f"needs motor torque {T[k]:.1f} N m > "
                                f"vehicle.motor_max_torque_Nm = {veh.motor_max_torque:g}"),
                     (veh.motor_max_power * slack < P,
                      lambda k: f"needs motor power {P[k] / KW:.1f} kW > "
                                f"vehicle.motor_max_power_kW = {veh.motor_max_power / KW:g}")):
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise GearTwinError(
                f"vehicle cannot follow speed trace {trace.name} at row {k + 1} "
                f"(time {trace.time_s[k]:g} s, {v[k] / KMH:.1f} km/h, {a[k]:.2f} m/s^2): "
                f"{why(k)}")
    for arr in (n, T, P, F):
        arr.setflags(write=False)
    return OperatingPoints(trace, n, T, P, F)
