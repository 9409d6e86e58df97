"""Compiled (numba) kernel of the LTCA's semismooth Newton / PDAS iteration.

The same iteration as the batched numpy solver :func:`gear_twin.core.contact.ltca._pdas`
(see :mod:`gear_twin.core.contact.ltca` for the contact problem), run system by system:
for the cell loads p (N) and the approach Z (m) of one mesh position at one load F_n,

    active set    A = {i : p_i − c h_i > 0},  c = 1 / median(C_ii)  (N/m)
    linearisation δ_H(p) ≈ δ_H(p̄) + T (p − p̄),  T = dδ_H/dp at p̄ = max(p, p_floor)
    Newton step   (C_AA + diag T_A) x1 = 1,  (C_AA + diag T_A) x2 = r_A,
                  r = g + δ_H(p̄) − T p̄,  Z = (F_n + Σ x2) / Σ x1,  p_A = Z x1 − x2,
    gap           h = g + C p + δ_H(p) min(1, p / p̄) + δ_s(p) − Z           (m)

with the partial contact δ_s of a cell (``rsub``, ``csub``; :mod:`.partial_contact`) linearised
at p itself (its slope is finite at 0) and added to δ_H and T, and the same stop (active
set repeated, max |Δp| <= tol F_n, p >= 0, |h| <= ``gap_tol`` on the cells loaded above
the floor). The Newton matrix is symmetric positive definite (C a symmetric compliance,
T > 0): it is factored by Cholesky, on the active cells only (for an exactly symmetric C;
a pivot <= 0 leaves the system to the serial fallback). C couples the cells of one tooth
pair and (the rim coupling) those of adjacent pairs only, so the factorisation is an
envelope (skyline) Cholesky that skips what lies before each row's envelope (``block``,
:mod:`.envelope`). C p is summed over the active cells only (p is 0 elsewhere), the Hertz
terms of a cell at the load floor (every inactive one) once per system; with
``active_gaps`` (``ltca.ACTIVE_GAPS``) an active cell's g + (C p)_i − Z is read off its
Newton equation, −(δ_H(p̄) + T (p − p̄)) (to round-off, ~1e-19 m), so C p is summed for
the inactive cells only (~9 % of the kernel; loads bit-identical for the designs
measured). The arithmetic differs from the numpy path by round-off only (LU vs Cholesky,
libm vs numpy transcendentals): loads agree to ~1e-12 F_n (test/test_pdas_kernel.py).

Start (``pair`` and ``face`` given, ``ltca.WARM_POSITIONS``): a system whose previous one is
the previous mesh position at the same load, converged, starts from that solution moved
with the contact lines (:func:`.kernel_start.start_from_previous`: per tooth pair the line load
interpolated along the face, scaled to F_n), not from the all-active start: 990 instead of
1 160 Newton steps per three-load solve at 48 x 48; loads within 1e-9 F_n of numpy (test).
The systems no such start links (chains) run on threads (``nogil``, :mod:`.kernel_threads`).

Step in √p (``sqrt_step``, ``ltca.SQRT_STEP``): a cell in partial contact has the gap law
δ_s = −(√r − √u)², u ∝ p, whose slope grows without bound as its load falls, so Newton
steps in p crawl to the patch edge. Such a cell takes the same step in y = √p: the solve is
unchanged (Δy = Δp / (2√p)), only the next linearisation point moves, to (√p + Δp/(2√p))²,
and a cell whose √p stays > 0 stays in contact (:func:`_sqrt_point_py`). The stop is
unchanged and tested on the Newton iterate: loads within 1e-10 F_n of the p-step path
(measured; test 1e-9), ~500 instead of ~750 Newton steps per three-load solve at 48 x 48.

Why: numpy's batched solves cost ~2.5 ms per Newton iteration of a three-load TVMS
(docs/misalignment.md, "Speed"). Without numba (``AVAILABLE`` False) the numpy path runs.
``cache=True``: the compiled code is kept in this user's private folder, verified before
it is loaded (:mod:`gear_twin.runtime.jitcache`): a GA worker loads it (0.29 s) instead of
compiling (1.7 s). ``error_model="numpy"``: a division by zero gives inf / nan (reported by
the callers as a non-finite result) instead of raising.
"""
from __future__ import annotations

