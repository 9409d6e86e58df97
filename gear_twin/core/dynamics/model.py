"""12-DOF bending-torsion-axial-swing model of a helical pair (paper Eqs. 1-20).

Degrees of freedom (full model, 12), pinion then gear::

    x = [x1, y1, z1, θx1, θy1, θz1,  x2, y2, z2, θx2, θy2, θz2]     (m, rad)

x, y in the transverse plane (y perpendicular to the line of centres, so the meshing plane
makes the angle φ = α_wt with the y axis — paper Fig. 2, φ_1), z along the axes, θx, θy
the swing (tilt) of each blank in a global frame, θz the torsion of each gear counted
positive **in its own direction of rotation** (the paper's convention: q = R1 θ1z − R2 θ2z,
Eq. 18, vanishes for the rigid kinematics).

Mesh (Eq. 13, in its consistent form, DESIGN.md §4)
---------------------------------------------------
The approach of the pinion flank onto the gear flank along the tooth normal is
``y = gᵀx`` with ONE projection vector g, and the mesh force along the line of action is
``F = k_m(t) gᵀx + c_m gᵀẋ`` (Eq. 13). Every generalized mesh force is derived from it as
``−F·g`` (virtual work), so the mesh stiffness matrix ``k_m g gᵀ`` is symmetric. With the
unit normal n = cos β · t + sin β · e_z (t = (sin φ, cos φ, 0) the line of action in the
transverse plane) and the contact at the base radius R_i on the line of action::

    g = [ cβ sφ,  cβ cφ,  sβ, −R1 sβ sφ, −R1 sβ cφ,  R1 cβ,
         −cβ sφ, −cβ cφ, −sβ, −R2 sβ sφ, −R2 sβ cφ, −R2 cβ ]

(cβ = cos β, …). Deliberate differences from the printed Eq. 13 (the table and the
reasons: docs/dynamics-optimizer.md §1, DESIGN.md §4): torsion enters as R_i cos β (the
moment of the normal force about the axis is F R_b cos β_b, no extra cos φ); the swing
terms of pinion and gear have the SAME sign (as the printed forces, Eqs. 4-5 and 10-11,
say — the printed R1 θ1x − R2 θ2x would make k_m g gᵀ non-symmetric); the e_r moment of
the axial force is neglected, as in the paper; β is ``cfg.dynamics.helix_projection``:
``'base'`` → β_b (physical default), ``'reference'`` → the paper's β.

Supports (Eqs. 1-12): springs k_x = k_y = radial, k_z = axial, k_θx = k_θy = tilt per gear
(``cfg.supports``), dampers c = 2 ζ sqrt(k m) with m the mass (translations) or the
diametral inertia (tilts). Torsion has no support (Eqs. 6, 12): the pair is driven by the
input torque T1 and braked by the balanced load torque T2 = T1 R2/R1.

Mesh damping (Eq. 17, consistent form): ``c_m = 2 ξ sqrt(k̄_m m_e)`` with the mean mesh
stiffness k̄_m and the equivalent torsional mass ``m_e = I1 I2 / (I1 R2² + I2 R1²)``
(Eq. 20). The printed Eq. 17 is dimensionally wrong (DESIGN.md §4).

Rigid-body rotation (Eq. 18): the 12-DOF stiffness is singular (free rotation of the
pair). The reduced model replaces (θ1z, θ2z) by ``q = R1 θ1z − R2 θ2z`` and drops the
mass-orthogonal rigid coordinate ψ (θ1z = q R1 m_e/I1 + ψ/R1, θ2z = −q R2 m_e/I2 + ψ/R2),
on which neither mesh nor supports act: 11 DOF
``[x1, y1, z1, θx1, θy1, x2, y2, z2, θx2, θy2, q]`` with the mass m_e on q and the
projection cos β on q — Eq. 19: ``m_e q̈ + F cos β = T1/R1``. ``DynamicModel`` exposes both
the full and the reduced matrices.

First-order form (transient reference, time stepper): on s = [x_r, v_r] with diagonal
M_r, K_s,r, C_s,r, ṡ = A0 s + k_m(t) A1 s + b (:meth:`DynamicModel.first_order`).
``dynamics.model: shafts`` puts the shaft-bearing system (:mod:`.shafts`) in place of the
supports: the full matrices are its reduced ones, the reduced coordinates its modes.

Entry points: :meth:`DynamicModel.steady_state` / :meth:`~DynamicModel.rms_accel`
(harmonic balance, Eq. 35: :mod:`.harmonic_balance`); the ``solve_ivp`` reference is
:func:`.transient.integrate_to_periodic`, fixed steps :class:`.stepper.TimeStepper`.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.dynamics.stiffness import synthetic_stiffness
>>> model = DynamicModel.from_config(load_config())
>>> k = synthetic_stiffness(48, mean=4.5e8, ripple=0.08)
>>> ss = model.steady_state(k, torque_Nm=250.0, speed_rpm=5000.0)
>>> ss.rms_accel_m_s2 > 0 and abs(ss.mean_force_N - ss.static_force_N) < 1e-6 * ss.static_force_N
True
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from gear_twin.core.dynamics.harmonic_balance import (
    Receptance,
    SteadyState,
    periodic_response,
    rms_acceleration,
)
from gear_twin.core.dynamics.shafts import ShaftSystem
from gear_twin.core.dynamics.stiffness import as_stiffness
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError
from gear_twin.units import rpm_to_rad_s

#: names of the 12 DOFs of the full model
DOF_NAMES = ("x1", "y1", "z1", "thx1", "thy1", "thz1",
             "x2", "y2", "z2", "thx2", "thy2", "thz2")
#: names of the 11 DOFs of the reduced model (rigid rotation removed, Eq. 18)
REDUCED_DOF_NAMES = ("x1", "y1", "z1", "thx1", "thy1",
                     "x2", "y2", "z2", "thx2", "thy2", "q")
#: relative speed mismatch tolerated between a receptance and the speed it is used at
SPEED_REL_TOL = 1e-9
#: receptances kept per model (least recently used go)
RECEPTANCE_CACHE_SIZE = 64


def check_positive(name: str, value: float) -> float:
    """``value`` as a float, or a GearTwinError naming ``name`` unless positive finite."""
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise GearTwinError("must be a positive finite number", key=name, value=value)
    return v


@dataclass(frozen=True)
class FirstOrderSystem:
    """ṡ = A0 s + k_m(t) A1 s + b on s = [x_r, v_r] (22); c_m the mesh damping (N s/m)."""

    A0: np.ndarray
    A1: np.ndarray
    b: np.ndarray
    mesh_damping: float


class DynamicModel:
    """The 12-DOF model (Eqs. 1-20) of one gear pair; matrices and solvers.

    Parameters come from the config (``cfg.supports``, ``cfg.dynamics``) and the blank
    geometry (:class:`~gear_twin.core.geometry.GearGeometry`) for masses and inertias unless
    ``cfg.dynamics`` gives them.

    Attributes (SI): ``m`` (kg), ``Ip`` polar and ``Id`` diametral inertias (kg m²),
    ``Rb`` base radii (m), ``beta`` the projection helix angle (rad), ``phi`` the angle of
    the meshing plane to the y axis (rad, = α_wt), ``m_e`` (Eq. 20, kg), ``xi`` (Eq. 17),
    ``harmonics`` N, ``system`` the shaft-bearing system (:mod:`.shafts`) or None.
    """

    def __init__(self, cfg, geo=None) -> None:
        if geo is None:
            geo = GearGeometry.from_config(cfg)
        self.cfg = cfg
        self.geo = geo
        dyn, sup = cfg.dynamics, cfg.supports
        self.m = tuple(dyn.mass) if dyn.mass else (geo.blank_mass(0), geo.blank_mass(1))
        self.Ip = tuple(dyn.polar_inertia) if dyn.polar_inertia else \
            (geo.blank_polar_inertia(0), geo.blank_polar_inertia(1))
        self.Id = tuple(dyn.diametral_inertia) if dyn.diametral_inertia else \
            (geo.blank_diametral_inertia(0), geo.blank_diametral_inertia(1))
        self.Rb = tuple(geo.base_radius)
        self.helix_projection = dyn.helix_projection
        self.beta = geo.base_helix_angle if dyn.helix_projection == "base" \
            else geo.helix_angle
        self.phi = geo.working_pressure_angle
        self.ratio = geo.gear_ratio              # i12 = z2/z1 = R_b2/R_b1
        self.z1 = geo.teeth[0]
        self.xi = dyn.mesh_damping_ratio
        self.zeta = sup.damping_ratio
        self.harmonics = dyn.harmonics
        #: mesh harmonics kept in X (Eq. 35); None: all (``objective.mesh_harmonics``)
        self.objective_harmonics = getattr(getattr(cfg, "objective", None), "mesh_harmonics", None)
        I1, I2 = self.Ip
        R1, R2 = self.Rb
        self.m_e = I1 * I2 / (I1 * R2 ** 2 + I2 * R1 ** 2)          # Eq. 20
        # --- diagonal supports, reduced order [x1 y1 z1 tx1 ty1 x2 y2 z2 tx2 ty2 q]
        kr, ka, kt = sup.radial, sup.axial, sup.tilt
        mass_r, k_r = [], []
        for i in (0, 1):
            mass_r += [self.m[i]] * 3 + [self.Id[i]] * 2
            k_r += [kr[i], kr[i], ka[i], kt[i], kt[i]]
        mass_r.append(self.m_e)
        k_r.append(0.0)
        self._mr = _frozen(mass_r)
        self._kr = _frozen(k_r)
        self._cr = _frozen(2.0 * self.zeta * np.sqrt(self._kr * self._mr))  # c = 2ζ sqrt(km)
        self._gr = _frozen(self._reduction().T @ self.projection_vector())
        self._rec_cache: OrderedDict = OrderedDict()
        self.system = None if getattr(dyn, "model", "lumped") == "lumped" else ShaftSystem(
            cfg, list(zip(self.m, self.Id, self.Ip)), self.projection_vector(), self.Rb, self.zeta)
        if self.system is not None:
            self._mr, self._kr, self._cr, self._gr = self.system.modal

    @classmethod
    def from_config(cls, cfg, geo=None) -> DynamicModel:
        return cls(cfg, geo)

    # ------------------------------------------------------------------ reduced, diagonal
    @property
    def reduced_projection(self) -> np.ndarray:
        """g_r = Tᵀg (11,): y = g_rᵀx_r on the reduced coordinates (read-only)."""
        return self._gr

    @property
    def reduced_mass(self) -> np.ndarray:
        """Diagonal of M_r (11,): masses, diametral inertias, m_e on q (read-only)."""
        return self._mr

    @property
    def reduced_support_stiffness(self) -> np.ndarray:
        """Diagonal of K_s,r (11,): supports only, 0 on q (read-only)."""
        return self._kr

    @property
    def reduced_support_damping(self) -> np.ndarray:
        """Diagonal of C_s,r (11,): c = 2 ζ sqrt(k m), 0 on q (read-only)."""
        return self._cr

    # ------------------------------------------------------------------ full 12-DOF
    def projection_vector(self) -> np.ndarray:
        """g (12,) of Eq. 13: y = gᵀx is the approach along the line of action (m)."""
        cb, sb = math.cos(self.beta), math.sin(self.beta)
        cp, sp = math.cos(self.phi), math.sin(self.phi)
        R1, R2 = self.Rb
        n = 12 if getattr(self, "system", None) is None else self.system.size  # shafts: pad
        return np.r_[[cb * sp, cb * cp, sb, -R1 * sb * sp, -R1 * sb * cp, R1 * cb,
                      -cb * sp, -cb * cp, -sb, -R2 * sb * sp, -R2 * sb * cp, -R2 * cb],
                     np.zeros(n - 12)]

    def mass_matrix(self) -> np.ndarray:
        """M (12×12, kg / kg m²): diag(m1, m1, m1, Id1, Id1, Ip1, m2, …, Ip2)."""
        if self.system is not None:
            return self.system.M.copy()
        d = []
        for i in (0, 1):
            d += [self.m[i]] * 3 + [self.Id[i]] * 2 + [self.Ip[i]]
        return np.diag(d)

    def support_stiffness_matrix(self) -> np.ndarray:
        """K_s (12×12): radial (x, y), axial (z), tilt (θx, θy), no torsional support."""
        if self.system is not None:
            return self.system.K_s.copy()
        sup = self.cfg.supports
        d = []
        for i in (0, 1):
            d += [sup.radial[i]] * 2 + [sup.axial[i]] + [sup.tilt[i]] * 2 + [0.0]
        return np.diag(d)

    def support_damping_matrix(self) -> np.ndarray:
        """C_s (12×12): c = 2 ζ sqrt(k m) per supported DOF (N s/m, N m s/rad)."""
        if self.system is not None:
            return self.system.C_s.copy()
        return 2.0 * self.zeta * np.sqrt(self.support_stiffness_matrix() * self.mass_matrix())

    def mesh_damping(self, k_mean: float) -> float:
        """c_m = 2 ξ sqrt(k̄_m m_e) (N s/m): Eq. 17 in its consistent form, Eq. 20 m_e."""
        return 2.0 * self.xi * math.sqrt(float(k_mean) * self.m_e)

    def mesh_stiffness_matrix(self, k_m: float) -> np.ndarray:
        """k_m g gᵀ (12×12, symmetric by construction)."""
        g = self.projection_vector()
        return float(k_m) * np.outer(g, g)

    def stiffness_matrix(self, k_m: float) -> np.ndarray:
        """K(t) = K_s + k_m(t) g gᵀ (12×12)."""
        return self.support_stiffness_matrix() + self.mesh_stiffness_matrix(k_m)

    def damping_matrix(self, k_mean: float) -> np.ndarray:
        """C = C_s + c_m g gᵀ (12×12)."""
        g = self.projection_vector()
        return self.support_damping_matrix() + self.mesh_damping(k_mean) * np.outer(g, g)

    def load_vector(self, torque_Nm: float) -> np.ndarray:
        """f (12,): input torque T1 on θ1z, balanced load torque −T2 = −T1 R2/R1 on θ2z."""
        if self.system is not None:
            return self.system.f_per_Nm * torque_Nm
        f = np.zeros(12)
        f[5] = torque_Nm
        f[11] = -torque_Nm * self.Rb[1] / self.Rb[0]
        return f

    def rigid_mode(self) -> np.ndarray:
        """The rigid rotation (12,): θ1z = 1/R1, θ2z = 1/R2; K φ = C φ = 0, gᵀφ = 0."""
        phi = np.zeros(12 if self.system is None else self.system.size)
        phi[5], phi[11] = 1.0 / self.Rb[0], 1.0 / self.Rb[1]
        return phi

    def matrices(self, k_m: float | None = None) -> dict:
        """All 12-DOF matrices for inspection: M, K_s, C_s, g, and with a mesh stiffness
        ``k_m`` (N/m) K = K_s + k_m g gᵀ, C = C_s + c_m g gᵀ, c_m."""
        out = {"dof": DOF_NAMES, "M": self.mass_matrix(), "K_s": self.support_stiffness_matrix(),
               "C_s": self.support_damping_matrix(), "g": self.projection_vector(),
               "m_e": self.m_e}
        if k_m is not None:
            out.update({"K": self.stiffness_matrix(k_m), "C": self.damping_matrix(k_m),
                        "c_m": self.mesh_damping(k_m)})
        return out

    # ------------------------------------------------------------------ reduced 11-DOF
    def _reduction(self) -> np.ndarray:
        """T (12×11): x_full = T x_r for motions with no rigid rotation (ψ = 0)."""
        T = np.zeros((12, 11))
        for r, f in enumerate((0, 1, 2, 3, 4)):
            T[f, r] = 1.0
        for r, f in enumerate((6, 7, 8, 9, 10)):
            T[f, 5 + r] = 1.0
        I1, I2 = self.Ip
        R1, R2 = self.Rb
        T[5, 10] = R1 * self.m_e / I1
        T[11, 10] = -R2 * self.m_e / I2
        return T

    def reduced_matrices(self, k_m: float | None = None) -> dict:
        """The 11-DOF model (Eq. 18-20): T (12×11), M_r = TᵀMT, K_s,r, C_s,r (diagonal),
        g_r = Tᵀg, and f_r per N·m of input torque (on q: 1/R1). Optionally K, C with a
        mesh stiffness ``k_m``."""
        s = self.system                  # shafts: modal coordinates, T to the gear nodes
        T = self._reduction() if s is None else s.T12
        out = {"dof": REDUCED_DOF_NAMES if s is None else s.dof_names, "T": T,
               "M": np.diag(self._mr), "K_s": np.diag(self._kr), "C_s": np.diag(self._cr),
               "g": self._gr.copy(),
               "f_per_Nm": T.T @ self.load_vector(1.0) if s is None else s.modal_load}
        if k_m is not None:
            gg = np.outer(self._gr, self._gr)
            out["K"] = out["K_s"] + k_m * gg
            out["C"] = out["C_s"] + self.mesh_damping(k_m) * gg
        return out

    def static_force(self, torque_Nm: float) -> float:
        """F̄ = T1 / (R1 cos β) (N): the mean normal mesh force (mean of Eq. 19)."""
        return float(torque_Nm) / (self.Rb[0] * math.cos(self.beta))

    def rotation_error(self, q):
        """Eq. 36 on the true shaft angles: δ = Δφ2 − Δφ1/i12 = −q/R_b2 (rad of the gear).

        The torsional parts are θ1z = q R1 m_e/I1, θ2z = −q R2 m_e/I2 (ψ = 0), so the
        gear lags (δ < 0) under load. q includes the support deflections' share: the
        shafts see the tooth approach y plus the bearings' yielding, not y alone.
        """
        return -np.asarray(q) / self.Rb[1]

    def torsion_angles(self, q):
        """(θ1z, θ2z) (rad) of a reduced coordinate q (m) with no rigid motion (ψ = 0)."""
        q = np.asarray(q)
        return (q * self.Rb[0] * self.m_e / self.Ip[0],
                -q * self.Rb[1] * self.m_e / self.Ip[1])

    # ------------------------------------------------------------------ frequency domain
    def structure_receptance(self, omega) -> np.ndarray:
        """H(ω) = Σ_i g_i² / (k_i − ω² m_i + iω c_i) (m/N): supports only, ω ≠ 0."""
        w = np.asarray(omega, dtype=float)[..., None]
        dyn = self._kr - w ** 2 * self._mr + 1j * w * self._cr
        return np.sum(self._gr ** 2 / dyn, axis=-1)

    def closed_loop_receptance(self, omega, k_m: float) -> np.ndarray:
        """Receptance along g with a constant mesh k_m and c_m = c_m(k_m), for a force
        pair ±P g applied across the mesh (m/N): H / (1 + (k_m + iω c_m) H) —
        the Sherman-Morrison form of gᵀ(K − ω²M + iωC)⁻¹g."""
        H = self.structure_receptance(omega)
        w = np.asarray(omega, dtype=float)
        return H / (1.0 + (k_m + 1j * w * self.mesh_damping(k_m)) * H)

    def clear_receptances(self) -> None:
        """Forget the cached receptances (benchmarks of the uncached solve)."""
        self._rec_cache.clear()

    def receptance(self, speed_rpm: float, harmonics: int | None = None) -> Receptance:
        """H(n ω_m), n = 1..N, at a pinion speed (cached per (speed, N))."""
        speed = check_positive("speed_rpm", speed_rpm)
        N = int(harmonics or self.harmonics)
        key = (speed, N)
        rec = self._rec_cache.get(key)
        if rec is None:
            wm = self.z1 * rpm_to_rad_s(speed)
            H = np.full(N + 1, np.nan + 0j)
            H[1:] = self.structure_receptance(wm * np.arange(1, N + 1))
            H.setflags(write=False)
            rec = Receptance(speed, wm, N, H)
            self._rec_cache[key] = rec
            if len(self._rec_cache) > RECEPTANCE_CACHE_SIZE:
                self._rec_cache.popitem(last=False)
        return rec

    def natural_frequencies(self, k_m: float) -> np.ndarray:
        """Undamped natural frequencies (Hz) of the reduced model with constant k_m."""
        r = self.reduced_matrices(k_m)
        w2 = eigh(r["K"], r["M"], eigvals_only=True)
        return np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi)

    # ------------------------------------------------------------------ harmonic balance
    def steady_state(self, tvms, torque_Nm: float, speed_rpm: float,
                     receptance: Receptance | None = None, points: int | None = None,
                     curves: bool = True) -> SteadyState:
        """Periodic steady state by harmonic balance (:mod:`.harmonic_balance`).

        Parameters
        ----------
        tvms : mesh stiffness samples over one mesh cycle (N/m) or a MeshStiffness.
        torque_Nm : pinion torque T1 (N·m, > 0).
        speed_rpm : pinion speed (rpm, > 0).
        receptance : :meth:`receptance` of this speed (reuse it across loads/candidates).
        points : M, samples of the output curves per mesh period (default 4N).
        curves : False skips the curve synthesis (RMS and dynamic factor still exact;
            the dynamic factor then uses M = 4N internally).
        """
        torque = check_positive("torque_Nm", torque_Nm)
        ks = as_stiffness(tvms)
        rec = self._receptance_for(speed_rpm, receptance)
        return periodic_response(ks, rec, self.static_force(torque),
                                 self.mesh_damping(ks.mean), torque, float(speed_rpm),
                                 points, band=self.objective_harmonics)

    def rms_accel(self, tvms, torque_Nm: float, speed_rpm: float,
                  receptance: Receptance | None = None) -> float:
        """X of Eq. 35 only (m/s²): the fast path of :meth:`steady_state`."""
        torque = check_positive("torque_Nm", torque_Nm)
        ks = as_stiffness(tvms)
        rec = receptance if receptance is not None else self.receptance(speed_rpm)
        return rms_acceleration(ks, rec, self.static_force(torque), self.mesh_damping(ks.mean),
                                band=self.objective_harmonics)

    def _receptance_for(self, speed_rpm: float, receptance: Receptance | None) -> Receptance:
        if receptance is None:
            return self.receptance(speed_rpm)
        if abs(receptance.speed_rpm - float(speed_rpm)) > SPEED_REL_TOL * receptance.speed_rpm:
            raise GearTwinError(f"receptance speed_rpm = {receptance.speed_rpm!r}: the "
                                f"steady state is asked at speed_rpm = {speed_rpm!r}")
        return receptance

    # ------------------------------------------------------------------ time domain
    def first_order(self, torque_Nm: float, k_mean: float) -> FirstOrderSystem:
        """ṡ = A0 s + k(t) A1 s + b on s = [x_r, v_r] (22), c_m from ``k_mean`` (Eq. 17)."""
        g = self._gr
        minv = 1.0 / self._mr
        cm = self.mesh_damping(k_mean)
        n = self._mr.size
        A0 = np.zeros((2 * n, 2 * n))
        A0[:n, n:] = np.eye(n)
        A0[n:, :n] = -np.diag(self._kr * minv)
        A0[n:, n:] = -np.diag(self._cr * minv) - cm * (minv[:, None] * np.outer(g, g))
        A1 = np.zeros((2 * n, 2 * n))
        A1[n:, :n] = -(minv[:, None] * np.outer(g, g))
        b = np.zeros(2 * n)
        b[n:] = minv * (self.reduced_matrices()["f_per_Nm"] * torque_Nm)
        return FirstOrderSystem(A0, A1, b, cm)

    def free_acceleration(self, x, v, k_m, c_m: float) -> np.ndarray:
        """Accelerations (…, 11) of the unloaded system at displacements ``x`` and
        velocities ``v`` (…, 11) with mesh stiffness ``k_m`` (…) and damping ``c_m``:
        ``−M⁻¹(K_s x + C_s v + g (k_m gᵀx + c_m gᵀv))`` (the homogeneous part of Eq. 19)."""
        x, v = np.asarray(x), np.asarray(v)
        minv = 1.0 / self._mr
        F = np.asarray(k_m) * (x @ self._gr) + c_m * (v @ self._gr)
        return -(x * (self._kr * minv) + v * (self._cr * minv)
                 + np.asarray(F)[..., None] * (self._gr * minv))

    def static_state(self, torque_Nm: float, k_m: float) -> np.ndarray:
        """Reduced state of static equilibrium with a constant mesh stiffness k_m."""
        r = self.reduced_matrices(k_m)
        x = np.linalg.solve(r["K"], r["f_per_Nm"] * torque_Nm)
        return np.concatenate([x, np.zeros(x.size)])


def _frozen(values) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a
