"""The rig's drive line around the 12-DOF pair: motor rotor, couplings, brake, PI speed loop.

The paper's model (:mod:`.model`) drives the pinion with a constant torque T1 and brakes
the gear with the balanced torque T2 = i12 T1 (a free rigid rotation). On the rig the
pinion shaft is driven through a torsional coupling by a motor whose speed is held by a PI
controller, and the gear shaft drives, through a second coupling, a torque-controlled
brake. The drive-line model adds two rotors to the 12 DOFs of :mod:`.model`::

    x = [x1 … θz1, x2 … θz2 (the pair, 12),  θm (motor), θb (brake)]     (m, rad)

θm positive in the pinion's direction of rotation, θb in the gear's (the gear convention
of :mod:`.model`). With J_m, J_b the rotor inertias, k_1, k_2 the coupling stiffnesses
(motor–pinion, gear–brake) and c_i = 2 ζ_c sqrt(k_i J_a J_b/(J_a + J_b)) their dampers:

    J_m θ̈m + c_1 (θ̇m − θ̇z1) + k_1 (θm − θz1) = T_m
    I_1 θ̈z1 + … + c_1 (θ̇z1 − θ̇m) + k_1 (θz1 − θm) = −F R_b1 cos β     (mesh, Eq. 13)
    I_2 θ̈z2 + … + c_2 (θ̇z2 − θ̇b) + k_2 (θz2 − θb) = +F R_b2 cos β
    J_b θ̈b + c_2 (θ̇b − θ̇z2) + k_2 (θb − θz2) = −T_b

Drive: a PI speed controller on the motor speed, ``T_m = k_p (ω_ref − θ̇m) + k_i z + T_ff``
with ``ż = ω_ref − θ̇m`` (T_ff: the motor torque ripple Σ A_j sin(o_j θm), and without
the PI the whole motor torque). Brake: ideal torque control, T_b = i12 T1 (its set-point).
Rigid speed of the loop (all shafts turning together, referred to the motor):
``J = J_m + I_1 + (I_2 + J_b)/i12²``, so the closed speed loop is the second-order
``ω/ω_ref = (k_p s + k_i)/(J s² + k_p s + k_i)`` (ω_n² = k_i/J, 2ζω_n = k_p/J).

Periodic steady state at a constant speed: the PI acts on a harmonic n ω_m (ω ≠ 0) as a
torsional spring k_i and damper k_p on θm, so the structure receptance along g is

    H(ω) = gᵀ (K_s − ω² M + iω C_s)⁻¹ g,    14 × 14, couplings and PI included,

and the harmonic balance of :mod:`.harmonic_balance` applies unchanged (the mean mesh
force is still F̄ = T1/(R_b1 cos β): the brake holds i12 T1 and the PI the speed). With
k_1 = k_2 = 0 and the PI off, H is the paper's pair receptance exactly (the rotors are
disconnected); with infinitely stiff couplings it is the pair with the rotor inertias
added to the blanks (tests).

With ``dynamics.model: shafts`` the couplings and rotors are the shafts' own (the
``shafts:`` section puts ``drive_line.input_coupling`` / ``output_coupling`` and the rotor
inertias at ``coupling_at_mm``, :mod:`.shafts`): the coordinates are the reduced shafts'
(the 12 gear-node DOFs, then the retained interior modes; both rigid rotations kept), M,
K_s, C_s their reduced matrices (damping: the bearings' and the modal 2ζω of
``supports.damping_ratio``, no separate coupling dampers), and the angles of pinion, gear,
motor and brake are rows ``sel`` of the reduction. The time steppers work in the Ritz
basis of :mod:`.shafts_time` (modes below ``shafts.frequency_limit_Hz`` + the static
residuals of the loads g, motor and brake); the harmonic balance keeps every coordinate.

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.dynamics.stiffness import synthetic_stiffness
>>> cfg = load_config()
>>> dl = DriveLineModel.from_config(cfg)
>>> k = synthetic_stiffness(48, mean=4.5e8, ripple=0.08)
>>> dl.rms_accel(k, 250.0, 5000.0) > 0
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import eigh

from gear_twin.config.schema import Config, DriveLineConfig
from gear_twin.core.dynamics.harmonic_balance import Receptance, SteadyState, periodic_response
from gear_twin.core.dynamics.model import DynamicModel, check_positive
from gear_twin.core.dynamics.shafts_time import first_order as general_first_order
from gear_twin.core.dynamics.shafts_time import ritz_basis
from gear_twin.core.dynamics.stiffness import as_stiffness
from gear_twin.errors import GearTwinError
from gear_twin.units import rpm_to_rad_s

#: DOF names of the drive-line model (the pair's 12, then motor and brake)
DRIVE_LINE_DOF_NAMES = ("x1", "y1", "z1", "thx1", "thy1", "thz1",
                        "x2", "y2", "z2", "thx2", "thy2", "thz2", "thm", "thb")
#: indices of the torsional DOFs
PINION, GEAR, MOTOR, BRAKE = 5, 11, 12, 13
NDOF = 14
#: first-order state size: x (14), v (14), the PI integrator z (1)
NSTATE = 2 * NDOF + 1


@dataclass(frozen=True)
class DriveLineMatrices:
    """M, K_s, C_s (n × n, supports + couplings, no mesh, no PI; lumped n = 14), g (n,),
    the PI gains (kp N m s/rad, ki N m/rad; 0 when the PI is off) and ``sel`` (4 × n):
    the angles of pinion, gear, motor and brake are ``sel @ x``."""

    M: np.ndarray
    K_s: np.ndarray
    C_s: np.ndarray
    g: np.ndarray
    kp: float
    ki: float
    sel: np.ndarray = None


class DriveLineModel:
    """The 12-DOF pair of ``model`` with motor rotor, couplings, brake and PI (module doc).

    ``dl`` the drive-line parameters (``cfg.drive_line``); ``pi`` False: the drive is torque
    controlled (no speed loop, the paper's loading)."""

    def __init__(self, model: DynamicModel, dl: DriveLineConfig, pi: bool = True) -> None:
        if dl is None:
            raise GearTwinError("drive_line: the config has no drive_line section")
        self.model = model
        self.dl = dl
        self.pi = bool(pi)
        Jm, Jb = float(dl.motor_inertia), float(dl.brake_inertia)
        if Jm <= 0 or Jb <= 0:
            raise GearTwinError(f"drive_line.motor_inertia_kg_m2 / brake_inertia_kg_m2 = "
                                f"{Jm!r} / {Jb!r}: must be > 0")
        kp, ki = (float(dl.speed_kp), float(dl.speed_ki)) if self.pi else (0.0, 0.0)
        M, K, C, g, sel = (_lumped if model.system is None else _shafts)(model, dl)
        self.matrices = DriveLineMatrices(M, K, C, g, kp, ki, sel)
        self.n = g.size
        r = self.rigid_mode()
        #: J of the rigid rotation referred to the pinion (= J_m + I_1 + (I_2 + J_b)/i12²)
        self.rigid_inertia = float(r @ M @ r)
        #: the time steppers' basis (n × m; None: the coordinates themselves, lumped)
        self.time_basis = None if model.system is None else ritz_basis(
            K, M, np.column_stack([g, sel[2], sel[3]]), model.cfg.shafts.frequency_limit_Hz)
        self._rec_cache: dict = {}

    @classmethod
    def from_config(cls, cfg: Config, geo=None, pi: bool = True) -> DriveLineModel:
        return cls(DynamicModel(cfg, geo), cfg.drive_line, pi)

    def with_params(self, pi: bool | None = None, **changes) -> DriveLineModel:
        """The same pair with some drive-line fields replaced (``input_coupling=…``;
        shafts: the shafts rebuilt with them, their couplings are the shafts' own)."""
        dl, model = replace(self.dl, **changes), self.model
        if model.system is not None:
            model = DynamicModel(replace(model.cfg, drive_line=dl), model.geo)
        return DriveLineModel(model, dl, self.pi if pi is None else pi)

    # ------------------------------------------------------------------ frequency domain
    def dynamic_stiffness(self, omega) -> np.ndarray:
        """Z(ω) = K_s − ω²M + iω C_s with the PI as spring k_i / damper k_p on θm
        (…, n, n), no mesh."""
        w = np.asarray(omega, dtype=float)[..., None, None]
        m = self.matrices
        Z = m.K_s - w ** 2 * m.M + 1j * w * m.C_s
        Z += (m.ki + 1j * w * m.kp) * np.outer(m.sel[2], m.sel[2])
        return Z

    def structure_receptance(self, omega) -> np.ndarray:
        """H(ω) = gᵀ Z(ω)⁻¹ g (m/N), ω ≠ 0: the structure without the mesh along g."""
        Z = self.dynamic_stiffness(omega)
        g = self.matrices.g.astype(complex)
        sol = np.linalg.solve(Z, np.broadcast_to(g, Z.shape[:-1])[..., None])[..., 0]
        return sol @ g

    def receptance(self, speed_rpm: float, harmonics: int | None = None) -> Receptance:
        """H(n ω_m), n = 1..N, at a pinion speed (the harmonic-balance input; cached)."""
        speed = check_positive("speed_rpm", speed_rpm)
        N = int(harmonics or self.model.harmonics)
        key = (speed, N)
        rec = self._rec_cache.get(key)
        if rec is None:
            wm = self.model.z1 * rpm_to_rad_s(speed)
            H = np.full(N + 1, np.nan + 0j)
            H[1:] = self.structure_receptance(wm * np.arange(1, N + 1))
            rec = Receptance(speed, wm, N, H)
            if len(self._rec_cache) > 256:
                self._rec_cache.clear()
            self._rec_cache[key] = rec
        return rec

    def steady_state(self, tvms, torque_Nm: float, speed_rpm: float,
                     points: int | None = None) -> SteadyState:
        """Periodic steady state at a constant speed (harmonic balance, :mod:`.harmonic_balance`)."""
        torque = check_positive("torque_Nm", torque_Nm)
        ks = as_stiffness(tvms)
        m = self.model
        return periodic_response(ks, self.receptance(speed_rpm), m.static_force(torque),
                                 m.mesh_damping(ks.mean), torque, float(speed_rpm), points)

    def rms_accel(self, tvms, torque_Nm: float, speed_rpm: float) -> float:
        """X of Eq. 35 (m/s²) with the drive line (:meth:`steady_state`)."""
        return self.steady_state(tvms, torque_Nm, speed_rpm).rms_accel_m_s2

    def rotation_error_harmonics(self, ss: SteadyState, harmonics) -> np.ndarray:
        """Complex harmonics δ_n (rad of the gear) of Eq. 36 on the true shaft angles,
        δ = θz2 − θz1/i12, at mesh harmonics ``harmonics`` (≥ 1) of a steady state: the
        structure's displacements x_n = −Z(nω_m)⁻¹ g F_n under the mesh-force harmonics
        F_n (Eq. 13), δ_n = x_n,θz2 − x_n,θz1 / i12."""
        n = np.asarray(harmonics, dtype=int)
        wm = 2 * math.pi * ss.mesh_frequency_Hz
        Z = self.dynamic_stiffness(n * wm)
        g = self.matrices.g.astype(complex)
        x = -np.linalg.solve(Z, (g[None, :] * ss.harmonics_F[n][:, None])[..., None])[..., 0]
        return x @ self.matrices.sel[1] - x @ self.matrices.sel[0] / self.model.ratio

    def natural_frequencies(self, k_m: float) -> np.ndarray:
        """Undamped natural frequencies (Hz) with a constant mesh k_m, the PI's k_i as a
        spring on θm (a zero rigid mode when the PI is off)."""
        m = self.matrices
        K = m.K_s + float(k_m) * np.outer(m.g, m.g) + m.ki * np.outer(m.sel[2], m.sel[2])
        w2 = eigh(K, m.M, eigvals_only=True)
        return np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi)

    # ------------------------------------------------------------------ time domain
    def time_system(self):
        """(M, K_s, C_s, g, sel) in the time steppers' coordinates: lumped the 14 DOFs,
        shafts the Ritz basis ``time_basis`` V (x = V η, :mod:`.shafts_time`)."""
        m, V = self.matrices, self.time_basis
        if V is None:
            return m.M, m.K_s, m.C_s, m.g, m.sel
        return V.T @ m.M @ V, V.T @ m.K_s @ V, V.T @ m.C_s @ V, V.T @ m.g, m.sel @ V

    def first_order(self, k_mean: float):
        """(A0, A1, B, c_m) of ṡ = (A0 + k_m(t) A1) s + B u on s = [x, v, z] (2n + 1, in
        the coordinates of :meth:`time_system`), u = [ω_ref (rad/s), T_ff (N m, on the
        motor), T_b (N m, the brake)]."""
        M, K, C, g, sel = self.time_system()
        kp, ki = self.matrices.kp, self.matrices.ki
        n = g.size
        Minv = np.linalg.inv(M)
        cm = self.model.mesh_damping(k_mean)
        a0, a1 = general_first_order(M, K, C, g, cm)
        A0 = np.zeros((2 * n + 1, 2 * n + 1))
        A0[:2 * n, :2 * n] = a0
        mm, mb = Minv @ sel[2], Minv @ sel[3]
        A0[n:2 * n, n:2 * n] -= kp * np.outer(mm, sel[2])  # PI: −kp θ̇m
        A0[n:2 * n, 2 * n] += ki * mm                      # PI: +ki z
        A0[2 * n, n:2 * n] = -sel[2]                       # ż = ω_ref − θ̇m
        A1 = np.zeros_like(A0)
        A1[:2 * n, :2 * n] = a1
        B = np.zeros((2 * n + 1, 3))
        B[n:2 * n, 0] = kp * mm
        B[2 * n, 0] = 1.0
        B[n:2 * n, 1] = mm
        B[n:2 * n, 2] = -mb
        return A0, A1, B, cm

    def static_state(self, torque_Nm: float, k_m: float, speed_rad_s: float = 0.0,
                     pinion_angle_rad: float = 0.0) -> np.ndarray:
        """State [x, v, z] (full coordinates) of a steady rotation at ``speed_rad_s``
        (pinion) under T1 and T_b = i12 T1 with a constant mesh k_m: the static deflection
        (pinion angle ``pinion_angle_rad``), all shafts at the kinematic speeds, the PI
        integrator holding T1 (z = T1/k_i; with the PI off the motor torque is T1 itself)."""
        m, model, n = self.matrices, self.model, self.n
        K = m.K_s + float(k_m) * np.outer(m.g, m.g)
        f = m.sel[2] * torque_Nm - m.sel[3] * torque_Nm * model.ratio
        r = self.rigid_mode()
        # K is singular along the rigid mode: solve with the pinion angle fixed
        keep = [i for i in range(n) if i != PINION]
        x = np.zeros(n)
        x[keep] = np.linalg.solve(K[np.ix_(keep, keep)], f[keep])
        x += pinion_angle_rad * r
        s = np.zeros(2 * n + 1)
        s[:n] = x
        s[n:2 * n] = speed_rad_s * r
        s[2 * n] = torque_Nm / m.ki if m.ki > 0 else 0.0
        return s

    def to_time(self, s: np.ndarray) -> np.ndarray:
        """[η, η̇, z] of a full state [x, v, z] (V M-orthonormal: η = Vᵀ M x)."""
        V = self.time_basis
        if V is None:
            return np.array(s, dtype=float)
        n, P = self.n, V.T @ self.matrices.M
        return np.concatenate([P @ s[:n], P @ s[n:2 * n], s[2 * n:]])

    def rigid_mode(self) -> np.ndarray:
        """Rigid rotation per rad of the pinion: θm = θz1 = 1, θz2 = θb = 1/i12 (shafts:
        the gear nodes' θz, which the constraint modes carry to every node and rotor)."""
        r = np.zeros(self.n)
        r[[PINION]] = 1.0
        r[[GEAR]] = 1.0 / self.model.ratio
        if self.model.system is None:
            r[MOTOR], r[BRAKE] = 1.0, 1.0 / self.model.ratio
        return r

    def speed_loop(self) -> dict:
        """The rigid speed loop: J (kg m², referred to the motor), ω_n (rad/s), ζ."""
        J = self.rigid_inertia
        m = self.matrices
        wn = math.sqrt(m.ki / J) if m.ki > 0 else 0.0
        zeta = m.kp / (2 * J * wn) if wn > 0 else math.nan
        return {"inertia_kg_m2": J, "omega_n_rad_s": wn, "zeta": zeta}


