"""Loaded tooth contact analysis (LTCA): load distribution, loaded TE, load share.

At every mesh position (a :class:`~gear_twin.core.contact.compliance.ToothCompliance` holds the contact
cells of all tooth pairs in mesh and their compliance) the contact problem is the
complementarity problem, for the cell loads p (N, normal to the flanks) and the rigid
approach Z (m, normal direction: the relative rotation of the bodies, the same at all
cells):
    h_i(p, Z) = g_i + Σ_j C_ij p_j + δ_H,i(p_i) + δ_s,i(p_i) − Z   (gap after loading, m)
    p_i >= 0,   h_i >= 0,   p_i h_i = 0,   Σ_i p_i = F_n,                           (1)

g the initial (unloaded) normal gaps of the modified flanks (from :mod:`gear_twin.core.flank.tca`),
C the tooth compliance (bending, shear, axial, foundation, face-width coupling) and
δ_H(p) the nonlinear Hertzian approach of each cell's line contact
(:func:`gear_twin.core.contact.hertz.approach`, load per unit length p_i / ℓ_i), δ_s the
partial contact of a cell over which the gap varies (:mod:`gear_twin.core.contact.partial_contact`,
<= 0; ``SUBCELL``). The normal force is F_n = T / (r_b1 cos β_b) for a pinion torque T.

Solver: semismooth Newton = primal-dual active set (PDAS, Hintermüller–Ito–Kunisch 2002)
with a Newton linearisation of δ_H, batched over all mesh positions × loads with fixed-
size padded matrices and masks. One iteration: active set A = {i : p_i − c h_i > 0};
solve (C + diag δ_H')_AA p_A = Z 1 − r_A with Σ p = F_n (Schur complement on Z, one
batched ``np.linalg.solve`` with two right-hand sides), p_I = 0. It stops when the active
set repeats and the Newton step is below ``tol``·F_n (quadratic convergence: the error left
is ~tol² F_n) and the gaps of the loaded cells are within ``GAP_TOL``; the KKT conditions
are then checked (:attr:`LtcaResult.kkt`). Systems that do not settle within ``max_iter`` fall back to a
serial projected active-set loop (:func:`_fallback`). With numba installed the same
iteration runs compiled, system by system (:mod:`gear_twin.core.contact.pdas_kernel`:
Cholesky of the tooth-pair blocks of C on the active cells; ``USE_KERNEL``); the numpy
path is the reference and the fallback.

Loaded transmission error: Z (the normal approach, m) → rotation of the gear θ2 =
Z / (r_b2 cos β_b), reported in arcsec; along the transverse line of action Z / cos β_b
(µm). Mesh stiffness K = F_n / Z (N/m, normal direction — the k_m of Eq. 13 and the
K_t = P/Z of Eq. 21 with P the normal force and Z the normal approach).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> from gear_twin.core.contact.compliance import build_compliance
>>> geo = GearGeometry.from_config(load_config())
>>> comp = build_compliance(geo, 48, 24)
>>> res = solve(comp, np.zeros(comp.mask.shape), 382.0)      # unmodified
>>> bool(abs(res.loads.sum(axis=1) / res.normal_force - 1).max() < 1e-9)
True
"""
from __future__ import annotations

import math
import os
import weakref
from dataclasses import dataclass, field

import numpy as np

from gear_twin.core.contact import pdas_kernel
from gear_twin.core.contact.compliance import ToothCompliance
from gear_twin.core.contact.hertz import approach_and_slope, max_pressure
from gear_twin.core.contact.ltca_fallback import FALLBACK_FLOOR, fallback as _fallback  # noqa: F401
from gear_twin.core.contact.misalignment import FaceLoad, face_load_of
from gear_twin.core.contact.partial_contact import (local_compliance, partial_contact,
                                                    subcell_range)
from gear_twin.errors import GearTwinError, short_repr
from gear_twin.units import MPA, to_arcsec, to_um

__all__ = ["LOAD_THRESHOLD", "LoadSolution", "LtcaResult", "load_solutions", "normal_force",
           "solve", "solve_fit_loads", "solve_loads", "solve_loads_of_fields", "solve_many"]

