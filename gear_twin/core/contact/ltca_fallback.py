"""The LTCA's serial fall-back solver: one mesh position, one load, robust and slow.

:func:`gear_twin.core.contact.ltca.solve_many` solves every system with the batched
semismooth Newton (numpy or the compiled kernel); a system that does not settle there
within ``max_iter`` (or whose Newton matrix is not positive definite in the kernel) is
solved here: a secant-Hertz fixed point around a primal active-set QP
(min ½ pᵀ M p + gᵀ p, p >= 0, Σ p = F_n, M = C + diag(δ_H / p)), the partial contact
entering as a load-dependent gap. Linear convergence; the same contact problem, so the
same solution (test/test_ltca.py forces it).
"""
from __future__ import annotations

import numpy as np

from gear_twin.core.contact.hertz import approach_and_slope
from gear_twin.core.contact.partial_contact import partial_contact

__all__ = ["FALLBACK_FLOOR", "fallback"]

#: the Hertz floor of the fixed point (fraction of F_n / active cells)
FALLBACK_FLOOR = 1e-9


def fallback(comp, g: np.ndarray, F: float, k: int, tol: float,
              rsub: np.ndarray | None = None, csub: np.ndarray | None = None):
    """Serial robust solve of (1) at position k: secant-Hertz fixed point around a
    primal active-set QP (min ½ pᵀ M p + gᵀ p, p >= 0, Σ p = F); the partial contact
    (``rsub``, ``csub`` of the position's cells) enters as a load-dependent gap."""
    mask = comp.mask[k]
    idx = np.nonzero(mask)[0]
    C = comp.C[k][np.ix_(idx, idx)]
    gk = g0 = g[idx]
    nc = idx.size
    p = np.full(nc, F / nc)
    E, nu = comp.youngs_modulus, comp.poisson_ratio
    ell, R = comp.length[k, idx], comp.radius_eff[k, idx]
    d1, d2 = comp.depth[0, k, idx], comp.depth[1, k, idx]
    Z = 0.0
    for _ in range(200):
        q = np.maximum(p, FALLBACK_FLOOR * F / nc) / ell
        dH, _ = approach_and_slope(q, R, E, nu, E, nu, d1, d2)
        if rsub is not None:        # δ_s = −r + (δ_s + r): a gap g − r and a secant part
            dH = dH + partial_contact(q * ell, rsub[idx], csub[idx], ell)[0] + rsub[idx]
            gk = g0 - rsub[idx]
        Hs = dH / (q * ell)                                 # secant m/N
        M = C + np.diag(Hs)
        active = np.ones(nc, dtype=bool)
        for _inner in range(4 * nc + 10):
            a = np.nonzero(active)[0]
            Ma = M[np.ix_(a, a)]
            x1 = np.linalg.solve(Ma, np.ones(a.size))
            x2 = np.linalg.solve(Ma, gk[a])
            Z = (F + x2.sum()) / x1.sum()
            pa = Z * x1 - x2
            if (pa < 0).any():
                # drop the most negative load
                active[a[np.argmin(pa)]] = False
                continue
            pn = np.zeros(nc)
            pn[a] = pa
            h = gk + M @ pn - Z
            viol = np.where(~active, h, np.inf)
            j = int(np.argmin(viol))
            if viol[j] < -1e-15:
                active[j] = True
                continue
            break
        done = np.abs(pn - p).max() <= min(tol, 1e-12) * F   # linear (secant) rate
        p = pn
        if done:
            break
    out = np.zeros(mask.size)
    out[idx] = p
    return out, Z
