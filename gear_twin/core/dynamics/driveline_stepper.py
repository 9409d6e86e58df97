"""Fixed-time-step simulation of the drive-line model (:mod:`.driveline`): the run-up plant.

The state s = [x, v, z] (lumped: 14 + 14 + 1; shafts: the Ritz coordinates of
:meth:`.driveline.DriveLineModel.time_system`) obeys ``ṡ = (A0 + k_m(t) A1) s + B u(t)`` with the
inputs u = [ω_ref, T_ff, T_b] (the speed set-point of the PI, the feed-forward motor torque
with the ripple, the brake torque; :meth:`.driveline.DriveLineModel.first_order`). The speed
is not imposed: the mesh phase follows the model's own pinion angle, φ_m = z1 θz1/2π, and
k_m(t) = k(φ_m(t)). A step of fixed length h (``dt_s``, any speed, standstill included) is the
fourth-order commutator-free Magnus step (Blanes & Moan, as :mod:`.stepper`) of the
system augmented with the input held at the step's midpoint value u_j,

    [s; u]_{j+1} = E(k_A) E(k_B) [s; u]_j,   E(k) = exp(h [A0/2 + k A1, B/2; 0, 0]),

k_A = α2 k1 + α1 k2, k_B = α1 k1 + α2 k2 with k1, k2 the stiffness at the two Gauss points
of the step (α1,2 = 1/4 ± √3/6). E is tabulated on ``k_levels`` stiffness levels (k_A, k_B
taken at the nearest: relative error ≤ range/2/levels). The phases are predicted per chunk
of CHUNK steps from the state at the chunk's start, ψ(t) = ψ0 + ψ̇0 τ + α τ²/2, with
ψ = wᵀx the momentum-weighted rigid angle of the pinion (w = M r / rᵀM r, r the rigid
rotation) and α = (T_m − T_b/i12)/J its acceleration at the chunk's start (exact for the
rigid mode: the couplings, mesh and supports cancel in rᵀ of the forces); the torsional
vibration (≈ 1e-5 of a mesh pitch 2π/z1) is left out of the mesh phase. The per-step loop is
:func:`.stepkernel.step_loop` (compiled by numba when it is available, else numpy).

Motor torque ripple (motor orders o_j, amplitudes A_j of ``cfg.drive_line``) enters as
``T_ff += Σ A_j sin(o_j θm)`` at the step's midpoint angle of the motor.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from gear_twin.core.dynamics.driveline import DriveLineModel
from gear_twin.core.dynamics.stepkernel import step_loop, transposed
from gear_twin.core.dynamics.stiffness import as_stiffness
from gear_twin.errors import GearTwinError

#: points of the cumulative stiffness table over one mesh cycle
PHASE_TABLE = 4096
_PHASE_GRID = np.linspace(0.0, 1.0, PHASE_TABLE + 1)
#: steps per chunk of predicted phases
CHUNK = 1024
#: most bytes of the stepper's transition tables (the default number of stiffness levels)
TABLE_BYTES = 64 * 2 ** 20
#: weights of the fourth-order commutator-free Magnus factors (Blanes & Moan)
A1W, A2W = 0.25 + math.sqrt(3.0) / 6.0, 0.25 - math.sqrt(3.0) / 6.0


class DriveLineStepper:
    """Fixed steps of ``dt_s`` of the drive-line model on one TVMS curve (module docstring).

    ``state`` the initial [x, v, z] in the model's full coordinates (default: at rest,
    statically loaded by ``torque_Nm``); ``ripple`` False drops the motor torque ripple.
    ``k_levels`` None: 1024, fewer when the tables would exceed TABLE_BYTES.

    >>> from gear_twin.config.loader import load_config
    >>> from gear_twin.core.dynamics.stiffness import synthetic_stiffness
    >>> dlm = DriveLineModel.from_config(load_config())
    >>> st = DriveLineStepper(dlm, synthetic_stiffness(48), 1 / 65536, torque_Nm=250.0)
    >>> out = st.advance(np.full(128, 10.0), 250.0)
    >>> out["time_s"].shape, bool(out["motor_speed_rad_s"][-1] > 0)
    ((128,), True)
    """

    def __init__(self, dlm: DriveLineModel, tvms_curve, dt_s: float, torque_Nm: float = 0.0,
                 state=None, k_levels: int | None = None, ripple: bool = True) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise GearTwinError(f"dt_s = {dt_s!r}: must be a positive finite number")
        A0, A1, B, self.mesh_damping = dlm.first_order(as_stiffness(tvms_curve).mean)
        n = A0.shape[0]
        if k_levels is None:
            k_levels = max(64, min(1024, TABLE_BYTES // (8 * n * (n + 3))))
        if int(k_levels) < 2:
            raise GearTwinError(f"k_levels = {k_levels!r}: must be >= 2")
        self.dlm = dlm
        self.dt_s = float(dt_s)
        self.ks = ks = as_stiffness(tvms_curve)
        ph = np.arange(PHASE_TABLE + 1) / PHASE_TABLE
        kt = ks.at_phase(ph[:-1])
        self._kphase = np.append(kt, kt[0])
        lo, hi = float(kt.min()), float(kt.max())
        lo, hi = A1W * lo + A2W * hi, A1W * hi + A2W * lo     # range of the Gauss mixes
        if hi - lo < 1e-12 * abs(hi):
            hi = lo * (1 + 1e-9) + 1.0
        self._levels = np.linspace(lo, hi, int(k_levels))
        self._A0, self._A1, self._B = A0, A1, B
        #: coordinates of the stepper (lumped 14, shafts the Ritz basis) and their rows
        self.nc = (n - 1) // 2
        _, _, _, self._g, self._sel = dlm.time_system()
        aug = np.zeros((n + 3, n + 3))
        aug[:n, n:] = 0.5 * B
        Phi = np.empty((len(self._levels), n, n))
        Gam = np.empty((len(self._levels), n, 3))
        for i, k in enumerate(self._levels):
            aug[:n, :n] = 0.5 * A0 + k * A1
            E = expm(self.dt_s * aug)
            Phi[i], Gam[i] = E[:n, :n], E[:n, n:]
        self._Phi, self._Gam = np.ascontiguousarray(Phi), np.ascontiguousarray(Gam)
        self._PL = list(Phi)
        self._T = transposed(self._Phi, self._Gam)
        dl = dlm.dl
        self._rip = [(float(o), float(a)) for o, a in
                     zip(dl.ripple_orders, dl.ripple_amplitudes) if a] if ripple else []
        self.z1 = dlm.model.z1
        r = dlm.rigid_mode()
        mr = dlm.matrices.M @ r
        #: ψ = wᵀx: the momentum-weighted rigid angle of the pinion (rad), the mesh phase
        w = mr / (mr @ r)
        self._rigid_weights = w if dlm.time_basis is None else dlm.time_basis.T @ w
        self.count = 0
        self.time_s = 0.0
        self.state = dlm.to_time(dlm.static_state(torque_Nm, ks.mean) if state is None
                                 else np.asarray(state, dtype=float))

    # ------------------------------------------------------------------ stiffness
    def k_at_phase(self, phase):
        """k_m (N/m) at mesh phases (cycles, any real)."""
        return np.interp(np.mod(phase, 1.0), _PHASE_GRID, self._kphase)

    def ripple_torque(self, motor_angle_rad):
        """Σ A_j sin(o_j θm) (N m) at motor angles (rad)."""
        th = np.asarray(motor_angle_rad, dtype=float)
        out = np.zeros_like(th)
        for o, a in self._rip:
            out += a * np.sin(o * th)
        return out

    # ------------------------------------------------------------------ stepping
    def advance(self, omega_ref_rad_s, brake_torque_Nm, torque_ff_Nm=0.0) -> dict:
        """Advance len(``omega_ref_rad_s``) steps with these inputs per step (midpoint
        values; ``brake_torque_Nm`` / ``torque_ff_Nm`` arrays or scalars, N m, the ripple
        is added to T_ff). Returns arrays at the ends of the steps: ``time_s``,
        ``pinion_angle_rad``, ``gear_angle_rad``, ``motor_angle_rad``, ``brake_angle_rad``,
        ``pinion_speed_rad_s``, ``gear_speed_rad_s``, ``motor_speed_rad_s``,
        ``brake_speed_rad_s``, ``loa_disp_m`` y, ``loa_vel_m_s``, ``loa_accel_m_s2`` ÿ,
        ``mesh_force_N``, ``stiffness_N_per_m``, ``motor_torque_Nm``, ``brake_torque_Nm``."""
        wr = np.asarray(omega_ref_rad_s, dtype=float).ravel()
        n = wr.size
        tb = np.broadcast_to(np.asarray(brake_torque_Nm, dtype=float), (n,))
        tf = np.broadcast_to(np.asarray(torque_ff_Nm, dtype=float), (n,))
        if not (np.all(np.isfinite(wr)) and np.all(np.isfinite(tb)) and np.all(np.isfinite(tf))):
            raise GearTwinError("drive inputs: must be finite numbers")
        S = np.empty((n, self._A0.shape[0]))
        nc, sm = self.nc, self._sel[2]
        U = np.empty((n, 3))
        h = self.dt_s
        s = self.state
        lev0, dlev = self._levels[0], self._levels[1] - self._levels[0]
        nlev = len(self._levels)
        Gam = self._Gam
        z1 = self.z1 / (2 * math.pi)
        wr_ = self._rigid_weights
        mat, ratio, J = self.dlm.matrices, self.dlm.model.ratio, self.dlm.rigid_inertia
        for c0 in range(0, n, CHUNK):
            c1 = min(n, c0 + CHUNK)
            m = c1 - c0
            tau = h * np.arange(m + 1)
            # rigid acceleration now, exact: J ψ̈ = T_m − T_b / i12 (internal forces cancel)
            alpha = (mat.kp * (wr[c0] - sm @ s[nc:2 * nc]) + mat.ki * s[2 * nc] + tf[c0]
                     - tb[c0] / ratio) / J
            thm_mid = sm @ s[:nc] + (sm @ s[nc:2 * nc]) * (tau[:-1] + h / 2) + \
                0.5 * alpha * (tau[:-1] + h / 2) ** 2
            r3 = math.sqrt(3.0) / 6.0
            tg = np.concatenate([tau[:-1] + (0.5 - r3) * h, tau[:-1] + (0.5 + r3) * h])
            psi, dpsi = wr_ @ s[:nc], wr_ @ s[nc:2 * nc]
            kg = self.k_at_phase(z1 * (psi + dpsi * tg + 0.5 * alpha * tg ** 2)).reshape(2, m)
            kA = A2W * kg[0] + A1W * kg[1]                 # applied second
            kB = A1W * kg[0] + A2W * kg[1]                 # applied first
            iA = np.clip(np.rint((kA - lev0) / dlev).astype(int), 0, nlev - 1)
            iB = np.clip(np.rint((kB - lev0) / dlev).astype(int), 0, nlev - 1)
            Uc = U[c0:c1]
            Uc[:, 0] = wr[c0:c1]
            Uc[:, 1] = tf[c0:c1] + self.ripple_torque(thm_mid)
            Uc[:, 2] = tb[c0:c1]
            S[c0:c1], s = step_loop(self._Phi, Gam, iA, iB, Uc, s, self._PL, self._T)
        self.state = s
        self.count += n
        times = self.time_s + h * (1 + np.arange(n))
        if n:
            self.time_s = float(times[-1])
        return self._outputs(S, U, times)

    @property
    def motor_speed_rad_s(self) -> float:
        """The motor's speed now (rad/s)."""
        return float(self._sel[2] @ self.state[self.nc:2 * self.nc])

    def _outputs(self, S: np.ndarray, U: np.ndarray, times: np.ndarray) -> dict:
        nc, g, mat = self.nc, self._g, self.dlm.matrices
        x, v = S[:, :nc], S[:, nc:2 * nc]
        k = self.k_at_phase(self.z1 * (x @ self._rigid_weights) / (2 * math.pi))
        y, yd = x @ g, v @ g
        rows = slice(nc, 2 * nc)
        acc = S @ self._A0[rows].T + U @ self._B[rows].T      # all but the mesh stiffness
        acc += k[:, None] * (x @ self._A1[rows, :nc].T)
        th, om = x @ self._sel.T, v @ self._sel.T             # pinion, gear, motor, brake
        tm = mat.kp * (U[:, 0] - om[:, 2]) + mat.ki * S[:, 2 * nc] + U[:, 1]
        return {"time_s": times,
                "pinion_angle_rad": th[:, 0], "gear_angle_rad": th[:, 1],
                "motor_angle_rad": th[:, 2], "brake_angle_rad": th[:, 3],
                "pinion_speed_rad_s": om[:, 0], "gear_speed_rad_s": om[:, 1],
                "motor_speed_rad_s": om[:, 2], "brake_speed_rad_s": om[:, 3],
                "loa_disp_m": y, "loa_vel_m_s": yd, "loa_accel_m_s2": acc @ g,
                "mesh_force_N": k * y + self.mesh_damping * yd, "stiffness_N_per_m": k,
                "motor_torque_Nm": tm, "brake_torque_Nm": U[:, 2].copy()}
