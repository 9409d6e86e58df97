"""Periodic steady state of the 12-DOF model by harmonic balance in the mesh harmonics.

The structure without the mesh is diagonal, so its receptance along g is closed form,
``H(ω) = gᵀ(K_s − ω²M + iωC_s)⁻¹g = Σ_i g_i² / (k_i − ω² m_i + iω c_i)`` (the q term is
the free mass, ``cos²β / (−ω² m_e)``; :meth:`.model.DynamicModel.receptance`). The whole
11-DOF problem collapses to the single coordinate y = gᵀx: with Y_n the harmonics of y
at n ω_m (ω_m = z1 Ω, the mesh frequency) and k_j those of the mesh stiffness,

* n ≠ 0: ``Y_n + H(nω_m) [Σ_m k_{n−m} Y_m + i n ω_m c_m Y_n] = 0``,
* n = 0: ``Σ_m k_{−m} Y_m = F̄ = T1/(R1 cos β)`` (the mean of Eq. 19: the free rotation
  cannot carry a mean force; this removes the zero-frequency rigid-body mode).

A (2N+1) Toeplitz-plus-diagonal complex system for N = ``cfg.dynamics.harmonics``
(:func:`solve_harmonics`). H(nω_m) depends only on the speed (not on the load or the
modification): it is computed once per speed (:class:`Receptance`) and reused. Why
harmonic balance and not shooting: the periodic state is one small linear solve whose
size does not depend on the number of DOFs, no transient has to decay, no monodromy
matrix (22 integrations per period) has to be built, and the cost is the same at every
speed. The price is the truncation at N harmonics: the mesh stiffness is band-limited by
construction (:mod:`.stiffness`) and the response harmonics decay like 1/n² above the
highest natural frequency, so N = 48 is converged to < 0.1 % in RMS acceleration for the
default pair (tests).

The mesh force harmonics are ``F_n = Σ_m k_{n−m} Y_m + i n ω_m c_m Y_n`` (Eq. 13).

Consistent tangent form (``ltca.stiffness_definition: tangent``; the stiffness carries an
excitation e, :attr:`.stiffness.MeshStiffness.excitation`): F = k_tan (y − e) + c_m ẏ with
e = Z − F̄/k_tan (Z the static approach at the load), so the static state is y = Z. With
s_n = Σ_m k_{n−m} e_m the harmonics of k·e the system gets the right-hand side
``Y_n + H_n [Σ k_{n−m} Y_m + i n ω_m c_m Y_n] = H_n s_n`` (n ≠ 0) and
``Σ k_{−m} Y_m = F̄ + s_0``; F_n loses s_n. A stiffness that does not depend on the load
(Z = F/k) has e = 0: the secant and tangent forms are then the same (tested).

RMS acceleration (Eq. 35, with Ÿ = d²y/dt² as the text says — DESIGN.md §4):
``X = sqrt(mean_M Ÿ²)`` over M equidistant points of a mesh period. Ÿ of a periodic
response has zero mean, so removing the mean or not is the same; X is computed from the
harmonics by Parseval, ``X² = 2 Σ_{n≥1} |(nω_m)² Y_n|²``, which equals the M-point
formula exactly for every M > 2N (:func:`synthesize` samples the curves exactly).

Band-limited objective (option, ``objective.mesh_harmonics`` = N_b, default all): the
response is still solved with all N harmonics, but X keeps only the mesh harmonics
1..N_b, ``X_b² = 2 Σ_{1≤n≤N_b} |(nω_m)² Y_n|²`` (:func:`band_rms`); N_b ≥ N is the full X.
The share of X² per harmonic and the amplification per harmonic are in :mod:`.decomposition`.

>>> Y = solve_harmonics(np.array([0, 0, 4e8, 0, 0], complex),
...                     np.array([np.nan, -1e-9 + 0j]), 1e3, 0.0, 400.0, 1)
>>> bool(np.allclose(Y, [0, 1e-6, 0]))     # constant stiffness: Y_0 = F̄/k, no ripple
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gear_twin.core.dynamics.stiffness import MeshStiffness
from gear_twin.errors import GearTwinError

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

    def to_dict(self, curves: bool = True) -> dict:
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


_IDX_CACHE: dict = {}


def _indices(N: int):
    idx = _IDX_CACHE.get(N)
    if idx is None:
        n = np.arange(-N, N + 1)
        D = (n[:, None] - n[None, :]) + 2 * N     # index into k_j, j = -2N..2N
        idx = (n, D)
        _IDX_CACHE[N] = idx
    return idx


def solve_harmonics(k2: np.ndarray, H: np.ndarray, wm: float, cm: float, Fbar: float,
              N: int, ke: np.ndarray | None = None) -> np.ndarray:
    """Harmonics Y_n, n = −N..N, of y from the (2N+1) harmonic-balance system.

    ``k2``: stiffness harmonics k_j, j = −2N..2N; ``H``: structure receptance at n ω_m,
    n = 0..N (H[0] unused); ``ke``: harmonics s_n (n = −N..N, N) of k·e of the tangent
    form (None: secant, no excitation).

    Solved in real form (``REAL_FORM``, :func:`_solve_real`): a real signal has
    Y_−n = conj(Y_n), so with Y_n = a_n + i b_n (n = 1..N) and Y_0 real,
    ``Σ_m k_{n−m} Y_m = k_n Y_0 + Σ_{m≥1} (k_{n−m} + k_{n+m}) a_m + i (k_{n−m} − k_{n+m}) b_m``;
    the equations n = 1..N split into real and imaginary parts (those of n < 0 are their
    conjugates) and the mean balance n = 0 reads
    ``k_0 Y_0 + Σ_m (2 Re k_m a_m + 2 Im k_m b_m) = F̄ + s_0``: one real (2N+1) LU instead
    of a complex one (X of the 7 default conditions 0.78 against 1.35 ms, CPU time,
    shared machine). X within 1e-12 relative of an extended-precision refined solve
    (test_robust.py); the complex double solve (``REAL_FORM`` False, the reference) is
    off it by up to 5.4e-7 where the system is ill-conditioned (cond ~2e9: the robust
    nodes of the robust optimum at 350 N·m), the real form by 2e-16 there.
    """
    if REAL_FORM:
        Yp = _solve_real(k2, H, float(wm), float(cm), float(Fbar), N, ke)
        return np.concatenate([np.conj(Yp[:0:-1]), Yp])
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
    if ke is not None:
        rhs[:] = Hn * ke
        rhs[N] = ke[N]
    rhs[N] += Fbar
    Y = np.linalg.solve(A, rhs)
    # enforce the conjugate symmetry of a real signal (removes round-off asymmetry)
    Y = 0.5 * (Y + np.conj(Y[::-1]))
    return Y


def synthesize(cp: np.ndarray, M: int) -> np.ndarray:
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


def band_rms(accel_harmonics: np.ndarray, band: int | None = None) -> float:
    """X (m/s²) from the one-sided acceleration harmonics A_n, n = 0..N, by Parseval,
    ``sqrt(2 Σ_{n=1}^{min(N_b, N)} |A_n|²)``; ``band`` N_b None: all harmonics."""
    hi = accel_harmonics.size if band is None else min(int(band) + 1, accel_harmonics.size)
    if hi < 2:
        raise GearTwinError(f"objective.mesh_harmonics = {band!r}: must be >= 1")
    return math.sqrt(2.0 * float(np.sum(np.abs(accel_harmonics[1:hi]) ** 2)))
def tangent_excitation(ks: MeshStiffness, kk: np.ndarray, N: int) -> np.ndarray | None:
    """s_n = Σ_m k_{n−m} e_m, n = −N..N, of the tangent form's excitation (or None)."""
    e2 = ks.excitation_two_sided(2 * N)
    if e2 is None:
        return None
    return np.convolve(kk, e2)[3 * N:5 * N + 1]


