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

(cβ = cos β, …). Differences from the printed Eq. 13, on purpose:

* torsion enters as R_i cos β (the moment of the normal force about the axis is
  F R_b cos β_b); the print has an extra cos φ that also appears in Eq. 19 (F_y);
* the swing terms of pinion and gear have the SAME sign: the axial force components
  act on opposite sides of the two centres, so their moments about the in-plane line of
  action have the same sense. This is what the printed Eqs. 4-5 and 10-11 (forces) say;
  the printed Eq. 13 (R1 θ1x − R2 θ2x) contradicts them and would make the mesh
  stiffness matrix non-symmetric;
* the e_r moment of the axial force (it depends on where the contact centroid lies on
  the plane of action) is neglected, as in the paper;
* β is ``cfg.dynamics.helix_projection``: ``'base'`` → β_b (the line of action in the
  plane of action is inclined by the base helix angle — physical default), ``'reference'``
  → the paper's β.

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

Periodic steady state — harmonic balance in the mesh harmonics
--------------------------------------------------------------
The structure without the mesh is diagonal, so its receptance along g is closed form,
``H(ω) = gᵀ(K_s − ω²M + iωC_s)⁻¹g = Σ_i g_i² / (k_i − ω² m_i + iω c_i)`` (the q term is
the free mass, ``cos²β / (−ω² m_e)``). The whole 11-DOF problem collapses to the single
coordinate y = gᵀx: with Y_n the harmonics of y at n ω_m (ω_m = z1 Ω, the mesh
frequency) and k_j those of the mesh stiffness,

* n ≠ 0: ``Y_n + H(nω_m) [Σ_m k_{n−m} Y_m + i n ω_m c_m Y_n] = 0``,
* n = 0: ``Σ_m k_{−m} Y_m = F̄ = T1/(R1 cos β)`` (the mean of Eq. 19: the free rotation
  cannot carry a mean force; this removes the zero-frequency rigid-body mode).

A (2N+1) Toeplitz-plus-diagonal complex system for N = ``cfg.dynamics.harmonics``.
H(nω_m) depends only on the speed (not on the load or the modification): it is computed
once per speed (:class:`Receptance`) and reused. Why harmonic balance and not shooting:
the periodic state is one small linear solve whose size does not depend on the number
of DOFs, no transient has to decay, no monodromy matrix (22 integrations per period) has
to be built, and the cost is the same at every speed. The price is the truncation at N
harmonics: the mesh stiffness is band-limited by construction (see below) and the
response harmonics decay like 1/n² above the highest natural frequency, so N = 48 is
converged to < 0.1 % in RMS acceleration for the default pair (tests).

The mesh stiffness curve (samples k(2π j/n), j = 0..n−1, one mesh cycle) is interpreted
everywhere — harmonic balance, transient reference, time stepper — as its trigonometric
interpolant (:class:`MeshStiffness`: harmonics up to n/2, the Nyquist term split
evenly), so all three solve the same ODE.

RMS acceleration (Eq. 35, with Ÿ = d²y/dt² as the text says — DESIGN.md §4):
``X = sqrt(mean_M Ÿ²)`` over M equidistant points of a mesh period. Ÿ of a periodic
response has zero mean, so removing the mean or not is the same; we compute X from the
harmonics by Parseval, ``X² = 2 Σ_{n≥1} |(nω_m)² Y_n|²``, which equals the M-point
formula exactly for every M > 2N.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> model = DynamicModel.from_config(load_config())
>>> k = synthetic_stiffness(48, mean=4.5e8, ripple=0.08)
>>> ss = model.steady_state(k, torque_Nm=250.0, speed_rpm=5000.0)
>>> ss.rms_accel_m_s2 > 0 and abs(ss.mean_force_N - ss.static_force_N) < 1e-6 * ss.static_force_N
True
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import eigh, expm

from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError

#: names of the 12 DOFs of the full model
DOF_NAMES = ("x1", "y1", "z1", "thx1", "thy1", "thz1",
             "x2", "y2", "z2", "thx2", "thy2", "thz2")
#: names of the 11 DOFs of the reduced model (rigid rotation removed, Eq. 18)
REDUCED_DOF_NAMES = ("x1", "y1", "z1", "thx1", "thy1",
                     "x2", "y2", "z2", "thx2", "thy2", "q")


def _rpm_to_rad_s(rpm: float) -> float:
    return float(rpm) * 2.0 * math.pi / 60.0