#: a cell "carries load" (edge / tip contact flags) above this fraction of F_n
LOAD_THRESHOLD = 1e-4
#: the semismooth Newton evaluates the Hertz slope of a cell at no less than this
#: fraction of the mean cell load F_n / cells (δ_H ~ p ln p has an infinite slope at 0)
NEWTON_FLOOR = 1e-6
#: the Newton stops only when the gaps of the cells loaded above the floor are within this
GAP_TOL = 1e-13     # of 0 (m): the partial contact's √p law is quadratic only close in
#: ... those loaded below the Newton floor within SUBFLOOR_GAP · GAP_TOL = 1e-10 m (their
#: δ_H is the floor's, scaled, so the Newton model is not exact there; unchecked before)
SUBFLOOR_GAP = pdas_kernel.SUBFLOOR_GAP
#: run the PDAS in the compiled kernel (:mod:`gear_twin.core.contact.pdas_kernel`, the
#: same iteration system by system) when numba is installed and the environment variable
#: GEAR_TWIN_NO_NUMBA_KERNEL is not set (also in the GA's spawned workers); False: numpy
USE_KERNEL = pdas_kernel.AVAILABLE and not os.environ.get("GEAR_TWIN_NO_NUMBA_KERNEL")
#: partial contact of the cells (:mod:`gear_twin.core.contact.partial_contact`); False:
#: centre gaps only (the model before, for the study of docs/ltca-tvms.md §5)
SUBCELL = True
WARM_POSITIONS = True   #: kernel: position k starts from k − 1's solution (pdas_kernel)
#: kernel: a cell in partial contact takes its Newton step in √p (pdas_kernel._sqrt_point_py)
SQRT_STEP = True
#: kernel: an active cell's gap from its Newton equation, not from C p (pdas_kernel)
ACTIVE_GAPS = True
_BLOCKS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_GROUPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCAL: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CSCALE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def normal_force(geo, torque_Nm: float) -> float:
    """F_n = T / (r_b1 cos β_b) (N) for the pinion torque T (N·m)."""
    return float(torque_Nm) / (geo.base_radius[0] * math.cos(geo.base_helix_angle))


@dataclass(frozen=True, eq=False)
class LtcaResult:
    """LTCA at one torque over one mesh cycle. Arrays over positions (n,) or cells
    (n, max_cells, padded, see ``mask``). SI units unless the name says otherwise."""

    torque_Nm: float
    normal_force: float           # N
    phases: np.ndarray            # (n,) fraction of the mesh cycle
    approach: np.ndarray          # (n,) m, normal approach Z (loaded TE, normal direction)
    lte_arcsec: np.ndarray        # (n,) arcsec of the gear, Z / (r_b2 cos β_b)
    lte_um: np.ndarray            # (n,) µm along the transverse line of action
    stiffness: np.ndarray         # (n,) N/m, K = F_n / Z
    loads: np.ndarray             # (n, m) N per cell
    gaps_loaded: np.ndarray       # (n, m) m, gap after loading (>= 0)
    pressure: np.ndarray          # (n, m) Pa, Hertz p0 per cell
    mask: np.ndarray              # (n, m) real cells
    pair: np.ndarray              # (n, m) tooth-pair index of the cells
    pair_ids: np.ndarray          # (P,) tooth-pair indices present in the cycle
    load_share: np.ndarray        # (n, P) fraction of F_n per tooth pair
    edge_load: np.ndarray         # (n,) fraction of F_n on face-end cells
    tip_load: np.ndarray          # (n, 2) fraction of F_n on cells at the path ends:
    #                               [:, 0] pinion tip (end E), [:, 1] gear tip (start A)
    iterations: int
    kkt: dict = field(default_factory=dict)
    face_load: FaceLoad | None = None   # load distribution along the face, K_Hβ

    @property
    def lte(self) -> np.ndarray:
        """The loaded transmission error as the normal approach Z (m)."""
        return self.approach

    lte_ptp_arcsec = property(lambda self: float(np.ptp(self.lte_arcsec)))
    lte_mean_arcsec = property(lambda self: float(np.mean(self.lte_arcsec)))

    @property
    def max_pressure(self) -> float:
        """Maximum Hertz pressure over the cycle (Pa)."""
        return float(self.pressure.max())

    @property
    def edge_contact(self) -> bool:
        """True if a face-end cell carries more than LOAD_THRESHOLD·F_n anywhere."""
        return bool((self.edge_load > LOAD_THRESHOLD).any())

    @property
    def tip_contact(self) -> bool:
        """True if a cell at the start or end of the path of contact carries more than
        LOAD_THRESHOLD·F_n anywhere (contact at the tip of either gear)."""
        return bool((self.tip_load > LOAD_THRESHOLD).any())

    @property
    def tip_contact_pinion(self) -> bool:
        """Load at the end of the path (the pinion tip, where the tip relief acts)."""
        return bool((self.tip_load[:, 0] > LOAD_THRESHOLD).any())

    @property
    def tip_contact_gear(self) -> bool:
        """Load at the start of the path (the gear tip on the pinion root)."""
        return bool((self.tip_load[:, 1] > LOAD_THRESHOLD).any())

    def summary(self) -> dict:
        """The figures of ``gear-twin ltca`` (units in the names)."""
        return {
            "torque_Nm": self.torque_Nm,
            "normal_force_N": self.normal_force,
            "lte_ptp_arcsec": self.lte_ptp_arcsec,
            "lte_mean_arcsec": self.lte_mean_arcsec,
            "lte_ptp_um": float(np.ptp(self.lte_um)),
            "mesh_stiffness_mean_N_per_m": float(self.stiffness.mean()),
            "mesh_stiffness_ptp_N_per_m": float(np.ptp(self.stiffness)),
            "max_contact_pressure_MPa": self.max_pressure / MPA,
            "edge_contact": self.edge_contact,
            "tip_contact": self.tip_contact,
            "tip_contact_pinion": self.tip_contact_pinion,
            "tip_contact_gear": self.tip_contact_gear,
            "max_edge_load_fraction": float(self.edge_load.max()),
            "max_tip_load_fraction_pinion": float(self.tip_load[:, 0].max()),
            "max_tip_load_fraction_gear": float(self.tip_load[:, 1].max()),
            "iterations": self.iterations,
            "kkt": dict(self.kkt),
            "khb": None if self.face_load is None else self.face_load.khb,
        }