import importlib.util
import math

import numpy as np

from gear_twin.core.contact.envelope import block_starts
from gear_twin.core.contact.kernel_start import start_from_previous as _start_from_previous_py
from gear_twin.core.contact.kernel_threads import run_chains
from gear_twin.runtime import jitcache

__all__ = ["AVAILABLE", "block_starts", "pdas_batch"]

#: numba is installed (it is imported, and the kernel loaded from its cache or compiled,
#: at the first :func:`pdas_batch` call: ``import numba`` costs ~0.2 s, not paid by the
#: commands that run no LTCA)
AVAILABLE = importlib.util.find_spec("numba") is not None

#: partial_contact.LINEAR_BELOW (the kernel imports no gear_twin module)
LINEAR_BELOW = 1e-4
#: ltca.SUBFLOOR_GAP (the kernel imports no gear_twin module)
SUBFLOOR_GAP = 1000.0
#: cap of t = d / a in the Hertz depth term (a -> 0), as in hertz.approach_and_slope
T_CAP = 1e100


def _hertz_py(q, R, E, nu, d1, d2):
    """δ_H / q and dδ_H/dq (scalar) of hertz.approach_and_slope for equal materials
    (asinh t = log(t + √(1 + t²)) with the root already at hand; t = d / a > 0)."""
    e_star = 1.0 / (2.0 * (1.0 - nu * nu) / E)
    a = math.sqrt(4.0 * q * R / (math.pi * e_star))
    c = 2.0 / (math.pi * E)
    f = 0.0
    df = 0.0
    for d in (d1, d2):
        t = min(d / max(a, 2.2250738585072014e-308), T_CAP)
        r = math.sqrt(1.0 + t * t)
        f += c * ((1.0 - nu * nu) * math.log(t + r) - nu * (1.0 + nu) * t / (r + t))
        g_prime = 1.0 / ((r + t) ** 2 * r)
        df += c * 0.5 * (-(1.0 - nu * nu) * t / r + nu * (1.0 + nu) * t * g_prime)
    return f, f + df


def _cell_hertz_py(pl, pf, dH_floor, T_floor, L, R, E, nu, d1, d2):
    """(δ_H, T) of a cell of length L (m) at the linearisation load pl >= pf (N): the
    values at the load floor pf, computed once per system, when pl is the floor."""
    if pl == pf:
        return dH_floor, T_floor
    f, s = _hertz(pl / L, R, E, nu, d1, d2)
    return pl / L * f, s / L


def _partial_py(p, r, c, L):
    """(δ_s, dδ_s/dp) of the partial contact of a cell (partial_contact.partial_contact):
    with u = c p / L, −(√r − √u)² and (c / L)(√r / √u − 1) for u < r, else 0; the chord
    from (0, −r) below u = LINEAR_BELOW r."""
    u = c * max(p, 0.0) / L
    if not u < r:
        return 0.0, 0.0
    if u < LINEAR_BELOW * r:
        k = (2.0 / math.sqrt(LINEAR_BELOW) - 1.0) * c / L
        return -r + k * max(p, 0.0), k
    su = math.sqrt(u)
    sr = math.sqrt(r)
    return -(sr - su) * (sr - su), (c / L) * (sr / su - 1.0)


def _sqrt_point_py(po, pn, pr):
    """Next linearisation point of a cell in partial contact (load po > 0 below pr, where
    all of it touches) after the Newton step po -> pn: that step in √p, (√po + (pn − po) /
    (2√po))², capped at pr; pn when pn or po >= pr (no √ law) or when √p would be <= 0."""
    if pn >= pr or po >= pr:
        return pn
    y = (po + pn) / (2.0 * math.sqrt(po))
    if not y > 0.0:
        return pn
    return min(y * y, pr)


