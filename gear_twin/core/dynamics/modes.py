"""Modes of the 12-DOF model: natural frequencies, mode shapes, modal strain energy shares.

With the mesh stiffness frozen at its mean k̄_m (N/m) over a mesh cycle (the TVMS of one
load and modification), the undamped 12-DOF model (Eqs. 1-13) is

    (K_s + k̄_m g gᵀ) φ_r = ω_r² M φ_r,       φ_rᵀ M φ_s = δ_rs                  (1)

solved by the symmetric-definite ``scipy.linalg.eigh`` on the FULL 12×12 matrices (the
reduced 11-DOF route, :meth:`DynamicModel.natural_frequencies`, is the independent check).
One eigenvalue is 0: the free rotation of the pair (θ1z = 1/R1, θ2z = 1/R2, no torsional
support, Eq. 18); it is dropped and the 11 elastic modes are reported.

Modal strain energy of mode r (mass-normalised, U = ½ φᵀKφ = ½ ω_r²) splits into the mesh
and the supports exactly:

    e_mesh,r = k̄_m (gᵀφ_r)² / ω_r²,   e_i,r = k_i φ_{r,i}² / ω_r²,   e_mesh,r + Σ_i e_i,r = 1

(k_i the diagonal support stiffness of DOF i). A mode with e_mesh near 1 is a *mesh mode*:
the gear-mesh excitation (the TVMS ripple acts through g) drives it, and its frequency is
where the run-up peaks (n f_mesh = f_r). The modal damping ratio of the proportional part
is ζ_r = φ_rᵀ C φ_r / (2 ω_r) (C = C_s + c_m g gᵀ, Eq. 17; exact only when C is diagonal in
the modes — a first-order estimate).

Independent limit: with rigid supports only the torsional mode is left at finite
frequency, ω² = k̄_m cos²β / m_e (Eq. 19-20), the 2-DOF torsional closed form.

>>> from gear_twin.config.loader import load_config
>>> m = modes(DynamicModel(load_config()), 4.5e8)
>>> len(m.frequencies_Hz), bool(abs(m.energy_shares.sum(axis=1) - 1).max() < 1e-9)
(11, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eigh

from gear_twin.core.dynamics.model import DOF_NAMES, DynamicModel, check_positive
from gear_twin.core.dynamics.runup import model_and_curve
from gear_twin.core.dynamics.stiffness import as_stiffness

#: eigenvalues below this fraction of the largest are the rigid rotation
RIGID_REL_TOL = 1e-9
#: mesh strain-energy share above which a mode is called a mesh mode
MESH_MODE_SHARE = 0.5


@dataclass(frozen=True)
class Modes:
    """The elastic modes of the 12-DOF model at one mean mesh stiffness (SI).

    ``shapes[r]`` (12,) is mode r, mass-normalised, over :data:`DOF_NAMES`;
    ``energy_shares[r]`` (13,) the modal strain energy in the 12 supports (DOF order) and,
    last, in the mesh (sum 1); ``mesh_energy_share[r]`` that last column.
    """

    frequencies_Hz: np.ndarray
    shapes: np.ndarray
    energy_shares: np.ndarray
    damping_ratios: np.ndarray
    mesh_stiffness_N_per_m: float
    mass_diagonal: np.ndarray = field(repr=False)
    torque_Nm: float | None = None
    modification: dict = field(default_factory=dict)
    #: names of the energy columns before "mesh" (12 supports, or the two shafts)
    structure_parts: tuple = DOF_NAMES

    @property
    def mesh_energy_share(self) -> np.ndarray:
        return self.energy_shares[:, -1]

    def dominant_dof(self) -> list[str]:
        """Per mode, the DOF with the largest modal kinetic energy (mass-normalised φ²M)."""
        return [DOF_NAMES[int(i)] for i in self._kinetic().argmax(axis=1)]

    def _kinetic(self) -> np.ndarray:
        return self.shapes ** 2 * self.mass_diagonal[None, :]

    def mesh_modes(self, share: float = MESH_MODE_SHARE) -> np.ndarray:
        """Indices of the modes with a mesh strain-energy share above ``share``."""
        return np.flatnonzero(self.mesh_energy_share > share)

    def rows(self) -> list[dict]:
        dom = self.dominant_dof()
        return [{"mode": r + 1, "frequency_Hz": float(f),
                 "mesh_energy_share": float(self.mesh_energy_share[r]),
                 "damping_ratio": float(self.damping_ratios[r]), "dominant_dof": dom[r]}
                for r, f in enumerate(self.frequencies_Hz)]

    def to_dict(self) -> dict:
        return {"mesh_stiffness_N_per_m": self.mesh_stiffness_N_per_m,
                "torque_Nm": self.torque_Nm, "modification": dict(self.modification),
                "dof": list(DOF_NAMES), "energy_columns": list(self.structure_parts) + ["mesh"],
                "modes": self.rows(), "frequencies_Hz": self.frequencies_Hz,
                "shapes": self.shapes, "energy_shares": self.energy_shares}


def modes(model: DynamicModel, k_mesh: float, torque_Nm: float | None = None,
          modification: dict | None = None) -> Modes:
    """The 11 elastic modes of ``model`` with the constant mesh stiffness ``k_mesh`` (N/m)."""
    k = check_positive("k_mesh", k_mesh)
    M = model.mass_matrix()
    K = model.stiffness_matrix(k)
    w2, phi = eigh(K, M)
    keep = w2 > RIGID_REL_TOL * w2.max()
    w2, phi = w2[keep], phi[:, keep].T                 # (11,), (11, 12)
    # sign convention: the largest component of each shape is positive
    idx = np.abs(phi).argmax(axis=1)
    phi = phi * np.sign(phi[np.arange(phi.shape[0]), idx])[:, None]
    g = model.projection_vector()
    Ks = model.support_stiffness_matrix()
    # strain energy per part: each supported DOF (lumped), each shaft's block (shafts)
    parts, names = ([[i] for i in range(12)], DOF_NAMES) if model.system is None else \
        (model.system.parts, ("pinion shaft", "gear shaft"))
    shares = np.empty((phi.shape[0], len(parts) + 1))
    for j, p in enumerate(parts):
        shares[:, j] = np.einsum("ri,ij,rj->r", phi[:, p], Ks[np.ix_(p, p)], phi[:, p]) / w2
    shares[:, -1] = k * (phi @ g) ** 2 / w2
    C = model.damping_matrix(k)
    omega = np.sqrt(w2)
    zeta = np.einsum("ri,ij,rj->r", phi, C, phi) / (2.0 * omega)
    # shapes over the gear nodes' 12 DOFs (the whole shape for the lumped model)
    return Modes(omega / (2 * math.pi), phi[:, :12], shares, zeta, k, np.diag(M)[:12].copy(),
                 None if torque_Nm is None else float(torque_Nm), dict(modification or {}),
                 tuple(names))


def modes_at_load(source, mod, torque_Nm: float, tvms=None) -> Modes:
    """Modes with k̄_m the mean of the TVMS of ``mod`` at ``torque_Nm`` (N·m).

    ``source``: an EvaluationContext (its model and provider) or a GearPair; ``tvms`` a
    curve (N/m) that replaces the provider's.
    """
    torque = check_positive("torque_Nm", torque_Nm)
    model, ks, info = model_and_curve(source, mod, torque, tvms)
    return modes(model, as_stiffness(ks).mean, torque, info)


def torsional_frequency_Hz(model: DynamicModel, k_mesh: float) -> float:
    """The 2-DOF torsional closed form f = sqrt(k cos²β / m_e) / 2π (Eqs. 19-20), Hz."""
    return math.sqrt(k_mesh * math.cos(model.beta) ** 2 / model.m_e) / (2 * math.pi)
