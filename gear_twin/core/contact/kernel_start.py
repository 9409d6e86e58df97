"""The start of an LTCA system from the one before it (the compiled kernel's warm start).

:func:`start_from_previous` moves the converged loads of mesh position k − 1 to the cells
of position k at the same load (``ltca.WARM_POSITIONS``,
:mod:`gear_twin.core.contact.pdas_kernel`): per tooth pair the line load p / ℓ
interpolated along the face, scaled to F_n. Plain Python on numpy arrays, compiled by the
kernel with numba (it imports no gear_twin module).
"""
from __future__ import annotations

import numpy as np

__all__ = ["start_from_previous"]


def start_from_previous(b, k, kp, mask, pair, face, length, p, active, F, pw):
    """Start system b (position k) from the converged loads of system b − 1 (position
    kp, same load): per tooth pair the line load p / ℓ interpolated linearly along the face
    to the cells of k (beyond the previous cells of that pair the nearest one's; 0 on a
    pair new at k), times the cells' lengths, scaled to F[b]; active where > 0. False (p
    and active untouched) if no load. The previous cells are bucketed by pair and, where
    each bucket's faces increase (the contact grid's), bisected: the same choice of
    neighbours as a scan of every cell (test), ~0.2 instead of ~1.0 ms per 144 systems."""
    m = mask.shape[1]
    order = np.empty(m, dtype=np.int64)   # real cells of kp by pair, stable (insertion:
    nj = 0                                # O(m), each pair's cells are contiguous)
    for j in range(m):
        if mask[kp, j]:
            c = nj - 1
            while c >= 0 and pair[kp, order[c]] > pair[kp, j]:
                order[c + 1] = order[c]
                c -= 1
            order[c + 1] = j
            nj += 1
    ordered = True                        # face strictly increasing along each bucket
    for c in range(1, nj):
        if pair[kp, order[c]] == pair[kp, order[c - 1]]:
            ordered = ordered and face[kp, order[c]] > face[kp, order[c - 1]]
    tot = 0.0
    for i in range(m):
        pw[i] = 0.0
        if not mask[k, i]:
            continue
        zi = face[k, i]
        jlo = -1
        jhi = -1
        zlo = -np.inf
        zhi = np.inf
        lo, hi = 0, nj                    # the bucket of i's pair: binary search
        while lo < hi:
            mid = (lo + hi) // 2
            if pair[kp, order[mid]] < pair[k, i]:
                lo = mid + 1
            else:
                hi = mid
        e = nj
        a = lo
        while a < e:
            mid = (a + e) // 2
            if pair[kp, order[mid]] <= pair[k, i]:
                a = mid + 1
            else:
                e = mid
        if ordered:                       # the last cell at z <= zi, the first at z >= zi
            a, c = lo, e
            while a < c:
                mid = (a + c) // 2
                if face[kp, order[mid]] <= zi:
                    a = mid + 1
                else:
                    c = mid
            if a > lo:
                jlo = order[a - 1]
                zlo = face[kp, jlo]
            c = a - 1 if a > lo and zlo == zi else a
            if c < e:
                jhi = order[c]
                zhi = face[kp, jhi]
        else:
            for c in range(lo, e):        # its cells in index order, as a scan of all
                j = order[c]
                zj = face[kp, j]
                if zlo < zj <= zi:
                    zlo = zj
                    jlo = j
                if zi <= zj < zhi:
                    zhi = zj
                    jhi = j
        if jlo < 0 and jhi < 0:
            continue
        if jlo < 0 or jhi < 0:            # beyond the previous cells: the nearest one's
            jlo = jhi = max(jlo, jhi)
        qlo = max(p[b - 1, jlo], 0.0) / length[kp, jlo]
        q = qlo
        if jhi != jlo:
            qhi = max(p[b - 1, jhi], 0.0) / length[kp, jhi]
            q = qlo + (zi - zlo) / (zhi - zlo) * (qhi - qlo)
        pw[i] = q * length[k, i]
        tot += pw[i]
    if not tot > 0.0:
        return False
    for i in range(m):
        p[b, i] = pw[i] * (F[b] / tot)
        active[b, i] = mask[k, i] and pw[i] > 0.0
    return True