def _pdas_batch_py(C, mask, block, pos, F, g, length, reff, d1, d2, rsub, csub, p, active,
                   E, nu, c_scale, floor_frac, tol, max_iter, gap_tol, warm, sqrt_step,
                   active_gaps, pair, face, Z, h, conv, iters):
    B = F.shape[0]
    m = mask.shape[1]
    idx = np.empty(m, dtype=np.int64)
    bs = np.empty(m, dtype=np.int64)
    M = np.empty((m, m))
    x1 = np.empty(m)
    x2 = np.empty(m)
    dH = np.empty(m)
    T = np.empty(m)
    pn = np.empty(m)
    dHf = np.empty(m)
    Tf = np.empty(m)
    pw = np.empty(m)
    dinv = np.empty(m)
    for b in range(B):
        k = pos[b]
        if warm and b > 0 and conv[b - 1] and pos[b - 1] == k - 1 and F[b - 1] == F[b]:
            _start_prev(b, k, k - 1, mask, pair, face, length, p, active, F, pw)
        ncell = 0
        for i in range(m):
            if mask[k, i]:
                ncell += 1
        pf = floor_frac * F[b] / ncell
        # Hertz at the load floor p_floor, once per system: a cell at or below the floor
        # (every inactive one) takes these values (the same call: bit-identical)
        for i in range(m):
            if mask[k, i]:
                f, s = _hertz(pf / length[k, i], reff[k, i], E, nu, d1[k, i], d2[k, i])
                dHf[i] = pf / length[k, i] * f
                Tf[i] = s / length[k, i]
        for i in range(m):
            if mask[k, i]:
                pl = max(p[b, i], pf)
                dH[i], T[i] = _cell_hertz(pl, pf, dHf[i], Tf[i], length[k, i],
                                          reff[k, i], E, nu, d1[k, i], d2[k, i])
                ds, ts = _partial(p[b, i], rsub[b, i], csub[b, i], length[k, i])
                dH[i] += ds + ts * (pl - max(p[b, i], 0.0))    # its tangent, read at pl
                T[i] += ts
        for it in range(1, max_iter + 1):
            iters[b] = it
            na = 0
            for i in range(m):
                if active[b, i]:
                    idx[na] = i
                    na += 1
            # first active cell of each active cell's envelope (non-decreasing starts)
            ptr = 0
            for ii in range(na):
                while idx[ptr] < block[k, idx[ii]]:
                    ptr += 1
                bs[ii] = ptr
            # envelope Cholesky of (C + diag T) on the active cells: row ii of the factor
            # is non-zero from bs[ii] on (no fill-in before the first non-zero of a row);
            # two entries of a row per pass over it (each sum in the order of one at a
            # time: bit-identical; ~1.1x, half the short inner loops)
            fail = False
            for ii in range(na):
                if fail:
                    break
                i = idx[ii]
                b0 = bs[ii]
                ub0 = np.uint64(b0)
                jj = b0
                while jj < ii:          # two off-diagonal entries per pass over the row
                    sa = C[k, i, np.uint64(idx[jj])]
                    sb = C[k, i, np.uint64(idx[jj + 1])]
                    for kk in range(ub0, np.uint64(jj)):
                        mik = M[ii, kk]
                        sa -= mik * M[jj, kk]
                        sb -= mik * M[jj + 1, kk]
                    M[ii, jj] = sa * dinv[jj]
                    sb -= M[ii, jj] * M[jj + 1, jj]
                    if jj + 1 == ii:
                        break
                    M[ii, jj + 1] = sb * dinv[jj + 1]
                    jj += 2
                if jj + 1 == ii:        # the diagonal came with the last pair
                    s = sb
                else:
                    s = C[k, i, np.uint64(idx[ii])]
                    for kk in range(ub0, np.uint64(ii)):
                        s -= M[ii, kk] * M[ii, kk]
                if not s + T[i] > 0.0:      # not positive definite: fallback
                    fail = True
                    break
                M[ii, ii] = math.sqrt(s + T[i])
                dinv[ii] = 1.0 / M[ii, ii]
            if fail:                # conv[b] stays False: the serial fallback solves it
                break
            # right-hand sides 1 and r = g + δ_H − T p̄ (forward, then back substitution)
            for ii in range(na):
                i = idx[ii]
                pl = max(p[b, i], pf)
                s1 = 1.0
                s2 = g[b, i] + dH[i] - T[i] * pl
                for kk in range(np.uint64(bs[ii]), np.uint64(ii)):
                    s1 -= M[ii, kk] * x1[kk]
                    s2 -= M[ii, kk] * x2[kk]
                x1[ii] = s1 * dinv[ii]
                x2[ii] = s2 * dinv[ii]
            for ii in range(na - 1, -1, -1):
                uii = np.uint64(ii)
                s1 = x1[uii]
                s2 = x2[uii]
                for kk in range(uii + np.uint64(1), np.uint64(na)):
                    if bs[kk] > ii:
                        break
                    s1 -= M[kk, uii] * x1[kk]
                    s2 -= M[kk, uii] * x2[kk]
                x1[uii] = s1 * dinv[uii]
                x2[uii] = s2 * dinv[uii]
            sx1 = 0.0
            sx2 = 0.0
            for ii in range(na):
                sx1 += x1[ii]
                sx2 += x2[ii]
            z = (F[b] + sx2) / sx1
            for i in range(m):
                pn[i] = 0.0
            for ii in range(na):
                pn[idx[ii]] = z * x1[ii] - x2[ii]
            # δ_H at the new iterate (the next linearisation point), gaps, active set
            step = 0.0
            pmin = np.inf
            gres = 0.0
            same = True
            for i in range(m):
                step = max(step, abs(pn[i] - p[b, i]))
                if not mask[k, i]:
                    h[b, i] = 0.0
                    continue
                pmin = min(pmin, pn[i])
                lin = 0.0
                if active[b, i]:    # g + C pn − z of an active cell, from its Newton equation
                    lin = -(dH[i] + T[i] * (pn[i] - max(p[b, i], pf)))
                pl = max(pn[i], pf)
                dH[i], T[i] = _cell_hertz(pl, pf, dHf[i], Tf[i], length[k, i], reff[k, i],
                                          E, nu, d1[k, i], d2[k, i])
                hi = dH[i] * min(max(pn[i] / pl, 0.0), 1.0)
                if rsub[b, i] > 0.0:
                    ds, ts = _partial(pn[i], rsub[b, i], csub[b, i], length[k, i])
                    dH[i] += ds + ts * (pl - max(pn[i], 0.0))   # its tangent, read at pl
                    T[i] += ts
                    hi += ds
                if active[b, i] and active_gaps:
                    hi += lin
                else:
                    hi += g[b, i] - z
                    for jj in range(na):            # pn is 0 off the active cells
                        j = np.uint64(idx[jj])
                        hi += C[k, i, j] * pn[j]
                h[b, i] = hi
                if pn[i] >= pf:
                    gres = max(gres, abs(hi))
                elif pn[i] > 0.0:           # loaded below the floor: SUBFLOOR_GAP × looser
                    gres = max(gres, abs(hi) / SUBFLOOR_GAP)
            for i in range(m):
                na_i = mask[k, i] and (pn[i] - c_scale * h[b, i] > 0.0)
                pb = pn[i]
                if sqrt_step and active[b, i] and rsub[b, i] > 0.0 and p[b, i] > pf:
                    pb = _sqrt_point(p[b, i], pn[i], rsub[b, i] * length[k, i] / csub[b, i])
                    if pb != pn[i]:
                        na_i = True          # the step in √p keeps the cell in contact
                if na_i != active[b, i]:
                    same = False
                active[b, i] = na_i
                p[b, i] = pn[i]
                if pb != pn[i] and na_i:     # the next linearisation point
                    p[b, i] = pb
                    pl = max(pb, pf)
                    dH[i], T[i] = _cell_hertz(pl, pf, dHf[i], Tf[i], length[k, i],
                                              reff[k, i], E, nu, d1[k, i], d2[k, i])
                    ds, ts = _partial(pb, rsub[b, i], csub[b, i], length[k, i])
                    dH[i] += ds + ts * (pl - pb)
                    T[i] += ts
            Z[b] = z
            if same and step <= tol * F[b] and pmin >= 0.0 and gres <= gap_tol:
                conv[b] = True
                for i in range(m):           # the accepted iterate is the Newton one
                    p[b, i] = pn[i]
                break