def periodic_response(ks: MeshStiffness, rec: Receptance, static_force_N: float,
                      mesh_damping: float, torque_Nm: float, speed_rpm: float,
                      points: int | None = None, band: int | None = None) -> SteadyState:
    """The periodic steady state on the stiffness ``ks`` with the receptance ``rec`` of
    the speed, the mean force F̄ = ``static_force_N`` (N) and c_m = ``mesh_damping``
    (N s/m); curves at M = ``points`` (default 4N) instants of a mesh period;
    ``rms_accel_m_s2`` over the mesh harmonics 1..``band`` (None: all, Eq. 35)."""
    N, wm = rec.harmonics, rec.mesh_omega
    Fbar, cm = static_force_N, mesh_damping
    kk = ks.two_sided(2 * N)
    ke = tangent_excitation(ks, kk, N)
    Y = solve_harmonics(kk, rec.H, wm, cm, Fbar, N, ke)          # n = -N..N
    Yp = Y[N:]                                                     # n = 0..N
    n = np.arange(N + 1)
    # mesh force harmonics F_n = Σ k_{n−m} Y_m + i n ω c Y_n  (n = 0..N)
    conv = np.convolve(kk, Y)              # index shift: (n) at 3N + n
    Fp = conv[3 * N:4 * N + 1] + 1j * n * wm * cm * Yp
    if ke is not None:
        Fp = Fp - ke[N:]
    Ap = -(n * wm) ** 2 * Yp
    rms = band_rms(Ap, band)
    M = int(points or 4 * N)
    if M < 2:
        raise GearTwinError(f"points = {points!r}: must be >= 2")
    y = synthesize(Yp, M)
    v = synthesize(1j * n * wm * Yp, M)
    a = synthesize(Ap, M)
    kgrid = ks.at_phase(np.arange(M) / M)
    egrid = 0.0 if ke is None else synthesize(ks.excitation_two_sided(N)[N:], M)
    F = kgrid * (y - egrid) + cm * v
    Tm = 2 * math.pi / wm
    return SteadyState(
        torque_Nm=torque_Nm, speed_rpm=speed_rpm, mesh_frequency_Hz=wm / (2 * math.pi),
        time_s=np.arange(M) * Tm / M, loa_disp_m=y, loa_vel_m_s=v, loa_accel_m_s2=a,
        mesh_force_N=F, stiffness_N_per_m=kgrid, static_force_N=Fbar,
        static_deflection_m=Fbar / kgrid + egrid, rms_accel_m_s2=rms,
        dynamic_factor=float(F.max() / Fbar), mesh_damping_N_s_per_m=cm,
        harmonics_Y=Yp, harmonics_F=Fp)


