"""Envelopes of the LTCA's compliance rows: where the contact kernel's Cholesky starts.

:func:`block_starts` gives, for every cell of every mesh position, the first cell of the
envelope of its row of C (the compliance couples the cells of one tooth pair and of the
adjacent pairs only), so that the envelope (skyline) Cholesky of
:mod:`gear_twin.core.contact.pdas_kernel` skips the zeros before it; tested in
``test/test_pdas_kernel.py`` (C is zero before every row's envelope, the kernel equals
the numpy solver on coupled pairs).
"""
from __future__ import annotations

import numpy as np

__all__ = ["block_starts"]


def block_starts(pair: np.ndarray, mask: np.ndarray, C: np.ndarray | None = None
                 ) -> np.ndarray:
    """(n, m) int64: for every cell i the first cell of the envelope of row i of C — the
    first real cell of the earliest tooth-pair run that C couples with i's run (runs:
    contiguous cells of one tooth pair; padded cells continue the run before them; run r
    is coupled with an earlier run s when C[k] has a non-zero entry between them), made
    non-decreasing along the cells (a suffix minimum, which only widens envelopes). Then
    C[k, i, j] = 0 for j < start(i), and the Cholesky factor of C_AA + diag T keeps that
    profile (no fill-in outside it: the envelope / skyline Cholesky). Uncoupled pairs give
    one block per pair; the default slice and the FE compliance couple adjacent pairs, so
    row i reaches back to the previous pair's first cell. All 0 (one dense block) at a
    position where the cells of a pair are not contiguous. ``C`` None: pairs uncoupled."""
    n, m = mask.shape
    out = np.zeros((n, m), dtype=np.int64)
    for k in range(n):
        runs, prev, seen, ok = [], None, set(), True     # (first cell, end) of each run
        for i in range(m):
            if mask[k, i] and pair[k, i] != prev:
                if pair[k, i] in seen:
                    ok = False
                seen.add(pair[k, i])
                prev = pair[k, i]
                if runs:
                    runs[-1][1] = i
                runs.append([i, m])
        if not ok or not runs:
            continue
        runs[0][0] = 0                                   # leading padding joins run 0
        first = []
        for r, (a, b) in enumerate(runs):
            start = a
            if C is not None:
                for s_ in range(r):
                    sa, sb = runs[s_]
                    if C[k, a:b, sa:sb].any():
                        start = sa
                        break
            first.append(start)
        for r in range(len(runs) - 2, -1, -1):           # non-decreasing envelope starts
            first[r] = min(first[r], first[r + 1])
        for (a, b), start in zip(runs, first):
            out[k, a:b] = start
    return out