def _check_positive(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise GearTwinError(f"{name} = {value!r}: must be a positive finite number")
    return v


# =========================================================================== stiffness
@dataclass(frozen=True)
class MeshStiffness:
    """A mesh stiffness curve over one mesh cycle and its trigonometric interpolant.

    ``samples`` k(θ_j) (N/m) at the mesh phases θ_j = 2π j/n, j = 0..n−1 (the TVMS
    model's positions). ``k(θ) = Σ_{|j|≤n/2} k_j e^{ijθ}`` with k_j the DFT coefficients
    (for even n the Nyquist cosine is split half to ±n/2), so k interpolates the samples
    and has no harmonic above n/2.

    >>> ms = MeshStiffness.from_samples([4e8, 5e8, 4e8, 3e8])
    >>> float(ms.mean), float(ms.at_phase(np.array([0.25]))[0])
    (400000000.0, 500000000.0)
    """

    samples: np.ndarray
    coeffs: np.ndarray = field(repr=False)  # two-sided k_j, j = -J..J, length 2J+1

    @classmethod
    def from_samples(cls, samples) -> "MeshStiffness":
        k = np.asarray(samples, dtype=float).ravel()
        if k.size < 2:
            raise GearTwinError(f"tvms curve has {k.size} samples: needs at least 2")
        if not np.all(np.isfinite(k)) or np.any(k <= 0):
            bad = k[~(np.isfinite(k) & (k > 0))][0]
            raise GearTwinError(f"tvms curve value {bad!r} N/m: mesh stiffness must be "
                                f"positive and finite")
        n = k.size
        c = np.fft.fft(k) / n
        J = n // 2
        two = np.zeros(2 * J + 1, dtype=complex)
        two[J:] = c[:J + 1]                       # j = 0..J
        two[:J] = c[n - J:]                       # j = -J..-1
        if n % 2 == 0:                            # Nyquist: split the real cosine
            two[0] = two[-1] = 0.5 * c[J].real
        k.setflags(write=False)
        two.setflags(write=False)
        return cls(k, two)

    @property
    def n(self) -> int:
        return int(self.samples.size)

    @property
    def max_harmonic(self) -> int:
        return (self.coeffs.size - 1) // 2

    @property
    def mean(self) -> float:
        """k̄_m (N/m), the mean over the cycle."""
        return float(self.coeffs[self.max_harmonic].real)

    def two_sided(self, J: int) -> np.ndarray:
        """Coefficients k_j for j = −J..J (zero beyond the curve's own harmonics)."""
        own = self.max_harmonic
        out = np.zeros(2 * J + 1, dtype=complex)
        m = min(J, own)
        out[J - m:J + m + 1] = self.coeffs[own - m:own + m + 1]
        return out

    def at_phase(self, frac) -> np.ndarray:
        """k at mesh phase fractions ``frac`` (θ = 2π frac; 1 = one mesh cycle), N/m."""
        f = np.asarray(frac, dtype=float)
        J = self.max_harmonic
        j = np.arange(1, J + 1)
        e = np.exp(2j * np.pi * np.multiply.outer(f, j))
        return self.coeffs[J].real + 2.0 * np.real(e @ self.coeffs[J + 1:])

    def derivative_at_phase(self, frac) -> np.ndarray:
        """dk/dθ at mesh phase fractions (N/m per rad of mesh phase)."""
        f = np.asarray(frac, dtype=float)
        J = self.max_harmonic
        j = np.arange(1, J + 1)
        e = np.exp(2j * np.pi * np.multiply.outer(f, j))
        return 2.0 * np.real(e @ (1j * j * self.coeffs[J + 1:]))


def as_stiffness(curve) -> MeshStiffness:
    """A :class:`MeshStiffness` from samples (N/m), a MeshStiffness, or anything with
    ``.samples``."""
    if isinstance(curve, MeshStiffness):
        return curve
    return MeshStiffness.from_samples(curve)


def synthetic_stiffness(n: int = 48, mean: float = 4.5e8, ripple: float = 0.1,
                        kind: str = "sine", contact_ratio: float = 1.6,
                        phase: float = 0.0) -> np.ndarray:
    """Synthetic mesh stiffness curves for tests and benchmarks (N/m, n samples/cycle).

    ``kind``: ``'constant'`` (k = mean), ``'sine'`` (mean (1 + ripple cos(θ + phase)),
    ``'rectangular'`` (double contact during the fraction ``contact_ratio − 1`` of the
    cycle at mean (1 + ripple·…), single contact otherwise, scaled so that the mean is
    ``mean`` and the peak-to-peak is 2·ripple·mean — ISO-like spur-gear shape),
    ``'smooth'`` (a few decaying harmonics, helical-like).
    """
    th = 2 * np.pi * np.arange(n) / n + phase
    if kind == "constant":
        return np.full(n, float(mean))
    if kind == "sine":
        return mean * (1.0 + ripple * np.cos(th))
    if kind == "rectangular":
        frac = (np.arange(n) / n + phase / (2 * np.pi)) % 1.0
        d = contact_ratio - 1.0
        wave = np.where(frac < d, 1.0, -1.0)
        wave = wave - wave.mean()
        wave = wave / (0.5 * (wave.max() - wave.min()))
        return mean * (1.0 + ripple * wave)
    if kind == "smooth":
        w = (np.cos(th) + 0.35 * np.cos(2 * th + 0.7) + 0.12 * np.cos(3 * th + 1.9)
             + 0.04 * np.cos(5 * th + 0.3))
        return mean * (1.0 + ripple * w / np.abs(w).max())
    raise ValueError(f"unknown synthetic stiffness kind {kind!r}")


# =========================================================================== results
@dataclass(frozen=True)
class SteadyState:
    """Periodic steady state over one mesh period (SI units).

    Curves at ``points`` equidistant instants t_j = j T_m / M of a mesh period, mesh
    phase θ_j = 2π j/M (phase 0 = sample 0 of the stiffness curve).
    """

    torque_Nm: float
    speed_rpm: float
    mesh_frequency_Hz: float
    time_s: np.ndarray             # (M,)
    loa_disp_m: np.ndarray         # y = gᵀx, approach along the line of action
    loa_vel_m_s: np.ndarray
    loa_accel_m_s2: np.ndarray     # Ÿ of Eq. 35
    mesh_force_N: np.ndarray       # F = k_m y + c_m ẏ (Eq. 13)
    stiffness_N_per_m: np.ndarray  # k_m on the same grid
    static_force_N: float          # F̄ = T1/(R1 cos β)
    static_deflection_m: np.ndarray  # F̄/k_m(θ): the quasi-static approach (LTE) on the grid
    rms_accel_m_s2: float          # X of Eq. 35 (Parseval, exact for M > 2N)
    dynamic_factor: float          # max F / F̄
    mesh_damping_N_s_per_m: float
    harmonics_Y: np.ndarray = field(repr=False)   # Y_n, n = 0..N (one-sided, m)
    harmonics_F: np.ndarray = field(repr=False)   # F_n, n = 0..N (one-sided, N)

    @property
    def mean_disp_m(self) -> float:
        return float(self.harmonics_Y[0].real)

    @property
    def mean_force_N(self) -> float:
        return float(self.harmonics_F[0].real)

    def rms_discrete(self) -> float:
        """Eq. 35 literally: sqrt(Σ_j Ÿ_j² / M) over the M curve points (m/s²)."""
        return float(np.sqrt(np.mean(self.loa_accel_m_s2 ** 2)))

    def as_dict(self, curves: bool = True) -> dict:
        out = {
            "torque_Nm": self.torque_Nm, "speed_rpm": self.speed_rpm,
            "mesh_frequency_Hz": self.mesh_frequency_Hz,
            "rms_accel_m_s2": self.rms_accel_m_s2, "dynamic_factor": self.dynamic_factor,
            "static_force_N": self.static_force_N,
            "mean_loa_disp_m": self.mean_disp_m,
            "loa_disp_ptp_m": float(np.ptp(self.loa_disp_m)),
            "max_mesh_force_N": float(self.mesh_force_N.max()),
            "mesh_damping_N_s_per_m": self.mesh_damping_N_s_per_m,
        }
        if curves:
            out.update({
                "time_s": self.time_s, "loa_disp_m": self.loa_disp_m,
                "loa_vel_m_s": self.loa_vel_m_s, "loa_accel_m_s2": self.loa_accel_m_s2,
                "mesh_force_N": self.mesh_force_N,
                "stiffness_N_per_m": self.stiffness_N_per_m,
            })
        return out


@dataclass(frozen=True)
class Receptance:
    """The structure's receptance along g at the mesh harmonics of one speed.

    ``H[n] = gᵀ(K_s − (nω_m)²M + i nω_m C_s)⁻¹ g`` (m/N) for n = 1..N (``H[0]`` unused,
    NaN): supports only, no mesh — so it does not depend on the load or the modification
    and is computed once per speed.
    """

    speed_rpm: float
    mesh_omega: float          # rad/s
    harmonics: int
    H: np.ndarray              # (N+1,) complex


# =========================================================================== model
class DynamicModel:
    """The 12-DOF model (Eqs. 1-20) of one gear pair; matrices and solvers.

    Parameters come from the config (``cfg.supports``, ``cfg.dynamics``) and the blank
    geometry (:class:`~gear_twin.core.geometry.GearGeometry`) for masses and inertias unless
    ``cfg.dynamics`` gives them.

    Attributes (SI): ``m`` (kg), ``Ip`` polar and ``Id`` diametral inertias (kg m²),
    ``Rb`` base radii (m), ``beta`` the projection helix angle (rad), ``phi`` the angle of
    the meshing plane to the y axis (rad, = α_wt), ``m_e`` (Eq. 20, kg), ``xi`` (Eq. 17),
    ``harmonics`` N.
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
        self._mr = np.array(mass_r)
        self._kr = np.array(k_r)
        self._cr = 2.0 * self.zeta * np.sqrt(self._kr * self._mr)   # c = 2 ζ sqrt(k m)
        self._gr = self._reduction().T @ self.projection_vector()
        self._rec_cache: OrderedDict = OrderedDict()

    @classmethod
    def from_config(cls, cfg, geo=None) -> "DynamicModel":
        return cls(cfg, geo)

    # ------------------------------------------------------------------ full 12-DOF
    def projection_vector(self) -> np.ndarray:
        """g (12,) of Eq. 13: y = gᵀx is the approach along the line of action (m)."""
        cb, sb = math.cos(self.beta), math.sin(self.beta)
        cp, sp = math.cos(self.phi), math.sin(self.phi)
        R1, R2 = self.Rb
        return np.array([cb * sp, cb * cp, sb, -R1 * sb * sp, -R1 * sb * cp, R1 * cb,
                         -cb * sp, -cb * cp, -sb, -R2 * sb * sp, -R2 * sb * cp, -R2 * cb])

    def mass_matrix(self) -> np.ndarray:
        """M (12×12, kg / kg m²): diag(m1, m1, m1, Id1, Id1, Ip1, m2, …, Ip2)."""
        d = []
        for i in (0, 1):
            d += [self.m[i]] * 3 + [self.Id[i]] * 2 + [self.Ip[i]]
        return np.diag(d)

    def support_stiffness_matrix(self) -> np.ndarray:
        """K_s (12×12): radial (x, y), axial (z), tilt (θx, θy), no torsional support."""
        sup = self.cfg.supports
        d = []
        for i in (0, 1):
            d += [sup.radial[i]] * 2 + [sup.axial[i]] + [sup.tilt[i]] * 2 + [0.0]
        return np.diag(d)

    def support_damping_matrix(self) -> np.ndarray:
        """C_s (12×12): c = 2 ζ sqrt(k m) per supported DOF (N s/m, N m s/rad)."""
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
        f = np.zeros(12)
        f[5] = torque_Nm
        f[11] = -torque_Nm * self.Rb[1] / self.Rb[0]
        return f

    def rigid_mode(self) -> np.ndarray:
        """The rigid rotation (12,): θ1z = 1/R1, θ2z = 1/R2; K φ = C φ = 0, gᵀφ = 0."""
        phi = np.zeros(12)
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
        T = self._reduction()
        out = {"dof": REDUCED_DOF_NAMES, "T": T, "M": np.diag(self._mr),
               "K_s": np.diag(self._kr), "C_s": np.diag(self._cr), "g": self._gr.copy(),
               "f_per_Nm": T.T @ self.load_vector(1.0)}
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

    def receptance(self, speed_rpm: float, harmonics: int | None = None) -> Receptance:
        """H(n ω_m), n = 1..N, at a pinion speed (cached per (speed, N))."""
        speed = _check_positive("speed_rpm", speed_rpm)
        N = int(harmonics or self.harmonics)
        key = (speed, N)
        rec = self._rec_cache.get(key)
        if rec is None:
            wm = self.z1 * _rpm_to_rad_s(speed)
            H = np.full(N + 1, np.nan + 0j)
            H[1:] = self.structure_receptance(wm * np.arange(1, N + 1))
            H.setflags(write=False)
            rec = Receptance(speed, wm, N, H)
            self._rec_cache[key] = rec
            if len(self._rec_cache) > 64:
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
        """Periodic steady state by harmonic balance (see the module docstring).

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
        torque = _check_positive("torque_Nm", torque_Nm)
        ks = as_stiffness(tvms)
        rec = receptance if receptance is not None else self.receptance(speed_rpm)
        if receptance is not None and abs(rec.speed_rpm - float(speed_rpm)) > 1e-9 * rec.speed_rpm:
            raise ValueError("receptance was computed for another speed")
        N, wm = rec.harmonics, rec.mesh_omega
        Fbar = self.static_force(torque)
        kbar = ks.mean
        cm = self.mesh_damping(kbar)
        Y = _solve_hb(ks.two_sided(2 * N), rec.H, wm, cm, Fbar, N)   # n = -N..N
        Yp = Y[N:]                                                     # n = 0..N
        n = np.arange(N + 1)
        # mesh force harmonics F_n = Σ k_{n−m} Y_m + i n ω c Y_n  (n = 0..N)
        kk = ks.two_sided(2 * N)
        conv = np.convolve(kk, Y)              # index shift: (n) at 3N + n
        Fp = conv[3 * N:4 * N + 1] + 1j * n * wm * cm * Yp
        Ap = -(n * wm) ** 2 * Yp
        rms = math.sqrt(2.0 * float(np.sum(np.abs(Ap[1:]) ** 2)))
        M = int(points or 4 * N)
        if M < 2:
            raise GearTwinError(f"points = {points!r}: must be >= 2")
        y = _synth(Yp, M)
        v = _synth(1j * n * wm * Yp, M)
        a = _synth(Ap, M)
        kgrid = ks.at_phase(np.arange(M) / M)
        F = kgrid * y + cm * v
        Tm = 2 * math.pi / wm
        return SteadyState(
            torque_Nm=torque, speed_rpm=float(speed_rpm), mesh_frequency_Hz=wm / (2 * math.pi),
            time_s=np.arange(M) * Tm / M, loa_disp_m=y, loa_vel_m_s=v, loa_accel_m_s2=a,
            mesh_force_N=F, stiffness_N_per_m=kgrid, static_force_N=Fbar,
            static_deflection_m=Fbar / kgrid, rms_accel_m_s2=rms,
            dynamic_factor=float(F.max() / Fbar), mesh_damping_N_s_per_m=cm,
            harmonics_Y=Yp, harmonics_F=Fp)

    def rms_accel(self, tvms, torque_Nm: float, speed_rpm: float,
                  receptance: Receptance | None = None) -> float:
        """X of Eq. 35 only (m/s²): the fast path of :meth:`steady_state`."""
        torque = _check_positive("torque_Nm", torque_Nm)
        ks = as_stiffness(tvms)
        rec = receptance if receptance is not None else self.receptance(speed_rpm)
        N, wm = rec.harmonics, rec.mesh_omega
        Y = _solve_hb(ks.two_sided(2 * N), rec.H, wm, self.mesh_damping(ks.mean),
                      self.static_force(torque), N)
        n = np.arange(1, N + 1)
        return math.sqrt(2.0 * float(np.sum(np.abs((n * wm) ** 2 * Y[N + 1:]) ** 2)))

    def state_harmonics(self, ss: SteadyState) -> np.ndarray:
        """Harmonics X_n (N+1, 11) of the reduced displacements of a steady state (m, rad).

        x_r,n = −Z_s(nω_m)⁻¹ g_r F_n for n ≠ 0 (Z_s diagonal: supports only); at n = 0 the
        supports carry −g F̄ and q follows from the mean approach Y_0.
        """
        N = ss.harmonics_Y.size - 1
        wm = 2 * math.pi * ss.mesh_frequency_Hz
        n = np.arange(1, N + 1)[:, None]
        Zs = self._kr[None, :] - (n * wm) ** 2 * self._mr[None, :] + \
            1j * n * wm * self._cr[None, :]
        X = np.zeros((N + 1, 11), dtype=complex)
        X[1:] = -self._gr[None, :] * ss.harmonics_F[1:, None] / Zs
        F0 = ss.harmonics_F[0].real
        X[0, :10] = -self._gr[:10] * F0 / self._kr[:10]
        X[0, 10] = (ss.harmonics_Y[0].real - self._gr[:10] @ X[0, :10].real) / self._gr[10]
        return X

    def periodic_state(self, ss: SteadyState, phase: float = 0.0) -> np.ndarray:
        """Reduced state [x_r (11), v_r (11)] of a steady state at a mesh phase (fraction)."""
        X = self.state_harmonics(ss)
        N = X.shape[0] - 1
        wm = 2 * math.pi * ss.mesh_frequency_Hz
        n = np.arange(N + 1)
        e = np.exp(2j * math.pi * n * phase)[:, None]
        e[0] = 0.5
        x = 2.0 * np.real((X * e).sum(axis=0))
        v = 2.0 * np.real((1j * n[:, None] * wm * X * e).sum(axis=0))
        return np.concatenate([x, v])

    # ------------------------------------------------------------------ time domain
    def _first_order(self, torque_Nm: float, k_mean: float):
        """Pieces of ṡ = A0 s + k(t) A1 s + b, s = [x_r, v_r] (22)."""
        g = self._gr
        minv = 1.0 / self._mr
        cm = self.mesh_damping(k_mean)
        n = 11
        A0 = np.zeros((2 * n, 2 * n))
        A0[:n, n:] = np.eye(n)
        A0[n:, :n] = -np.diag(self._kr * minv)
        A0[n:, n:] = -np.diag(self._cr * minv) - cm * (minv[:, None] * np.outer(g, g))
        A1 = np.zeros((2 * n, 2 * n))
        A1[n:, :n] = -(minv[:, None] * np.outer(g, g))
        b = np.zeros(2 * n)
        b[n:] = minv * (self.reduced_matrices()["f_per_Nm"] * torque_Nm)
        return A0, A1, b, cm

    def static_state(self, torque_Nm: float, k_m: float) -> np.ndarray:
        """Reduced state of static equilibrium with a constant mesh stiffness k_m."""
        r = self.reduced_matrices(k_m)
        x = np.linalg.solve(r["K"], r["f_per_Nm"] * torque_Nm)
        return np.concatenate([x, np.zeros(11)])

    def transient(self, tvms, torque_Nm: float, speed_rpm: float, points: int | None = None,
                  rtol: float = 1e-9, atol_scale: float = 1e-10, tol: float = 1e-6,
                  max_periods: int = 4000, chunk: int = 10, method: str = "DOP853",
                  initial=None) -> dict:
        """Reference: integrate the reduced ODE with ``scipy.integrate.solve_ivp`` from
        static equilibrium (mean stiffness) until the periodic state is reached.

        Convergence: the state at successive mesh-period boundaries changes by less than
        ``tol`` relative (displacements and velocities scaled separately) over the last
        period of a ``chunk`` of periods. Returns the last period sampled at M points
        (``time_s``, ``loa_disp_m``, ``loa_vel_m_s``, ``loa_accel_m_s2``, ``mesh_force_N``),
        ``rms_accel_m_s2`` (Eq. 35 over the M points), ``periods`` integrated,
        ``converged``, ``nfev``.
        """

        torque = _check_positive("torque_Nm", torque_Nm)
        speed = _check_positive("speed_rpm", speed_rpm)
        ks = as_stiffness(tvms)
        N = self.harmonics
        M = int(points or 4 * N)
        wm = self.z1 * _rpm_to_rad_s(speed)
        Tm = 2 * math.pi / wm
        A0, A1, b, cm = self._first_order(torque, ks.mean)
        J = ks.max_harmonic
        jj = np.arange(1, J + 1)
        c0 = ks.coeffs[J].real
        cpos = 2.0 * ks.coeffs[J + 1:]
        g = self._gr
        n = 11
        # sparse structure for speed: acceleration = b + A0 s - k minv g (gᵀx)
        minv_g = g / self._mr

        def kfun(t):
            return c0 + np.real(np.exp(1j * wm * t * jj) @ cpos)

        def rhs(t, s):
            ds = A0 @ s + b
            ds[n:] -= kfun(t) * (g @ s[:n]) * minv_g
            return ds

        s = self.static_state(torque, ks.mean) if initial is None else np.array(initial, float)
        Fbar = self.static_force(torque)
        yscale = Fbar / ks.mean
        # absolute tolerances per state: displacement scale y, velocity scale y ω_m
        # (tilts: y / R1)
        xs = np.full(n, yscale)
        xs[[3, 4, 8, 9]] = yscale / self.Rb[0]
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


# =========================================================================== HB kernel
_IDX_CACHE: dict = {}


def _indices(N: int):
    idx = _IDX_CACHE.get(N)
    if idx is None:
        n = np.arange(-N, N + 1)
        D = (n[:, None] - n[None, :]) + 2 * N     # index into k_j, j = -2N..2N
        idx = (n, D)
        _IDX_CACHE[N] = idx
    return idx


def _solve_hb(k2: np.ndarray, H: np.ndarray, wm: float, cm: float, Fbar: float,
              N: int) -> np.ndarray:
    """Harmonics Y_n, n = −N..N, of y from the (2N+1) harmonic-balance system.

    ``k2``: stiffness harmonics k_j, j = −2N..2N; ``H``: structure receptance at n ω_m,
    n = 0..N (H[0] unused).
    """
    n, D = _indices(N)
    A = k2[D]                                   # Toeplitz  k_{n-m}
    Hn = np.empty(2 * N + 1, dtype=complex)
    Hn[N + 1:] = H[1:]
    Hn[:N] = np.conj(H[1:][::-1])
    Hn[N] = 0.0
    A *= Hn[:, None]
    A[np.arange(2 * N + 1), np.arange(2 * N + 1)] += 1.0 + 1j * n * wm * cm * Hn
    A[N, :] = k2[D[N]]                          # mean balance: Σ k_{-m} Y_m = F̄
    rhs = np.zeros(2 * N + 1, dtype=complex)
    rhs[N] = Fbar
    Y = np.linalg.solve(A, rhs)
    # enforce the conjugate symmetry of a real signal (removes round-off asymmetry)
    Y = 0.5 * (Y + np.conj(Y[::-1]))
    return Y


def _synth(cp: np.ndarray, M: int) -> np.ndarray:
    """Real signal c_0 + 2 Re Σ c_n e^{2πi nj/M} at j = 0..M−1 (exact sampling, any M)."""
    N = cp.size - 1
    if M > 2 * N:
        spec = np.zeros(M // 2 + 1, dtype=complex)
        spec[:cp.size] = cp
        return np.fft.irfft(spec * M, M)
    # fold the harmonics onto the M-point grid (aliasing is what sampling does)
    folded = np.zeros(M, dtype=complex)
    np.add.at(folded, np.arange(N + 1) % M, cp)
    np.add.at(folded, (-np.arange(1, N + 1)) % M, np.conj(cp[1:]))
    return np.real(np.fft.ifft(folded) * M)


# =========================================================================== time stepper
class TimeStepper:
    """Fixed-step simulation of the 12-DOF model for the ROS ``gear_dynamics`` node.

    Steps: a fixed fraction of the mesh cycle, ``steps_per_mesh`` = S steps per mesh
    period, so a step lasts ``dt = T_m/S = 60/(speed_rpm z1 S)`` s and the pinion turns
    ``2π/(z1 S)`` rad per step whatever the speed (the mesh phase after ``count`` steps is
    ``(count mod S)/S`` exactly).

    Method (exact in exact arithmetic): the state is split as ``s = s_p(θ) + e`` with
    s_p the harmonic-balance periodic state of the current operating point (known at every
    phase from its harmonics, :meth:`DynamicModel.periodic_state`) and e the deviation,
    which obeys the homogeneous time-periodic equation ``ė = (A0 + k(t) A1) e``. e is
    propagated with precomputed transition matrices Φ_p, one per phase step p, each a
    product of ``substeps`` fourth-order commutator-free Magnus factors (Blanes & Moan:
    ``exp(h(B0/2 + (α2 k1 + α1 k2) A1)) · exp(h(B0/2 + (α1 k1 + α2 k2) A1))`` with k1, k2 at
    the two Gauss points, α1,2 = 1/4 ± √3/6) — stable for any step length and exact for a
    constant stiffness. At constant conditions e decays (damping) and the stepper lands
    on the harmonic-balance state; after a change of torque, speed or TVMS the state
    (displacements, velocities, angles, time) is continuous and e carries the physical
    transient. Transitions depend on (speed, TVMS curve), not on the torque; they are
    cached (the last 8).

    Rigid rotation: imposed by the speed (a speed-controlled drive with a balanced load
    torque T2 = T1 R2/R1); the pinion's rigid angle is 2π·count/(z1 S). True angles (rad,
    each gear positive in its own direction of rotation): ``pinion = rigid + θ1z``,
    ``gear = rigid/i12 + θ2z`` with θ1z = q R1 m_e/I1, θ2z = −q R2 m_e/I2 (Eq. 18, ψ = 0).
    Eq. 36 on these angles, ``δ = Δφ2 − Δφ1/i12``, is the true shaft rotation error
    ``−q/R_b2``, also returned as ``rotation_error_rad`` (what ideal gratings measure; it
    includes the bearings' share of the deflection, not only the tooth approach y). Feed
    ``pinion_angle_rad`` / ``gear_angle_rad`` to the grating model.

    Example
    -------
    >>> from gear_twin.config.loader import load_config
    >>> model = DynamicModel.from_config(load_config())
    >>> st = TimeStepper(model, synthetic_stiffness(48), 250.0, 5000.0, steps_per_mesh=32)
    >>> out = st.advance(64)
    >>> out["time_s"].shape, round(float(out["time_s"][-1]) * 1e3, 4)   # two mesh periods
    ((64,), 1.0909)
    """

    _CACHE_SIZE = 8

    def __init__(self, model: DynamicModel, tvms_curve_N_per_m, torque_Nm: float,
                 speed_rpm: float, steps_per_mesh: int = 64, substeps: int | None = None,
                 initial: str = "periodic") -> None:
        S = int(steps_per_mesh)
        if S < 4:
            raise GearTwinError(f"steps_per_mesh = {steps_per_mesh!r}: must be >= 4")
        if substeps is not None and int(substeps) < 1:
            raise GearTwinError(f"substeps = {substeps!r}: must be >= 1")
        if initial not in ("periodic", "static"):
            raise GearTwinError(f"initial = {initial!r}: must be 'periodic' or 'static'")
        self.model = model
        self.steps_per_mesh = S
        self.substeps = None if substeps is None else int(substeps)
        self.count = 0                 # steps taken; phase index p = count mod S
        self.time_s = 0.0
        self._cache: OrderedDict = OrderedDict()
        self._g = model._gr
        self._minv = 1.0 / model._mr
        self._e = None
        self.set_operating_point(torque_Nm, speed_rpm, tvms_curve_N_per_m)
        if initial == "periodic":
            self._e = np.zeros(22)
        else:
            self._e = model.static_state(self.torque_Nm, self._ks.mean) - self._sp[0]

    # ------------------------------------------------------------------ configuration
    def set_operating_point(self, torque_Nm: float, speed_rpm: float,
                            tvms_curve_N_per_m=None) -> None:
        """Change torque (N·m), speed (rpm) and optionally the TVMS curve (N/m samples at
        phases k/n of a mesh cycle); the state carries on continuously."""
        torque = _check_positive("torque_Nm", torque_Nm)
        speed = _check_positive("speed_rpm", speed_rpm)
        s_now = None if self._e is None else self._state_now()
        if tvms_curve_N_per_m is not None:
            self._ks = as_stiffness(tvms_curve_N_per_m)
        ks = self._ks
        key = (speed, ks.samples.tobytes())
        entry = self._cache.get(key)
        if entry is None:
            entry = self._transitions(ks, speed)
            self._cache[key] = entry
            if len(self._cache) > self._CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        self._Phi, self._dt, self._cm, self._kp = entry
        self.torque_Nm, self.speed_rpm = torque, speed
        self._sp, self._ap = self._periodic_table(ks, torque, speed)
        if s_now is not None:
            self._e = s_now - self._sp[self.count % self.steps_per_mesh]

    def _auto_substeps(self, speed: float) -> int:
        if self.substeps is not None:
            return self.substeps
        wmax = 2 * math.pi * float(self.model.natural_frequencies(self._ks.mean).max())
        dt = 2 * math.pi / (self.model.z1 * _rpm_to_rad_s(speed) * self.steps_per_mesh)
        return int(min(8, max(1, math.ceil(dt * wmax / 1.5))))

    def _transitions(self, ks: MeshStiffness, speed: float):
        """Φ_p (S, 22, 22) of the homogeneous system over phase step p → p+1."""

        model = self.model
        S = self.steps_per_mesh
        ns = self._auto_substeps(speed)
        wm = model.z1 * _rpm_to_rad_s(speed)
        dt = 2 * math.pi / (wm * S)
        A0, A1, _b, cm = model._first_order(0.0, ks.mean)
        n = A0.shape[0]
        h = dt / ns
        r3 = math.sqrt(3.0) / 6.0
        sub = (np.arange(S * ns) + 0.5)[:, None] + np.array([-r3, r3])[None, :]
        k12 = ks.at_phase(sub / (S * ns))                      # Gauss points (S*ns, 2)
        a1, a2 = 0.25 + r3, 0.25 - r3
        kA = a2 * k12[:, 0] + a1 * k12[:, 1]                   # applied second
        kB = a1 * k12[:, 0] + a2 * k12[:, 1]                   # applied first
        EA = expm(h * (0.5 * A0[None] + kA[:, None, None] * A1[None]))
        EB = expm(h * (0.5 * A0[None] + kB[:, None, None] * A1[None]))
        E = (EA @ EB).reshape(S, ns, n, n)
        Phi = E[:, 0].copy()
        for i in range(1, ns):
            Phi = E[:, i] @ Phi
        kp = ks.at_phase(np.arange(S) / S)                      # k at phase p/S
        return Phi, dt, cm, kp

    def _periodic_table(self, ks: MeshStiffness, torque: float, speed: float):
        """Periodic state s_p (S, 22) and its accelerations (S, 11) at phases p/S."""
        model = self.model
        S = self.steps_per_mesh
        ss = model.steady_state(ks, torque, speed, curves=False, points=8)
        Xn = model.state_harmonics(ss)                          # (N+1, 11)
        N = Xn.shape[0] - 1
        wm = 2 * math.pi * ss.mesh_frequency_Hz
        n = np.arange(N + 1)[:, None]
        x = np.stack([_synth(Xn[:, i], S) for i in range(11)], axis=1)
        v = np.stack([_synth(1j * n[:, 0] * wm * Xn[:, i], S) for i in range(11)], axis=1)
        a = np.stack([_synth(-(n[:, 0] * wm) ** 2 * Xn[:, i], S) for i in range(11)], axis=1)
        return np.concatenate([x, v], axis=1), a

    # ------------------------------------------------------------------ stepping
    def _state_now(self) -> np.ndarray:
        return self._sp[self.count % self.steps_per_mesh] + self._e

    @property
    def state(self) -> np.ndarray:
        """Reduced state [x_r (11), v_r (11)] now (copy)."""
        return self._state_now().copy()

    @property
    def dt_s(self) -> float:
        """Length of one step now (s): T_m / S at the current speed."""
        return self._dt

    @property
    def mesh_phase(self) -> float:
        """Mesh phase now, fraction of a mesh cycle in [0, 1)."""
        return (self.count % self.steps_per_mesh) / self.steps_per_mesh

    def advance(self, n_steps: int) -> dict:
        """Advance ``n_steps`` steps; arrays (length n_steps) at the end of each step:

        ``time_s``, ``pinion_angle_rad``, ``gear_angle_rad`` (true angles: rigid rotation
        + torsional vibration, rad), ``rotation_error_rad`` (Eq. 36 on them, = −q/R_b2),
        ``loa_disp_m`` (y = gᵀx, m), ``loa_vel_m_s``, ``loa_accel_m_s2``,
        ``mesh_force_N`` (F = k_m y + c_m ẏ), ``stiffness_N_per_m``, ``mesh_phase``
        (fraction of the mesh cycle at the end of the step).
        """
        n_steps = int(n_steps)
        if n_steps < 0:
            raise GearTwinError(f"n_steps = {n_steps}: must be >= 0")
        S = self.steps_per_mesh
        es = np.empty((n_steps, 22))
        e = self._e
        Phi = self._Phi
        p = self.count % S
        for i in range(n_steps):
            e = Phi[p] @ e
            es[i] = e
            p += 1
            if p == S:
                p = 0
        self._e = e
        counts = self.count + 1 + np.arange(n_steps)
        self.count += n_steps
        times = self.time_s + self._dt * (1 + np.arange(n_steps))
        if n_steps:
            self.time_s = float(times[-1])
        model = self.model
        ph = counts % S
        s = self._sp[ph] + es
        x, v = s[:, :11], s[:, 11:]
        g = self._g
        y = x @ g
        yd = v @ g
        k = self._kp[ph]
        F = k * y + self._cm * yd
        # acceleration of the deviation: −M⁻¹(K_s x_e + C_s v_e + g (k gᵀx_e + c gᵀv_e))
        xe, ve = es[:, :11], es[:, 11:]
        Fe = k * (xe @ g) + self._cm * (ve @ g)
        ae = -(xe * (model._kr * self._minv)[None, :] + ve * (model._cr * self._minv)[None, :]
               + Fe[:, None] * (g * self._minv)[None, :])
        a = (self._ap[ph] + ae) @ g
        q = x[:, 10]
        th1, th2 = model.torsion_angles(q)
        rigid = 2 * math.pi * counts / (model.z1 * S)
        return {
            "time_s": times,
            "pinion_angle_rad": rigid + th1,
            "gear_angle_rad": rigid / model.ratio + th2,
            "rotation_error_rad": model.rotation_error(q),
            "loa_disp_m": y, "loa_vel_m_s": yd, "loa_accel_m_s2": a,
            "mesh_force_N": F, "stiffness_N_per_m": k,
            "mesh_phase": ph / S,
        }