def rms_acceleration(ks: MeshStiffness, rec: Receptance, static_force_N: float,
                     mesh_damping: float, band: int | None = None) -> float:
    """X of Eq. 35 only (m/s²), by Parseval from the harmonics 1..``band`` (None: all):
    the fast path of :func:`periodic_response`."""
    N, wm = rec.harmonics, rec.mesh_omega
    kk = ks.two_sided(2 * N)
    Y = solve_harmonics(kk, rec.H, wm, mesh_damping, static_force_N, N,
                        tangent_excitation(ks, kk, N))
    n = np.arange(N + 1)
    return band_rms(-(n * wm) ** 2 * Y[N:], band)


#: :func:`solve_harmonics` solves the real form of the system (False: the complex
#: (2N+1) system, the reference of the bench and the tests)
REAL_FORM = True


_REAL_IDX: dict = {}


def _real_indices(N: int):
    """(n, n − m + 2N, n + m + 2N, diagonal) for n, m = 1..N, cached per N."""
    idx = _REAL_IDX.get(N)
    if idx is None:
        n = np.arange(1, N + 1)
        idx = _REAL_IDX[N] = (n, n[:, None] - n[None, :] + 2 * N,
                              n[:, None] + n[None, :] + 2 * N, np.arange(N))
    return idx


