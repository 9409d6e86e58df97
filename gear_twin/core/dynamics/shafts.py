"""The shaft–bearing system around the mesh (``dynamics.model: shafts``).

Each shaft of ``cfg.shafts`` becomes Timoshenko beam elements (:mod:`.shafts_elements`)
with its bearings, the gear blank as a rigid disk at the gear node and, when the shaft has
a coupling, the drive line's coupling spring and machine rotor (``cfg.drive_line``). The
two shafts meet only in the mesh, through the 12-DOF projection g of Eq. 13 applied to the
two gear nodes' DOFs ``[x, y, z, θx, θy, θz]``.

Reduction (Craig–Bampton): per shaft the 6 gear-node DOFs stay (the boundary), the rest
is replaced by its static constraint modes and the lowest ``n_k`` fixed-interface modes.
``n_k`` is the smallest number (of 0, 1, 2, 3, 4, 6, 8, …) whose reduced shaft has every
natural frequency of the unreduced shaft below ``shafts.frequency_limit_Hz`` within
``shafts.convergence_tolerance`` (relative); ``shafts.retained_modes`` fixes it instead.

Modal form: the reduced system (boundary 12 + interior modes) is diagonalised,
K φ = ω² M φ, mass-normalised. Of its two rigid rotations (one per shaft line) the
combination ψ that the mesh does not see (θ1z R1 = θ2z R2 … g ᵀψ = 0, Eq. 18) is dropped;
the other, M-orthogonal to ψ, is the rigid coordinate of the pair (k = 0, as q of the
lumped model). Damping: ``supports.damping_ratio`` as modal damping 2ζω of every elastic
mode plus the bearings' and couplings' dashpots projected on the modes (diagonal part;
a coupling's is the lumped drive line's, ``drive_line.coupling_damping_ratio``). The
model then has diagonal M = 1, K = ω², C and projection g_r = Φᵀg, the same structure as the lumped
11-DOF model, so the harmonic balance, the receptance and the statics are unchanged.
With rigid, massless shafts the system is the lumped 12-DOF model (test_shafts.py).

>>> from gear_twin.config.loader import load_config, config_with
>>> from gear_twin.core.dynamics.model import DynamicModel
>>> m = DynamicModel(config_with(load_config(), {"dynamics": {"model": "shafts"}}))
>>> m.system.retained_modes[0] >= 0 and m.reduced_mass.size == m.system.size - 1
True
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import block_diag, eigh

from gear_twin.core.dynamics.shafts_elements import assemble_shaft
from gear_twin.errors import GearTwinError

#: candidate numbers of retained fixed-interface modes per shaft (convergence check)
RETAINED_CANDIDATES = (0, 1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 24, 32, 48, 64, 96, 128)
#: a frequency below this fraction of the highest (or of the first elastic) is a free motion
RIGID_REL = 1e-6


class ShaftModel:
    """One shaft: unreduced matrices, gear node, Craig–Bampton basis (SI)."""

    def __init__(self, name: str, shaft, element_length: float, disk, coupling) -> None:
        self.name = name
        self.K, self.C, self.M, self.nodes, gnode = assemble_shaft(shaft, element_length,
                                                                    disk, coupling)
        n = self.K.shape[0]
        self.boundary = np.arange(6 * gnode, 6 * gnode + 6)
        self.interior = np.setdiff1d(np.arange(n), self.boundary)
        #: the DOF the drive torque acts on (the machine rotor, else the gear node θz)
        self.torque_dof = n - 1 if n % 6 else int(self.boundary[5])
        Kii = self.K[np.ix_(self.interior, self.interior)]
        self._psi = -np.linalg.solve(Kii, self.K[np.ix_(self.interior, self.boundary)])
        w2, self._phi = eigh(Kii, self.M[np.ix_(self.interior, self.interior)])
        self._interior_w2 = w2

    def basis(self, n_k: int) -> np.ndarray:
        """T (n × (6 + n_k)): x = T [x_b, η] (constraint modes, fixed-interface modes)."""
        n = self.K.shape[0]
        T = np.zeros((n, 6 + n_k))
        T[self.boundary, np.arange(6)] = 1.0
        T[np.ix_(self.interior, np.arange(6))] = self._psi
        T[np.ix_(self.interior, np.arange(6, 6 + n_k))] = self._phi[:, :n_k]
        return T

    def frequencies_Hz(self, T: np.ndarray | None = None) -> np.ndarray:
        """Natural frequencies (Hz) of the free shaft, unreduced or in the basis T."""
        K, M = (self.K, self.M) if T is None else (T.T @ self.K @ T, T.T @ self.M @ T)
        return np.sqrt(np.clip(eigh(K, M, eigvals_only=True), 0.0, None)) / (2 * math.pi)

    def gear_node_stiffness(self) -> np.ndarray:
        """6×6 static stiffness at the gear node (shaft + bearings condensed onto it)."""
        b = np.ix_(self.boundary, self.boundary)
        return self.K[b] + self.K[np.ix_(self.boundary, self.interior)] @ self._psi

    def converge(self, f_limit: float, tol: float) -> tuple[int, list]:
        """The smallest n_k whose elastic modes below ``f_limit`` match the unreduced
        shaft's within ``tol``; returns (n_k, [(n_k, worst relative error), …])."""
        full = self.frequencies_Hz()
        ref = full[(full > 0) & (full < f_limit)]
        ref = ref[ref > RIGID_REL * full.max()]
        history = []
        for n_k in [c for c in RETAINED_CANDIDATES if c <= self.interior.size]:
            red = self.frequencies_Hz(self.basis(n_k))
            red = red[red > RIGID_REL * full.max()]
            err = 0.0 if ref.size == 0 else (
                math.inf if red.size < ref.size else
                float(np.max(np.abs(red[:ref.size] - ref) / ref)))
            history.append((n_k, err))
            if err <= tol:
                return n_k, history
        return self.interior.size, history