# the compiled ones after _compiled() (numba resolves globals then)
_hertz, _cell_hertz, _partial, _sqrt_point, _start_prev = (
    _hertz_py, _cell_hertz_py, _partial_py, _sqrt_point_py, _start_from_previous_py)
_KERNEL: list = []


def ready() -> bool:
    """True when the compiled kernel can run: numba importable and its cache in a private,
    verified folder (:func:`gear_twin.runtime.jitcache.numba_module`; else one note and the
    numpy path)."""
    return AVAILABLE and _compiled() is not None


def _compiled():
    """The compiled batch function (numba.njit, cache=True, its cache in this user's
    private folder), built once per process; None without such a folder."""
    if not _KERNEL:
        global _hertz, _cell_hertz, _partial, _start_prev, _sqrt_point
        numba = jitcache.numba_module()
        if numba is None:
            _KERNEL.append(None)
            return None
        inline = numba.njit(cache=True, inline="always", error_model="numpy")
        _hertz, _cell_hertz, _partial, _sqrt_point = (
            inline(f) for f in (_hertz_py, _cell_hertz_py, _partial_py, _sqrt_point_py))
        _start_prev = numba.njit(cache=True, error_model="numpy")(_start_from_previous_py)
        _KERNEL.append(jitcache.seal_after(
            numba.njit(cache=True, nogil=True, error_model="numpy")(_pdas_batch_py)))
    return _KERNEL[0]