def _solve_real(kk: np.ndarray, H: np.ndarray, wm: float, cm: float, Fbar: float, N: int,
                ke: np.ndarray | None) -> np.ndarray:
    """Y_n, n = 0..N (complex, one-sided), of the system of :func:`solve_harmonics` (same
    arguments) from its real form (its docstring)."""
    n, im, ip, d = _real_indices(N)
    km, kp = kk[im], kk[ip]
    Hn = H[1:]
    A = np.empty((2 * N + 1, 2 * N + 1))
    Ca = Hn[:, None] * (km + kp)                      # coefficients of a_m
    nwc = n * (wm * cm) * Hn
    Ca[d, d] += 1.0 + 1j * nwc
    A[1:N + 1, 1:N + 1], A[N + 1:, 1:N + 1] = Ca.real, Ca.imag
    Cb = (1j * Hn)[:, None] * (km - kp)               # coefficients of b_m
    Cb[d, d] += 1j - nwc
    A[1:N + 1, N + 1:], A[N + 1:, N + 1:] = Cb.real, Cb.imag
    C0 = Hn * kk[n + 2 * N]
    A[1:N + 1, 0], A[N + 1:, 0] = C0.real, C0.imag
    A[0, 0] = kk[2 * N].real
    A[0, 1:N + 1] = 2.0 * kk[2 * N + 1:3 * N + 1].real
    A[0, N + 1:] = 2.0 * kk[2 * N + 1:3 * N + 1].imag
    rhs = np.zeros(2 * N + 1)
    rhs[0] = Fbar
    if ke is not None:
        hs = Hn * ke[N + 1:]
        rhs[0] += ke[N].real
        rhs[1:N + 1], rhs[N + 1:] = hs.real, hs.imag
    x = np.linalg.solve(A, rhs)
    Y = np.empty(N + 1, dtype=complex)
    Y[0] = x[0]
    Y[1:] = x[1:N + 1] + 1j * x[N + 1:]
    return Y


def state_harmonics(model, ss: SteadyState) -> np.ndarray:
    """Harmonics X_n (N+1, n_r) of the reduced displacements of a steady state (m, rad)
    of ``model`` (a :class:`~gear_twin.core.dynamics.model.DynamicModel`; lumped: the 11
    DOFs, shafts: the modal coordinates).

    x_r,n = −Z_s(nω_m)⁻¹ g_r F_n for n ≠ 0 (Z_s = K_s,r − (nω_m)² M_r + i nω_m C_s,r,
    diagonal: supports only); at n = 0 the supports carry the drive torques' load f T1
    (shafts: the couplings' wind-up; lumped: none, the torques act on q alone) and −g F̄,
    and the rigid coordinate q (the one without support stiffness) follows from the mean
    approach Y_0.
    """
    g, m = model.reduced_projection, model.reduced_mass
    k, c = model.reduced_support_stiffness, model.reduced_support_damping
    N = ss.harmonics_Y.size - 1
    wm = 2 * math.pi * ss.mesh_frequency_Hz
    n = np.arange(1, N + 1)[:, None]
    Zs = k[None, :] - (n * wm) ** 2 * m[None, :] + 1j * n * wm * c[None, :]
    X = np.zeros((N + 1, k.size), dtype=complex)
    X[1:] = -g[None, :] * ss.harmonics_F[1:, None] / Zs
    F0 = ss.harmonics_F[0].real
    sup = k > 0
    q = int(np.flatnonzero(~sup)[0])
    f = model.reduced_matrices()["f_per_Nm"] * ss.torque_Nm
    X[0, sup] = (f[sup] - g[sup] * F0) / k[sup]
    X[0, q] = (ss.harmonics_Y[0].real - g[sup] @ X[0, sup].real) / g[q]
    return X


def periodic_state(model, ss: SteadyState, phase: float = 0.0) -> np.ndarray:
    """Reduced state [x_r, v_r] of a steady state of ``model`` at a mesh phase
    (fraction of a mesh cycle): ``x_r(θ) = Σ_n X_n e^{inθ}`` and its time derivative."""
    X = state_harmonics(model, ss)
    N = X.shape[0] - 1
    wm = 2 * math.pi * ss.mesh_frequency_Hz
    n = np.arange(N + 1)
    e = np.exp(2j * math.pi * n * phase)[:, None]
    e[0] = 0.5
    x = 2.0 * np.real((X * e).sum(axis=0))
    v = 2.0 * np.real((1j * n[:, None] * wm * X * e).sum(axis=0))
    return np.concatenate([x, v])