class ShaftSystem:
    """Both shafts reduced, coupled through the mesh projection, in modal form.

    Reduced coordinates (``size``): the 12 gear-node DOFs (pinion then gear, the 12-DOF
    model's order) then each shaft's retained interior modes. ``M``, ``K_s``, ``C_s`` are
    the reduced physical matrices; ``modal_*`` the diagonal modal form (q first)."""

    def __init__(self, cfg, disks, g12: np.ndarray, base_radii, zeta: float) -> None:
        sh, dl = cfg.shafts, cfg.drive_line
        if sh is None:
            raise GearTwinError("dynamics.model = 'shafts': the config has no shafts section")
        couplings = (None, None) if dl is None else (
            (dl.input_coupling, dl.motor_inertia, dl.coupling_damping_ratio),
            (dl.output_coupling, dl.brake_inertia, dl.coupling_damping_ratio))
        self.shafts = [ShaftModel(n, s, sh.element_length, d, c) for n, s, d, c in
                       zip(("pinion", "gear"), (sh.pinion, sh.gear), disks, couplings)]
        self.history = []
        nks = []
        for s in self.shafts:
            if sh.retained_modes is None:
                n_k, hist = s.converge(sh.frequency_limit_Hz, sh.convergence_tolerance)
            else:
                n_k, hist = min(sh.retained_modes, s.interior.size), []
            nks.append(n_k)
            self.history.append(hist)
        self.retained_modes = tuple(nks)
        self.T = [s.basis(n) for s, n in zip(self.shafts, nks)]
        # reorder [b1, i1, b2, i2] -> [b1, b2, i1, i2]
        n1, n2 = 6 + nks[0], 6 + nks[1]
        order = np.r_[0:6, n1:n1 + 6, 6:n1, n1 + 6:n1 + n2]
        self.size = n1 + n2
        #: reduced coordinates of each shaft (its gear node, then its interior modes)
        self.parts = (np.r_[0:6, 12:12 + nks[0]], np.r_[6:12, 12 + nks[0]:self.size])
        P = np.eye(self.size)[:, order]
        red = [[t.T @ getattr(s, a) @ t for s, t in zip(self.shafts, self.T)]
               for a in ("K", "M", "C")]
        self.K_s, self.M, C_b = (P.T @ block_diag(*r) @ P for r in red)
        self.g = np.zeros(self.size)
        self.g[:12] = g12
        f = [np.zeros(s.K.shape[0]) for s in self.shafts]
        f[0][self.shafts[0].torque_dof] = 1.0
        f[1][self.shafts[1].torque_dof] = -base_radii[1] / base_radii[0]
        self.f_per_Nm = P.T @ np.concatenate([t.T @ fi for t, fi in zip(self.T, f)])
        #: reduced coordinates of each shaft's drive DOF (its machine rotor, else the gear
        #: node θz): that DOF's angle is ``drive_rows[i] @ x`` (the drive line's selectors)
        self.drive_rows = np.zeros((2, self.size))
        for i, (s, t) in enumerate(zip(self.shafts, self.T)):
            self.drive_rows[i, self.parts[i]] = t[s.torque_dof]
        self._modal(base_radii, zeta, C_b)

    def _modal(self, R, zeta: float, C_b: np.ndarray) -> None:
        w2, phi = eigh(self.K_s, self.M)
        if w2[1] > RIGID_REL * w2[2] or w2[2] <= 0:
            raise GearTwinError("shafts: the system has more free motions than the two "
                                "shaft rotations (a shaft is not supported)")
        r1, r2 = np.zeros(self.size), np.zeros(self.size)
        r1[5], r2[11] = 1.0, 1.0                    # rigid rotation of each shaft line
        J1, J2 = r1 @ self.M @ r1, r2 @ self.M @ r2
        q = r1 * R[0] / J1 - r2 * R[1] / J2          # M-orthogonal to ψ = r1/R1 + r2/R2
        q /= math.sqrt(q @ self.M @ q)
        flex = phi[:, 2:]
        flex = flex - np.outer(r1, r1 @ self.M @ flex) / J1 - np.outer(r2, r2 @ self.M @ flex) / J2
        flex /= np.sqrt(np.einsum("ij,ik,kj->j", flex, self.M, flex))
        self.omega = np.sqrt(w2[2:])
        self.C_s = C_b + (self.M @ flex) @ np.diag(2 * zeta * self.omega) @ (self.M @ flex).T
        self.Phi = np.column_stack([q, flex])
        self.modal_mass = np.ones(self.size - 1)
        self.modal_stiffness = np.r_[0.0, self.omega ** 2]
        self.modal_damping = np.einsum("ij,ik,kj->j", self.Phi, self.C_s, self.Phi)
        self.modal_projection = self.Phi.T @ self.g
        #: (M, K, C, g) of the modal form, diagonal, read-only
        self.modal = (self.modal_mass, self.modal_stiffness, self.modal_damping,
                      self.modal_projection)
        for a in self.modal:
            a.setflags(write=False)
        #: T (12 × modes): the gear nodes' 12 DOFs of the modal coordinates
        self.T12 = self.Phi[:12].copy()
        #: modal load per N·m of pinion torque; names of the modal coordinates
        self.modal_load = self.Phi.T @ self.f_per_Nm
        #: modal load per N·m on the pinion shaft's drive DOF alone (the motor's ripple)
        self.modal_pinion_load = self.Phi.T @ self.drive_rows[0]
        self.dof_names = ("q",) + tuple(f"mode{i}" for i in range(1, self.size - 1))

    def full_matrices(self):
        """Unreduced (K, M, g) of both shafts (for the reduction check): block diagonal,
        g on the two gear nodes."""
        K = block_diag(*(s.K for s in self.shafts))
        M = block_diag(*(s.M for s in self.shafts))
        g = np.zeros(K.shape[0])
        n1 = self.shafts[0].K.shape[0]
        g[self.shafts[0].boundary] = self.g[:6]
        g[n1 + self.shafts[1].boundary] = self.g[6:12]
        return K, M, g

    def summary(self) -> dict:
        """Reduction and support figures for reports (SI)."""
        out = {"retained_modes": list(self.retained_modes), "reduced_size": self.size,
               "convergence": [[list(h) for h in hist] for hist in self.history]}
        for s in self.shafts:
            k = s.gear_node_stiffness()
            xi = np.arange(0, 6 * s.nodes.size, 6)          # x of every node: translation
            out[s.name] = {"fe_dofs": int(s.K.shape[0]), "radial_N_per_m": float(k[0, 0]),
                           "axial_N_per_m": float(k[2, 2]), "tilt_Nm_per_rad": float(k[3, 3]),
                           "mass_kg": float(s.M[np.ix_(xi, xi)].sum())}
        return out