def pdas_batch(C, mask, block, pos, F, g, length, reff, d1, d2, p, active, E, nu,
               c_scale, floor_frac, tol, max_iter, rsub=None, csub=None, gap_tol=1e-13,
               pair=None, face=None, sqrt_step=False, active_gaps=False):
    """Run the PDAS of every system b (position ``pos[b]``, load ``F[b]``, gaps
    ``g[b]``) from the loads ``p`` and active set ``active`` (B, m), in place;
    ``rsub`` / ``csub`` (B, m): half-range of the gap over each cell and the local
    compliance of its partial contact (:func:`gear_twin.core.contact.ltca.partial_contact`;
    None: zero range, no partial contact).
    Returns (Z (B,), h (B, m), converged (B,), iterations (B,))."""
    B, m = g.shape
    Z, h, conv, iters = np.zeros(B), np.zeros((B, m)), np.zeros(B, np.bool_), np.zeros(B, np.int64)
    rsub = np.zeros((B, m)) if rsub is None else np.ascontiguousarray(rsub, dtype=float)
    csub = np.ones((B, m)) if csub is None else np.ascontiguousarray(csub, dtype=float)
    warm = pair is not None and face is not None
    pair, face = (np.zeros(mask.shape, dtype=t) if a is None else np.ascontiguousarray(a, t)
                  for a, t in ((pair, np.int64), (face, float)))
    C, mask, F, g, length, reff, d1, d2 = (np.ascontiguousarray(a) for a in (
        C, mask, F, g, length, reff, d1, d2))
    pos, kernel = np.ascontiguousarray(pos, dtype=np.int64), _compiled()

    def run(b0: int, b1: int) -> None:
        kernel(C, mask, block, pos[b0:b1], F[b0:b1], g[b0:b1], length, reff, d1, d2,
               rsub[b0:b1], csub[b0:b1], p[b0:b1], active[b0:b1], float(E), float(nu),
               float(c_scale), float(floor_frac), float(tol), int(max_iter),
               float(gap_tol), warm, bool(sqrt_step), bool(active_gaps), pair, face,
               Z[b0:b1], h[b0:b1], conv[b0:b1], iters[b0:b1])

    run_chains(run, pos, F)      # the chains on the kernel's threads (nogil)
    return Z, h, conv, iters
