"""Fixed-step simulation of the 12-DOF model: the time stepper of the ``gear_dynamics`` plant.

A step is a fixed fraction of the mesh cycle, S = ``steps_per_mesh`` steps per mesh period
T_m = 2π/ω_m, ω_m = z1 Ω: ``dt = T_m/S``, and the pinion turns 2π/(z1 S) per step at any
speed. The reduced state (:mod:`.model`, Eq. 18) is split as

    s = s_p(θ) + e,        ė = (A0 + k_m(t) A1) e                       (Eqs. 1-19)

with s_p the harmonic-balance periodic state of the operating point
(:mod:`.harmonic_balance`) and e the deviation, propagated exactly by the transition
matrices of the homogeneous time-periodic system (fourth-order commutator-free Magnus
factors, Blanes & Moan). The true shaft angles add the rigid rotation to the torsion of
Eq. 18, and Eq. 36 on them is the shaft rotation error −q/R_b2.

Motor torque ripple (``ripple``: pairs of order o_j per pinion revolution and amplitude
A_j, N·m) is a time-varying input torque ΔT = Σ A_j sin(o_j φ) on the pinion alone (on q:
R1 m_e/I1 per N·m; the imposed speed holds its rigid share), φ = Ω t the rigid angle.
Each order is an exact oscillator state (cos, sin of o_j φ; ω = o_j Ω) appended to the
homogeneous system, so the same Magnus transitions propagate ė = (A0 + k A1) e + b₁ ΔT(t)
with the sinusoidal input integrated exactly (no held or interpolated input, whose kinks
would ring the stiff support modes).

``dynamics.model: shafts``: the reduced coordinates are the shafts model's modal ones (q
and the elastic modes, :mod:`.shafts`), the periodic part their harmonic balance, and the
deviation e propagates in the Ritz basis of :mod:`.shafts_time` (the modes below
``shafts.frequency_limit_Hz`` and the static residuals of the loads); the ripple acts on
the motor rotor, the angles are the gear nodes' (docs/system-model.md §6).
"""
from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from scipy.linalg import expm

from gear_twin.core.dynamics.harmonic_balance import state_harmonics, synthesize
from gear_twin.core.dynamics.model import DynamicModel, check_positive
from gear_twin.core.dynamics.shafts_time import ModalPropagation
from gear_twin.core.dynamics.stiffness import MeshStiffness, as_stiffness
from gear_twin.errors import GearTwinError
from gear_twin.units import rpm_to_rad_s

#: transition-matrix sets kept per stepper, one per (speed, TVMS curve)
TRANSITION_CACHE_SIZE = 8
#: most Magnus substeps per step of the automatic choice
MAX_AUTO_SUBSTEPS = 8
#: largest ω_max · h of a Magnus substep in the automatic choice
MAX_OMEGA_H = 1.5

