"""The shafts model in the time domain: a truncated modal basis with static residual
vectors (Ritz), and the first-order form of a general (M, K, C, g) system.

The time steppers (:mod:`.stepper` for the twin's plant, :mod:`.driveline_stepper` for the
run-up) propagate their state with matrix exponentials of the first-order system; with
``dynamics.model: shafts`` that system has the reduced shafts' coordinates (83 modal
coordinates of the pair, 84 with the drive line's rigid rotations) and modes up to
80 kHz, which make the exponentials and the per-step products 5-30 times dearer than the
lumped model's. The steppers therefore use the Ritz basis

    V = [φ_j (ω_j < 2π f_c),  R],   R = Σ_{ω_j ≥ 2π f_c} φ_j φ_jᵀ B / ω_j²   (M-orthonormalised)

of the system's modes below ``f_c`` = ``shafts.frequency_limit_Hz`` (the band the
Craig-Bampton reduction is converged in) and the static responses R of the dropped modes
to the loads B (the mesh projection g, the drive and brake torques): the projected system
has every kept mode exactly and the static response to every load exactly (the residual
flexibility of the dropped modes), so the dropped modes act quasi-statically. The
harmonic balance (the steady state, the stepper's periodic part) keeps every mode.

>>> import numpy as np
>>> K, M = np.diag([0.0, 1.0, 4.0, 1e6]), np.eye(4)
>>> V = ritz_basis(K, M, np.array([[0.0], [1.0], [1.0], [1.0]]), 0.25)
>>> V.shape, bool(np.allclose(V.T @ M @ V, np.eye(3)))
((4, 3), True)
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh

#: a residual direction whose mass is below this fraction of the largest is dependent
RESIDUAL_REL = 1e-10


def ritz_basis(K: np.ndarray, M: np.ndarray, loads: np.ndarray, f_cut_Hz: float) -> np.ndarray:
    """V (n × m), M-orthonormal and K-diagonal: the modes of (K, M) below ``f_cut_Hz``
    and the static residual response of the others to the columns of ``loads`` (n × l).
    All modes (V = the mode shapes) when none is above ``f_cut_Hz``."""
    w2, phi = eigh(K, M)
    keep = w2 < (2 * math.pi * float(f_cut_Hz)) ** 2
    if keep.all():
        return phi
    H = phi[:, ~keep]
    R = H @ ((H.T @ np.asarray(loads, dtype=float).reshape(K.shape[0], -1))
             / w2[~keep][:, None])
    s, U = eigh(R.T @ M @ R)
    ok = s > RESIDUAL_REL * s.max()
    R = R @ (U[:, ok] / np.sqrt(s[ok]))
    _, Ur = eigh(R.T @ K @ R)
    return np.column_stack([phi[:, keep], R @ Ur])


def first_order(M: np.ndarray, K: np.ndarray, C: np.ndarray, g: np.ndarray,
                mesh_damping: float) -> tuple[np.ndarray, np.ndarray]:
    """(A0, A1) of ṡ = (A0 + k_m(t) A1) s on s = [x, v]: M ẍ + (C + c_m g gᵀ) ẋ +
    (K + k_m g gᵀ) x = 0, general (full) matrices."""
    n = K.shape[0]
    Minv = np.linalg.inv(M)
    gg = np.outer(g, g)
    A0 = np.zeros((2 * n, 2 * n))
    A0[:n, n:] = np.eye(n)
    A0[n:, :n] = -Minv @ K
    A0[n:, n:] = -Minv @ (C + mesh_damping * gg)
    A1 = np.zeros((2 * n, 2 * n))
    A1[n:, :n] = -Minv @ gg
    return A0, A1


class ModalPropagation:
    """The pair model's deviation in the Ritz basis (:class:`.stepper.TimeStepper`).

    ``model`` a shafts :class:`~.model.DynamicModel` (diagonal modal form, M = 1): its
    coordinates x = V η; ``V`` (n × m), the projected stiffness ``K``, damping ``C``,
    projection ``g`` (m), and the maps between the full state [x, v] and [η, η̇]."""

    def __init__(self, model) -> None:
        sysm = model.system
        kd = np.diag(model.reduced_support_stiffness)
        loads = np.column_stack([model.reduced_projection, sysm.modal_load,
                                 sysm.modal_pinion_load])
        self.V = V = ritz_basis(kd, np.eye(kd.shape[0]), loads,
                                model.cfg.shafts.frequency_limit_Hz)
        self.size = V.shape[1]
        self.K = V.T @ kd @ V
        self.C = V.T @ np.diag(model.reduced_support_damping) @ V
        self.g = V.T @ model.reduced_projection
        self.pinion_load = V.T @ sysm.modal_pinion_load

    def first_order(self, mesh_damping: float) -> tuple[np.ndarray, np.ndarray]:
        """(A0, A1) of the projected deviation (M = 1)."""
        return first_order(np.eye(self.size), self.K, self.C, self.g, mesh_damping)

    def to_full(self, e: np.ndarray) -> np.ndarray:
        """[x, v] (…, 2n) of [η, η̇] (…, 2m)."""
        m = self.size
        return np.concatenate([e[..., :m] @ self.V.T, e[..., m:] @ self.V.T], axis=-1)

    def from_full(self, s: np.ndarray) -> np.ndarray:
        """[η, η̇] of [x, v]: the M-orthogonal projection onto the basis (M = 1)."""
        n = self.V.shape[0]
        return np.concatenate([s[..., :n] @ self.V, s[..., n:] @ self.V], axis=-1)

    def acceleration(self, e: np.ndarray, k, mesh_damping: float) -> np.ndarray:
        """η̈ (…, m) of the unloaded deviation at mesh stiffness ``k`` (…)."""
        m = self.size
        x, v = e[..., :m], e[..., m:]
        F = np.asarray(k) * (x @ self.g) + mesh_damping * (v @ self.g)
        return -(x @ self.K.T + v @ self.C.T + np.asarray(F)[..., None] * self.g)