@dataclass(frozen=True, eq=False)
class LoadSolution:
    """What a TVMS fit (:func:`gear_twin.core.contact.tvms.fit`) and a warm start read of
    one load's LTCA: the fields of :class:`LtcaResult` they use, without its gaps after
    loading, pressures, shares and KKT (:func:`solve_fit_loads`)."""

    torque_Nm: float
    normal_force: float           # N
    phases: np.ndarray            # (n,) fraction of the mesh cycle
    approach: np.ndarray          # (n,) m, normal approach Z
    loads: np.ndarray             # (n, m) N per cell


def load_solutions(comp: ToothCompliance, torques, F, p, Z) -> tuple[LoadSolution, ...]:
    """The :class:`LoadSolution` per torque of a solve's (F_n, loads, Z)."""
    return tuple(LoadSolution(float(T), float(F[i]), comp.phases, Z[i], p[i])
                 for i, T in enumerate(torques))


def solve_fit_loads(comp: ToothCompliance, gaps: np.ndarray, torques_Nm, *,
                    start: np.ndarray | None = None) -> tuple[LoadSolution, ...]:
    """:func:`solve_loads` as one :class:`LoadSolution` per torque (the same solve as
    :func:`solve_many`, bit for bit)."""
    F, p, Z = solve_loads(comp, gaps, torques_Nm, start=start)
    return load_solutions(comp, np.atleast_1d(np.asarray(torques_Nm, dtype=float)), F, p, Z)


# --------------------------------------------------------------------------- solver
def _hertz(comp: ToothCompliance, p: np.ndarray):
    """δ_H (m) and dδ_H/dp (m/N) per cell for cell loads p (..., n, m)."""
    E, nu = comp.youngs_modulus, comp.poisson_ratio
    q = p / comp.length
    d, slope = approach_and_slope(q, comp.radius_eff, E, nu, E, nu, comp.depth[0],
                                  comp.depth[1])
    return d, slope / comp.length


def _start(maskb, Fb, ncell, start):
    """Initial loads and active set (B, m): every cell active with the mean load, or
    ``start``'s active set rescaled to F."""
    if start is None:
        active = maskb.copy()
        return np.where(active, (Fb / ncell)[:, None], 0.0), active
    p0 = np.where(maskb, np.asarray(start, dtype=float).reshape(maskb.shape), 0.0)
    active = maskb & (p0 > 0)
    empty = ~active.any(axis=1)
    active[empty] = maskb[empty]
    p0[empty] = np.where(maskb[empty], 1.0, 0.0)
    return p0 * (Fb / p0.sum(axis=1))[:, None], active