class TimeStepper:
    """Fixed-step simulation of the 12-DOF model for the ROS ``gear_dynamics`` node.

    Steps: a fixed fraction of the mesh cycle, ``steps_per_mesh`` = S steps per mesh
    period, so a step lasts ``dt = T_m/S = 60/(speed_rpm z1 S)`` s and the pinion turns
    ``2π/(z1 S)`` rad per step whatever the speed (the mesh phase after ``count`` steps is
    ``(count mod S)/S`` exactly).

    Method (exact in exact arithmetic): the state is split as ``s = s_p(θ) + e`` with
    s_p the harmonic-balance periodic state of the current operating point (known at every
    phase from its harmonics, :func:`.harmonic_balance.periodic_state`) and e the deviation,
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
    >>> from gear_twin.core.dynamics.stiffness import synthetic_stiffness
    >>> model = DynamicModel.from_config(load_config())
    >>> st = TimeStepper(model, synthetic_stiffness(48), 250.0, 5000.0, steps_per_mesh=32)
    >>> out = st.advance(64)
    >>> out["time_s"].shape, round(float(out["time_s"][-1]) * 1e3, 4)   # two mesh periods
    ((64,), 1.0909)
    """

    def __init__(self, model: DynamicModel, tvms_curve_N_per_m, torque_Nm: float,
                 speed_rpm: float, steps_per_mesh: int = 64, substeps: int | None = None,
                 initial: str = "periodic", ripple=()) -> None:
        S = int(steps_per_mesh)
        if S < 4:
            raise GearTwinError(f"steps_per_mesh = {steps_per_mesh!r}: must be >= 4")
        if substeps is not None and int(substeps) < 1:
            raise GearTwinError(f"substeps = {substeps!r}: must be >= 1")
        if initial not in ("periodic", "static"):
            raise GearTwinError(f"initial = {initial!r}: must be 'periodic' or 'static'")
        self.model = model
        #: motor torque ripple on the pinion: (order per revolution, amplitude N·m) pairs
        self.ripple = tuple((float(o), float(a)) for o, a in ripple if float(a))
        self.steps_per_mesh = S
        self.substeps = None if substeps is None else int(substeps)
        self.count = 0                 # steps taken; phase index p = count mod S
        self.time_s = 0.0
        self._cache: OrderedDict = OrderedDict()
        self._g = model.reduced_projection
        #: reduced coordinates (lumped 11, shafts: the modal ones); shafts: the deviation
        #: propagates in the Ritz basis of :mod:`.shafts_time` (size m), else in them
        self._n = n = model.reduced_mass.size
        self._prop = None if model.system is None else ModalPropagation(model)
        self._ns = 2 * (n if self._prop is None else self._prop.size)
        #: (θ1z, θ2z) = x_r @ rows.T: the gear nodes' torsion of the reduced coordinates
        self._rows = model.reduced_matrices()["T"][[5, 11]]
        self._e = None
        self.set_operating_point(torque_Nm, speed_rpm, tvms_curve_N_per_m)
        if initial == "periodic":
            self._e = np.zeros(self._ns)
        else:
            self._e = self._project(model.static_state(self.torque_Nm, self._ks.mean)
                                    - self._sp[0])

    # ------------------------------------------------------------------ configuration
    def set_operating_point(self, torque_Nm: float, speed_rpm: float,
                            tvms_curve_N_per_m=None) -> None:
        """Change torque (N·m), speed (rpm) and optionally the TVMS curve (N/m samples at
        phases k/n of a mesh cycle); the state carries on continuously."""
        torque = check_positive("torque_Nm", torque_Nm)
        speed = check_positive("speed_rpm", speed_rpm)
        s_now = None if self._e is None else self._state_now()
        if tvms_curve_N_per_m is not None:
            self._ks = as_stiffness(tvms_curve_N_per_m)
        ks = self._ks
        key = (speed, ks.samples.tobytes(), self.ripple)
        entry = self._cache.get(key)
        if entry is None:
            entry = self._transitions(ks, speed)
            self._cache[key] = entry
            if len(self._cache) > TRANSITION_CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        self._Phi, self._dt, self._cm, self._kp, self._Gam = entry
        self.torque_Nm, self.speed_rpm = torque, speed
        self._sp, self._ap = self._periodic_table(ks, torque, speed)
        if s_now is not None:
            self._e = self._project(s_now - self._sp[self.count % self.steps_per_mesh])

    def _project(self, s: np.ndarray) -> np.ndarray:
        """The deviation's propagated coordinates of a full reduced state deviation."""
        return s if self._prop is None else self._prop.from_full(s)

    def _full(self, e: np.ndarray) -> np.ndarray:
        return e if self._prop is None else self._prop.to_full(e)

    def clear_transitions(self) -> None:
        """Forget the cached transition matrices (benchmarks of an uncached change)."""
        self._cache.clear()

    def _auto_substeps(self, speed: float) -> int:
        if self.substeps is not None:
            return self.substeps
        if self._prop is None:
            wmax = 2 * math.pi * float(self.model.natural_frequencies(self._ks.mean).max())
        else:
            pr = self._prop
            wmax = math.sqrt(float(np.linalg.eigvalsh(
                pr.K + self._ks.mean * np.outer(pr.g, pr.g)).max()))
        dt = 2 * math.pi / (self.model.z1 * rpm_to_rad_s(speed) * self.steps_per_mesh)
        return int(min(MAX_AUTO_SUBSTEPS, max(1, math.ceil(dt * wmax / MAX_OMEGA_H))))

    def _transitions(self, ks: MeshStiffness, speed: float):
        """Φ_p (S, 2n, 2n) of the homogeneous system over phase step p → p+1."""

        model = self.model
        S = self.steps_per_mesh
        ns = self._auto_substeps(speed)
        wm = model.z1 * rpm_to_rad_s(speed)
        dt = 2 * math.pi / (wm * S)
        if self._prop is None:
            fo = model.first_order(0.0, ks.mean)
            A0, A1, cm = fo.A0, fo.A1, fo.mesh_damping
        else:
            cm = model.mesh_damping(ks.mean)
            A0, A1 = self._prop.first_order(cm)
        nr = 2 * len(self.ripple)
        if nr:        # ripple: one exact oscillator (cos, sin of o_j φ) per order drives q
            w1 = rpm_to_rad_s(speed)
            A0, A1 = np.pad(A0, ((0, nr), (0, nr))), np.pad(A1, ((0, nr), (0, nr)))
            b1 = self._ripple_input()
            ns_ = self._ns
            for j, (o, amp) in enumerate(self.ripple):
                c, si = ns_ + 2 * j, ns_ + 1 + 2 * j
                A0[c, si], A0[si, c] = -o * w1, o * w1
                A0[:ns_, si] = amp * b1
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
        if nr:
            ns_ = self._ns
            return Phi[:, :ns_, :ns_].copy(), dt, cm, kp, Phi[:, :ns_, ns_:].copy()
        return Phi, dt, cm, kp, None

    def _ripple_input(self) -> np.ndarray:
        """ṡ per N·m of torque on the pinion alone (2n,): lumped on q, Tᵀe_θz1/m_e = R1/I1
        (the brake does not carry the ripple; its rigid share goes to ψ, held by the
        speed); shafts: the modal load of the pinion shaft's drive DOF (the motor rotor)."""
        b = np.zeros(self._ns)
        if self._prop is None:
            b[-1] = self.model.Rb[0] / self.model.Ip[0]
        else:
            b[self._ns // 2:] = self._prop.pinion_load
        return b

    def ripple_torque(self, rigid_angle_rad) -> np.ndarray:
        """ΔT = Σ A_j sin(o_j φ) (N·m) at rigid pinion angles φ (rad)."""
        phi = np.asarray(rigid_angle_rad, dtype=float)
        return sum((a * np.sin(o * phi) for o, a in self.ripple), np.zeros_like(phi))

    def _periodic_table(self, ks: MeshStiffness, torque: float, speed: float):
        """Periodic state s_p (S, 2n) and its accelerations (S, n) at phases p/S."""
        model = self.model
        S = self.steps_per_mesh
        ss = model.steady_state(ks, torque, speed, curves=False, points=8)
        Xn = state_harmonics(model, ss)                         # (N+1, n)
        N = Xn.shape[0] - 1
        wm = 2 * math.pi * ss.mesh_frequency_Hz
        n = np.arange(N + 1)[:, None]
        dofs = range(self._n)
        x = np.stack([synthesize(Xn[:, i], S) for i in dofs], axis=1)
        v = np.stack([synthesize(1j * n[:, 0] * wm * Xn[:, i], S) for i in dofs], axis=1)
        a = np.stack([synthesize(-(n[:, 0] * wm) ** 2 * Xn[:, i], S) for i in dofs], axis=1)
        return np.concatenate([x, v], axis=1), a

    # ------------------------------------------------------------------ stepping
    def _state_now(self) -> np.ndarray:
        return self._sp[self.count % self.steps_per_mesh] + self._full(self._e)

    @property
    def state(self) -> np.ndarray:
        """Reduced state [x_r, v_r] now (copy; lumped 11 + 11, shafts the modal ones)."""
        return self._state_now().copy()

    @property
    def dt_s(self) -> float:
        """Length of one step now (s): T_m / S at the current speed."""
        return self._dt

    @property
    def rigid_angle_rad(self) -> float:
        """Rigid pinion angle now (rad): 2π·count/(z1 S), the imposed rotation."""
        return 2 * math.pi * self.count / (self.model.z1 * self.steps_per_mesh)

    def advance(self, n_steps: int) -> dict:
        """Advance ``n_steps`` steps; arrays (length n_steps) at the end of each step:

        ``time_s``, ``pinion_angle_rad``, ``gear_angle_rad`` (true angles: rigid rotation
        + torsional vibration, rad), ``pinion_speed_rad_s`` / ``gear_speed_rad_s`` (the
        model's: imposed rigid speed + torsional vibration speed), ``rotation_error_rad``
        (Eq. 36 on them, = −q/R_b2),
        ``loa_disp_m`` (y = gᵀx, m), ``loa_vel_m_s``, ``loa_accel_m_s2``,
        ``mesh_force_N`` (F = k_m y + c_m ẏ), ``stiffness_N_per_m``, ``mesh_phase``
        (fraction of the mesh cycle at the end of the step).
        """
        n_steps = int(n_steps)
        if n_steps < 0:
            raise GearTwinError(f"n_steps = {n_steps}: must be >= 0")
        S = self.steps_per_mesh
        es = np.empty((n_steps, self._ns))
        e = self._e
        Phi = self._Phi
        p = self.count % S
        if self.ripple:       # oscillator states (cos, sin of o_j φ) at each step's start
            phi0 = 2 * math.pi * (self.count + np.arange(n_steps)) / (self.model.z1 * S)
            cs = np.concatenate([np.stack([np.cos(o * phi0), np.sin(o * phi0)], axis=1)
                                 for o, _ in self.ripple], axis=1)
            ph0 = (self.count + np.arange(n_steps)) % S
            forced = list(np.einsum("nij,nj->ni", self._Gam[ph0], cs))
            for i in range(n_steps):
                e = Phi[p] @ e + forced[i]
                es[i] = e
                p += 1
                if p == S:
                    p = 0
        else:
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
        s = self._sp[ph] + self._full(es)
        nr = self._n
        x, v = s[:, :nr], s[:, nr:]
        g = self._g
        y = x @ g
        yd = v @ g
        k = self._kp[ph]
        F = k * y + self._cm * yd
        # acceleration of the deviation: −M⁻¹(K_s x_e + C_s v_e + g (k gᵀx_e + c gᵀv_e))
        if self._prop is None:
            ae = model.free_acceleration(es[:, :nr], es[:, nr:], k, self._cm)
        else:
            ae = self._prop.acceleration(es, k, self._cm)
        if self.ripple:       # + M⁻¹ f ΔT at the step's end: the ripple reaches ÿ directly
            ae = ae + np.outer(self.ripple_torque(2 * math.pi * counts / (model.z1 * S)),
                               self._ripple_input()[self._ns // 2:])
        if self._prop is not None:
            ae = ae @ self._prop.V.T
        a = (self._ap[ph] + ae) @ g
        if model.system is None:
            q = x[:, 10]
            th1, th2 = model.torsion_angles(q)
            w1, w2 = model.torsion_angles(v[:, 10])      # torsional speeds (linear in q̇)
            err = model.rotation_error(q)
        else:                        # shafts: the gear nodes' torsion of the modes
            th1, th2 = (x @ self._rows.T).T
            w1, w2 = (v @ self._rows.T).T
            err = th2 - th1 / model.ratio
        wr = rpm_to_rad_s(self.speed_rpm)
        rigid = 2 * math.pi * counts / (model.z1 * S)
        return {
            "time_s": times,
            "pinion_angle_rad": rigid + th1,
            "gear_angle_rad": rigid / model.ratio + th2,
            "pinion_speed_rad_s": wr + w1, "gear_speed_rad_s": wr / model.ratio + w2,
            "rotation_error_rad": err,
            "loa_disp_m": y, "loa_vel_m_s": yd, "loa_accel_m_s2": a,
            "mesh_force_N": F, "stiffness_N_per_m": k,
            "mesh_phase": ph / S,
        }