def pi_step_response(t, J: float, kp: float, ki: float) -> np.ndarray:
    """Closed-form unit step response of ω/ω_ref = (k_p s + k_i)/(J s² + k_p s + k_i):
    ``1 − e^{−σt}(cos ω_d t − (σ/ω_d) sin ω_d t)``, σ = k_p/2J, ω_d² = k_i/J − σ²
    (underdamped; critically/overdamped by the real-root form)."""
    t = np.asarray(t, dtype=float)
    a, b = kp / J, ki / J
    sigma = a / 2
    d = b - sigma ** 2
    if d > 0:
        wd = math.sqrt(d)
        return 1 - np.exp(-sigma * t) * (np.cos(wd * t) - sigma / wd * np.sin(wd * t))
    if d == 0:
        return 1 - np.exp(-sigma * t) * (1 - sigma * t)
    r = math.sqrt(-d)
    s1, s2 = -sigma + r, -sigma - r            # 1/s − s/((s − s1)(s − s2))
    return 1 - (s1 * np.exp(s1 * t) - s2 * np.exp(s2 * t)) / (s1 - s2)


def _lumped(model, dl):
    """(M, K_s, C_s, g, sel) of the 12-DOF pair + motor and brake rotors (14 DOFs)."""
    I1, I2 = model.Ip
    Jm, Jb = float(dl.motor_inertia), float(dl.brake_inertia)
    k1, k2 = float(dl.input_coupling), float(dl.output_coupling)
    M = np.zeros((NDOF, NDOF))
    M[:12, :12] = model.mass_matrix()
    M[MOTOR, MOTOR], M[BRAKE, BRAKE] = Jm, Jb
    K = np.zeros((NDOF, NDOF))
    K[:12, :12] = model.support_stiffness_matrix()
    C = np.zeros((NDOF, NDOF))
    C[:12, :12] = model.support_damping_matrix()
    zc = float(dl.coupling_damping_ratio)
    for (a, b, k, Ja, Jb_) in ((MOTOR, PINION, k1, Jm, I1), (GEAR, BRAKE, k2, I2, Jb)):
        c = 2.0 * zc * math.sqrt(k * Ja * Jb_ / (Ja + Jb_))
        for mat, v in ((K, k), (C, c)):
            mat[a, a] += v
            mat[b, b] += v
            mat[a, b] -= v
            mat[b, a] -= v
    g = np.zeros(NDOF)
    g[:12] = model.projection_vector()
    return M, K, C, g, np.eye(NDOF)[[PINION, GEAR, MOTOR, BRAKE]]


def _shafts(model, dl):
    """(M, K_s, C_s, g, sel) of the reduced shafts with their couplings and rotors."""
    sysm = model.system
    for s, key in zip(sysm.shafts, ("pinion", "gear")):
        if s.K.shape[0] % 6 == 0:
            raise GearTwinError(f"shafts.{key}.coupling_at_mm = None: the drive line needs "
                                f"the {key} shaft's coupling to its machine rotor")
    sel = np.zeros((4, sysm.size))
    sel[0, PINION], sel[1, GEAR] = 1.0, 1.0
    sel[2:] = sysm.drive_rows
    return sysm.M, sysm.K_s, sysm.C_s, sysm.g, sel