def _blocks(comp: ToothCompliance):
    """The blocks of ``comp.C`` (:func:`pdas_kernel.block_starts`), cached; None if C is
    not exactly symmetric (the kernel's Cholesky needs it: the numpy path runs)."""
    if comp not in _BLOCKS:
        C = comp.C
        sym = bool(np.array_equal(C, np.swapaxes(C, 1, 2)))
        _BLOCKS[comp] = pdas_kernel.block_starts(comp.pair, comp.mask, C) if sym else None
    return _BLOCKS[comp]


def _c_scale(comp: ToothCompliance) -> float:
    """1 / median(C_ii) over the real cells (N/m), the PDAS parameter c; cached."""
    if comp not in _CSCALE:
        _CSCALE[comp] = 1.0 / np.median(np.einsum("kii->ki", comp.C)[comp.mask])
    return _CSCALE[comp]


def _local(comp: ToothCompliance, F: np.ndarray) -> np.ndarray:
    """:func:`local_compliance` (L, n, m), cached per compliance and loads (it depends on
    no gap: the fit loads of every candidate share it); a fresh copy each call."""
    per = _LOCAL.setdefault(comp, {})
    key = np.asarray(F, dtype=float).tobytes()
    if key not in per:
        if len(per) >= 16:
            per.clear()
        per[key] = local_compliance(comp, F)
    return per[key].copy()


