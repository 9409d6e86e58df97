"""Transient reference: the reduced ODE (lumped 11 DOFs, or the shafts model's modal
coordinates) integrated with ``scipy.integrate.solve_ivp``.

The first-order form of the model (:meth:`.model.DynamicModel.first_order`, Eqs. 1-13,
18-19) on s = [x_r, v_r],

    ṡ = A0 s + b − k_m(t) [0, M⁻¹ g (gᵀx)],     k_m(t) = k(ω_m t)  (the interpolant of
                                                                  :mod:`.stiffness`)

is integrated from static equilibrium at the mean stiffness, K(k̄_m) x = f (or a given
state), chunk by chunk of mesh periods T_m = 2π/ω_m, ω_m = z1 Ω, until the state at
successive mesh-period boundaries changes by less than ``tol`` relative. The last period,
sampled at M points, gives the LOA curves y = gᵀx, ẏ, ÿ, the mesh force
F = k_m y + c_m ẏ (Eq. 13) and the RMS acceleration of Eq. 35, ``X = sqrt(mean_M ÿ²)``.
It is the independent check of the harmonic balance (:mod:`.harmonic_balance`), slow and
exact to the integration tolerance.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from gear_twin.core.dynamics.model import DynamicModel, check_positive
from gear_twin.core.dynamics.stiffness import as_stiffness
from gear_twin.units import rpm_to_rad_s


def integrate_to_periodic(model: DynamicModel, tvms, torque_Nm: float, speed_rpm: float,
                          points: int | None = None, rtol: float = 1e-9,
                          atol_scale: float = 1e-10, tol: float = 1e-6,
                          max_periods: int = 4000, chunk: int = 10, method: str = "DOP853",
                          initial=None) -> dict:
    """Integrate ``model`` on the mesh stiffness ``tvms`` (N/m samples or a
    MeshStiffness) at ``torque_Nm`` (N·m) and ``speed_rpm`` (rpm) to the periodic state.

    Convergence: the state at successive mesh-period boundaries changes by less than
    ``tol`` relative (displacements and velocities scaled separately) over the last
    period of a ``chunk`` of periods. Returns the last period sampled at M = ``points``
    (default 4N) points (``time_s``, ``loa_disp_m``, ``loa_vel_m_s``, ``loa_accel_m_s2``,
    ``mesh_force_N``), ``rms_accel_m_s2`` (Eq. 35 over the M points), ``dynamic_factor``,
    ``periods`` integrated, ``converged``, ``nfev``, ``state_phase0``.
    """
    torque = check_positive("torque_Nm", torque_Nm)
    speed = check_positive("speed_rpm", speed_rpm)
    ks = as_stiffness(tvms)
    N = model.harmonics
    M = int(points or 4 * N)
    wm = model.z1 * rpm_to_rad_s(speed)
    Tm = 2 * math.pi / wm
    fo = model.first_order(torque, ks.mean)
    A0, b, cm = fo.A0, fo.b, fo.mesh_damping
    J = ks.max_harmonic
    jj = np.arange(1, J + 1)
    c0 = ks.coeffs[J].real
    cpos = 2.0 * ks.coeffs[J + 1:]
    g = model.reduced_projection
    n = g.size
    # sparse structure for speed: acceleration = b + A0 s - k minv g (gᵀx)
    minv_g = g / model.reduced_mass

    def kfun(t):
        return c0 + np.real(np.exp(1j * wm * t * jj) @ cpos)

    def rhs(t, s):
        ds = A0 @ s + b
        ds[n:] -= kfun(t) * (g @ s[:n]) * minv_g
        return ds

    s = model.static_state(torque, ks.mean) if initial is None else np.array(initial, float)
    Fbar = model.static_force(torque)
    yscale = Fbar / ks.mean
    # absolute tolerances per state: displacement scale y, velocity scale y ω_m
    # (tilts: y / R1)
    if model.system is None:
        xs = np.full(n, yscale)
        xs[[3, 4, 8, 9]] = yscale / model.Rb[0]
    else:            # modal coordinates: the static one, at least what moves y by yscale
        xs = np.maximum(np.abs(model.static_state(torque, ks.mean)[:n]),
                        yscale / float(np.max(np.abs(g))))
    scale = np.concatenate([xs, xs * wm])
    nfev, periods, converged = 0, 0, False
    t0 = 0.0
    while periods < max_periods:
        t_end = t0 + chunk * Tm
        t_eval = t_end - Tm + np.arange(M + 1) * Tm / M
        t_eval[-1] = t_end
        sol = solve_ivp(rhs, (t0, t_end), s, method=method, rtol=rtol,
                        atol=atol_scale * scale, t_eval=t_eval)
        nfev += sol.nfev
        periods += chunk
        S = sol.y
        s, t0 = S[:, -1], t_end
        diff = np.abs(S[:, -1] - S[:, 0]) / scale
        if float(diff.max()) < tol:
            converged = True
            break
    t_last = sol.t[:M]
    X, V = S[:n, :M], S[n:, :M]
    y, v = g @ X, g @ V
    kt = np.array([kfun(t) for t in t_last])
    F = kt * y + cm * v
    acc = b[n:, None] + A0[n:] @ S[:, :M] - kt[None, :] * y[None, :] * minv_g[:, None]
    a = g @ acc
    return {"time_s": t_last - t_last[0], "loa_disp_m": y, "loa_vel_m_s": v,
            "loa_accel_m_s2": a, "mesh_force_N": F,
            "rms_accel_m_s2": float(np.sqrt(np.mean(a ** 2))),
            "dynamic_factor": float(F.max() / Fbar),
            "periods": periods, "converged": converged, "nfev": nfev,
            "state_phase0": S[:, 0]}
