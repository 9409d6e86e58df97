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
from dataclasses import dataclass

import numpy as np

from gear_twin.core.contact import pdas_kernel
from gear_twin.core.contact.compliance import ToothCompliance
from gear_twin.core.contact.hertz import approach_and_slope
from gear_twin.core.contact.ltca_fallback import FALLBACK_FLOOR, fallback as _fallback  # noqa: F401
from gear_twin.core.contact.ltca_result import LOAD_THRESHOLD, LtcaResult, ltca_result
from gear_twin.core.contact.partial_contact import (local_compliance, partial_contact,
                                                    subcell_range)
from gear_twin.errors import GearTwinError, short_repr

__all__ = ["LOAD_THRESHOLD", "LoadSolution", "LtcaResult", "load_solutions", "normal_force",
           "results_of", "solve", "solve_fit_loads", "solve_loads", "solve_loads_of_fields",
           "solve_many"]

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
_LOCAL: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CSCALE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def normal_force(geo, torque_Nm: float) -> float:
    """F_n = T / (r_b1 cos β_b) (N) for the pinion torque T (N·m)."""
    return float(torque_Nm) / (geo.base_radius[0] * math.cos(geo.base_helix_angle))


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
    iterations: int = 0           # the solve's Newton iterations (its most)
    converged: np.ndarray | None = None   # (n,) converged in the batched iteration


def load_solutions(comp: ToothCompliance, torques, F, p, Z, iterations: int = 0,
                   converged=None) -> tuple[LoadSolution, ...]:
    """The :class:`LoadSolution` per torque of a solve's (F_n, loads, Z)."""
    return tuple(LoadSolution(float(T), float(F[i]), comp.phases, Z[i], p[i], int(iterations),
                              None if converged is None else converged[i])
                 for i, T in enumerate(torques))


def solve_fit_loads(comp: ToothCompliance, gaps: np.ndarray, torques_Nm, *, tol: float = 1e-6,
                    max_iter: int = 40, start: np.ndarray | None = None
                    ) -> tuple[LoadSolution, ...]:
    """:func:`solve_loads` as one :class:`LoadSolution` per torque (the same solve as
    :func:`solve_many`, bit for bit; :func:`results_of` gives its LtcaResults)."""
    torques, F, _, p, Z, it, conv, _, _ = _solve_loads(comp, gaps, torques_Nm, tol, max_iter,
                                                       start)
    return load_solutions(comp, torques, F, np.where(comp.mask, p, 0.0), Z, it, conv)


def results_of(comp: ToothCompliance, gaps: np.ndarray, solutions) -> list[LtcaResult]:
    """The :class:`LtcaResult` per solution of :func:`solve_fit_loads` (``gaps``: those it
    solved): the gaps after loading, pressures, shares and KKT of :func:`solve_many` from
    the loads, without solving again (bit for bit those of ``solve_many(comp, gaps,
    torques)`` for the same torques)."""
    solutions = list(solutions)
    torques = np.array([s.torque_Nm for s in solutions])
    F = np.array([s.normal_force for s in solutions])
    gaps = np.asarray(gaps, dtype=float)
    _check_gap_shape(comp, gaps, F.size)
    g = np.broadcast_to(gaps, (F.size,) + comp.mask.shape)
    conv = np.stack([np.ones(comp.mask.shape[0], dtype=bool) if s.converged is None
                     else s.converged for s in solutions])
    return _results(comp, torques, F, g, np.stack([s.loads for s in solutions]),
                    np.stack([s.approach for s in solutions]),
                    max(s.iterations for s in solutions), conv, _ranges(comp, gaps, g),
                    _local(comp, F))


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
    return _results(comp, torques, F, g, np.where(comp.mask, p, 0.0), Z, it, conv, rs, cs)


def _results(comp, torques, F, g, p, Z, it, conv, rs, cs) -> list[LtcaResult]:
    """The LtcaResults of a solve's loads p (masked) and approaches Z: the exact gaps
    after loading (nonlinear δ_H at the final loads), pressures, shares, KKT."""
    dH, _ = _hertz(comp, np.maximum(p, 0.0))
    if SUBCELL:
        dH = dH + partial_contact(p, rs, cs, comp.length)[0]
    h = np.where(comp.mask, g + np.einsum("kij,lkj->lki", comp.C, p) + dH - Z[..., None], 0.0)
    return [ltca_result(comp, torques[i], F[i], p[i], Z[i], h[i], it, conv[i])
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
    (:func:`gear_twin.core.contact.kernel_threads.threads`); each field's result is bit for
    bit that of ``solve_loads(comp, field, torques_Nm)`` (test_ltca_threads.py)."""
    if not len(fields):
        return []
    _, F, _, p, Z, _, _, _, _ = _solve_fields(comp, fields, torques_Nm, tol, max_iter)
    p = np.where(comp.mask, p, 0.0)
    L = F.size
    return [(F.copy(), p[i * L:(i + 1) * L], Z[i * L:(i + 1) * L]) for i in range(len(fields))]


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
    return _solve_fields(comp, [gaps], torques_Nm, tol, max_iter, start)


def _solve_fields(comp, fields, torques_Nm, tol, max_iter, start=None):
    """The solve of every gap field of ``fields`` at every torque, fields one after the
    other (systems: field × torque × position): (torques, F_n (L,), gaps, loads, Z,
    iterations, converged, sub-cell ranges, local compliances), the fallback applied. One
    field keeps its gaps a broadcast view (ranges once for a field the torques share)."""
    torques, F = _torques_and_forces(comp, torques_Nm)
    L, N = F.size, len(fields)
    gs, rss = [], []
    for gaps in fields:
        gaps = np.asarray(gaps, dtype=float)
        _check_gap_shape(comp, gaps, L)
        gs.append(np.broadcast_to(gaps, (L,) + comp.mask.shape))
        rss.append(_ranges(comp, gaps, gs[-1]))
    g, rs = (gs[0], rss[0]) if N == 1 else (np.concatenate(gs), np.concatenate(rss))
    cs = _local(comp, F)
    F_all, cs = (F, cs) if N == 1 else (np.tile(F, N), np.tile(cs, (N, 1, 1)))
    p, Z, _, it, conv = _pdas(comp, g, F_all, tol, max_iter, start, rs, cs)
    _fall_back(comp, g, F_all, tol, rs, cs, p, Z, conv)
    return torques, F, g, p, Z, it, conv, rs, cs


def solve(comp: ToothCompliance, gaps: np.ndarray, torque_Nm: float, **kw) -> LtcaResult:
    """LTCA at one pinion torque (N·m); see :func:`solve_many`."""
    return solve_many(comp, gaps, [torque_Nm], **kw)[0]