def _pdas(comp: ToothCompliance, gaps: np.ndarray, F: np.ndarray, tol: float,
          max_iter: int, start: np.ndarray | None = None, rs=None, cs=None):
    """Batched semismooth Newton / PDAS for (1). gaps (L, n, m), F (L,) -> p, Z, h, it,
    converged flags (L, n). Only the systems not yet converged are iterated. ``start``
    (L, n, m): loads of a neighbouring solution (warm start: its active set, rescaled to
    F); default every cell active with the mean load."""
    C = comp.C
    mask = comp.mask
    L = F.size
    n, m = mask.shape
    B = L * n
    # flatten (load, position) -> system index b
    maskb = np.broadcast_to(mask, (L, n, m)).reshape(B, m)
    Fb = np.repeat(F, n)                                     # (B,)
    g = np.where(maskb, np.asarray(gaps).reshape(B, m), 0.0)
    ncell = maskb.sum(axis=1)
    c_scale = _c_scale(comp)                                 # N/m, PDAS parameter
    p, active = _start(maskb, Fb, ncell, start)
    rs = subcell_range(comp, g.reshape(L, n, m)) if rs is None else rs
    rsub = rs.reshape(B, m) * SUBCELL
    csub = (_local(comp, F) if cs is None else cs).reshape(B, m)
    blocks = _blocks(comp) if USE_KERNEL and pdas_kernel.ready() else None
    if blocks is not None:
        Z, h, conv, its = pdas_kernel.pdas_batch(
            C, mask, blocks, np.tile(np.arange(n), L), Fb, g, comp.length,
            comp.radius_eff, comp.depth[0], comp.depth[1], p, active,
            comp.youngs_modulus, comp.poisson_ratio, c_scale, NEWTON_FLOOR, tol, max_iter,
            rsub, csub, GAP_TOL, *((comp.pair, comp.face) * WARM_POSITIONS),
            sqrt_step=SQRT_STEP, active_gaps=ACTIVE_GAPS)
        return (p.reshape(L, n, m), Z.reshape(L, n), h.reshape(L, n, m), int(its.max()),
                conv.reshape(L, n))
    Cb = np.broadcast_to(C, (L, n, m, m)).reshape(B, m, m)
    length = np.broadcast_to(comp.length, (L, n, m)).reshape(B, m)
    Reff = np.broadcast_to(comp.radius_eff, (L, n, m)).reshape(B, m)
    d1 = np.broadcast_to(comp.depth[0], (L, n, m)).reshape(B, m)
    d2 = np.broadcast_to(comp.depth[1], (L, n, m)).reshape(B, m)
    E, nu = comp.youngs_modulus, comp.poisson_ratio
    p_floor = (NEWTON_FLOOR * Fb / ncell)[:, None]            # N, Newton floor of δ_H
    Z = np.zeros(B)
    h = np.zeros((B, m))
    converged = np.zeros(B, dtype=bool)
    todo = np.arange(B)
    it = 0
    # δ_H and its slope at the linearisation point of the systems still iterating
    dH, slope = approach_and_slope(np.maximum(p, p_floor) / length, Reff, E, nu, E, nu,
                                   d1, d2)
    for it in range(1, max_iter + 1):
        a = active[todo]
        pt = p[todo]
        every = todo.size == B
        Ct = Cb if every else Cb[todo]
        ell, Rt, d1t, d2t = length[todo], Reff[todo], d1[todo], d2[todo]
        gt, Ft, mt = g[todo], Fb[todo], maskb[todo]
        rt, ct = rsub[todo], csub[todo]
        plin = np.maximum(pt, p_floor[todo])
        ds, dss = partial_contact(pt, rt, ct, ell)           # δ_s: linearised at p
        T = slope / ell + dss
        r = gt + dH - slope / ell * plin + ds - dss * np.maximum(pt, 0.0)
        af = a.astype(float)
        # M = C_AA (rows / columns of inactive cells zeroed) + diag(δ_H' on A, 1 off A),
        # built in place (the same numbers as C * (a aᵀ) + diag, in two passes)
        M = np.multiply(Ct, af[:, :, None])
        M *= af[:, None, :]
        M.reshape(M.shape[0], m * m)[:, ::m + 1] += np.where(a, T, 1.0)
        rhs = np.stack([af, af * r], axis=-1)
        X = np.linalg.solve(M, rhs)
        x1, x2 = X[..., 0], X[..., 1]
        Zt = (Ft + x2.sum(axis=1)) / x1.sum(axis=1)
        p_new = np.where(a, Zt[:, None] * x1 - x2, 0.0)
        # δ_H at the new iterate (also the next linearisation point)
        plin_new = np.maximum(p_new, p_floor[todo])
        dH_new, slope_new = approach_and_slope(plin_new / ell, Rt, E, nu, E, nu, d1t, d2t)
        # (below the floor δ_H is scaled linearly to 0; the exact gaps are recomputed
        # after convergence)
        dH_gap = dH_new * np.clip(p_new / plin_new, 0.0, 1.0) + \
            partial_contact(p_new, rt, ct, ell)[0]
        ht = gt + np.einsum("bij,bj->bi", Ct, p_new) + dH_gap - Zt[:, None]
        ht = np.where(mt, ht, 0.0)
        step = np.abs(p_new - pt).max(axis=1)
        new_a = mt & (p_new - c_scale * ht > 0)
        gres = np.abs(np.where(p_new >= p_floor[todo], ht, np.where(
            p_new > 0, ht / SUBFLOOR_GAP, 0.0))).max(axis=1)
        done = (new_a == a).all(axis=1) & (step <= tol * Ft) & \
            (np.where(mt, p_new, 0.0).min(axis=1) >= 0) & (gres <= GAP_TOL)
        p[todo], Z[todo], h[todo] = p_new, Zt, ht
        active[todo] = new_a
        converged[todo] = done
        keep = ~done
        todo = todo[keep]
        dH, slope = dH_new[keep], slope_new[keep]
        if todo.size == 0:
            break
    return (p.reshape(L, n, m), Z.reshape(L, n), h.reshape(L, n, m), it,
            converged.reshape(L, n))


def solve_many(comp: ToothCompliance, gaps: np.ndarray, torques_Nm, *, tol: float = 1e-6,
               max_iter: int = 40, start: np.ndarray | None = None) -> list[LtcaResult]:
    """LTCA at several pinion torques (N·m) for the same modification, batched.

    ``gaps``: initial normal gaps (m), shape (n_positions, max_cells) as
    ``comp.mask`` (values on padded cells are ignored), e.g. from
    :func:`gear_twin.core.flank.tca.gap_field`, or one such array per torque
    (n_torques, n_positions, max_cells: load-dependent gaps, e.g. the shafts' tilt).
    ``start``: (n_torques, n_positions, max_cells) loads of a neighbouring solution to
    warm-start the solver (same solution, fewer iterations; the compiled kernel takes it
    for the first position and starts each later one from the one before it,
    ``WARM_POSITIONS``). Returns one
    :class:`LtcaResult` per torque.
    """
    torques, F, g, p, Z, it, conv, rs, cs = _solve_loads(comp, gaps, torques_Nm, tol,
                                                         max_iter, start)
    # exact gaps after loading (nonlinear δ_H at the final loads)
    p = np.where(comp.mask, p, 0.0)
    dH, _ = _hertz(comp, np.maximum(p, 0.0))
    if SUBCELL:
        dH = dH + partial_contact(p, rs, cs, comp.length)[0]
    h = np.where(comp.mask, g + np.einsum("kij,lkj->lki", comp.C, p) + dH - Z[..., None], 0.0)
    return [_result(comp, torques[i], F[i], p[i], Z[i], h[i], it, conv[i])
            for i in range(len(torques))]


def solve_loads(comp: ToothCompliance, gaps: np.ndarray, torques_Nm, *, tol: float = 1e-6,
                max_iter: int = 40, start: np.ndarray | None = None):
    """(F_n (L,) N, cell loads (L, n, m) N, approach Z (L, n) m) of :func:`solve_many`
    (the same solve, the same arguments) without its :class:`LtcaResult` (gaps after
    loading, pressures, shares, KKT): what a TVMS fit and a warm start read."""
    _, F, _, p, Z, _, _, _, _ = _solve_loads(comp, gaps, torques_Nm, tol, max_iter, start)
    return F, np.where(comp.mask, p, 0.0), Z


def solve_loads_of_fields(comp: ToothCompliance, fields, torques_Nm, *, tol: float = 1e-6,
                          max_iter: int = 40) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`solve_loads` of several gap fields at the same torques in one solve: one
    (F_n, loads, Z) per field of ``fields`` (each (n, m), or (L, n, m) per torque), every
    field's systems started cold. The fields' systems are independent chains (no warm
    start links two of them), which the compiled kernel runs on its threads
    (:func:`gear_twin.core.contact.pdas_kernel.threads`); each field's result is bit for
    bit that of ``solve_loads(comp, field, torques_Nm)`` (test_ltca_threads.py)."""
    fields = [np.asarray(f, dtype=float) for f in fields]
    if not fields:
        return []
    torques, F = _torques_and_forces(comp, torques_Nm)
    L = F.size
    gs, rss = [], []
    for gaps in fields:
        _check_gap_shape(comp, gaps, L)
        gs.append(np.broadcast_to(gaps, (L,) + comp.mask.shape))
        rss.append(_ranges(comp, gaps, gs[-1]))
    N = len(fields)
    g = np.concatenate(gs)
    rs = np.concatenate(rss)
    F_all = np.tile(F, N)
    cs = np.tile(_local(comp, F), (N, 1, 1))
    p, Z, _, _, conv = _pdas(comp, g, F_all, tol, max_iter, None, rs, cs)
    _fall_back(comp, g, F_all, tol, rs, cs, p, Z, conv)
    p = np.where(comp.mask, p, 0.0)
    return [(F.copy(), p[i * L:(i + 1) * L], Z[i * L:(i + 1) * L]) for i in range(N)]


def _torques_and_forces(comp, torques_Nm):
    geo = comp.geometry
    torques = np.atleast_1d(np.asarray(torques_Nm, dtype=float))
    if (torques <= 0).any():
        raise GearTwinError("must be > 0", key="torque", value=torques.tolist(),
                            shown=f"{short_repr(torques.tolist())} N·m")
    return torques, np.array([normal_force(geo, t) for t in torques])


def _check_gap_shape(comp, gaps, L) -> None:
    if gaps.shape != comp.mask.shape and gaps.shape != (L,) + comp.mask.shape:
        raise ValueError(f"gaps shape {gaps.shape} != cells {comp.mask.shape}")


def _ranges(comp, gaps, g):
    """The partial-contact gap ranges of ``g`` (L, n, m): once when every torque has the
    same gaps ``gaps`` (n, m) (identical values)."""
    return np.broadcast_to(subcell_range(comp, gaps), g.shape) if gaps.ndim == 2 else \
        subcell_range(comp, g)


def _fall_back(comp, g, F, tol, rs, cs, p, Z, conv) -> None:
    """The serial fallback (:func:`_fallback`) for the systems the PDAS left unconverged,
    in place."""
    if not conv.all():
        for li, k in zip(*np.nonzero(~conv)):
            pk, zk = _fallback(comp, g[li, k], F[li], k, tol,
                               rs[li, k] if SUBCELL else None, cs[li, k])
            p[li, k] = pk
            Z[li, k] = zk


def _solve_loads(comp, gaps, torques_Nm, tol, max_iter, start):
    torques, F = _torques_and_forces(comp, torques_Nm)
    gaps = np.asarray(gaps, dtype=float)
    L = F.size
    _check_gap_shape(comp, gaps, L)
    g = np.broadcast_to(gaps, (L,) + comp.mask.shape)
    rs = _ranges(comp, gaps, g)
    cs = _local(comp, F)
    p, Z, h, it, conv = _pdas(comp, g, F, tol, max_iter, start, rs, cs)
    _fall_back(comp, g, F, tol, rs, cs, p, Z, conv)
    return torques, F, g, p, Z, it, conv, rs, cs


def solve(comp: ToothCompliance, gaps: np.ndarray, torque_Nm: float, **kw) -> LtcaResult:
    """LTCA at one pinion torque (N·m); see :func:`solve_many`."""
    return solve_many(comp, gaps, [torque_Nm], **kw)[0]


def _cell_groups(comp: ToothCompliance):
    """(pair_ids, groups): 0/1 weights (P + 3, n, m) of the real cells of each tooth pair
    of ``pair_ids``, of the face-end cells, of the cells at the end E (pinion tip) and at
    the start A (gear tip) of the path of contact; cached per compliance."""
    out = _GROUPS.get(comp)
    if out is None:
        geo, mask = comp.geometry, comp.mask
        pair_ids = np.unique(comp.pair[mask])
        ppl = comp.grid.points_per_line
        edge = mask & ((comp.face_index == 0) | (comp.face_index == ppl - 1))
        s_a, s_e = geo.path_of_contact
        ds = max(comp.grid.cell_width * math.tan(geo.base_helix_angle),
                 geo.transverse_base_pitch / comp.n_positions)
        groups = [mask & (comp.pair == j) for j in pair_ids] + [
            edge, mask & (comp.roll >= s_e - ds), mask & (comp.roll <= s_a + ds)]
        out = _GROUPS[comp] = (pair_ids, np.stack(groups).astype(float))
    return out


def _result(comp, T, F, p, Z, h, it, conv) -> LtcaResult:
    geo = comp.geometry
    mask = comp.mask
    cb = math.cos(geo.base_helix_angle)
    p = np.where(mask, p, 0.0)
    # Hertz pressure per cell
    p0 = np.where(mask, max_pressure(np.maximum(p, 0) / comp.length, comp.radius_eff,
                                     comp.contact_modulus), 0.0)
    # load share per tooth pair, edge (face-end cells) and tip (path-end cells) loads
    pair_ids, groups = _cell_groups(comp)
    sums = np.einsum("gkm,km->kg", groups, p) / F
    share, edge_load, tip_load = sums[:, :-3], sums[:, -3], sums[:, -2:]
    scale_h = np.abs(Z).max() + 1e-30
    kkt = {
        "force_error_rel": float(np.abs(p.sum(axis=1) / F - 1).max()),
        "min_load_N": float(np.where(mask, p, np.inf).min()),
        "max_penetration_m": float(max(0.0, -np.where(mask, h, np.inf).min())),
        "max_complementarity_m": float(np.abs(np.where(mask, p * h, 0.0)).max() / F),
        "max_active_gap_rel": float(np.abs(np.where(p > 0, h, 0.0)).max() / scale_h),
        "converged_batched": bool(np.all(conv)),
    }
    rb2 = geo.base_radius[1]
    return LtcaResult(
        torque_Nm=float(T), normal_force=float(F), phases=comp.phases, approach=Z.copy(),
        lte_arcsec=to_arcsec(Z / (rb2 * cb)), lte_um=to_um(Z / cb),
        stiffness=F / Z, loads=p, gaps_loaded=h, pressure=p0, mask=mask, pair=comp.pair,
        pair_ids=pair_ids, load_share=share, edge_load=edge_load, tip_load=tip_load,
        iterations=int(it), kkt=kkt, face_load=face_load_of(p, comp))
