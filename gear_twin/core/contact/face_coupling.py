"""Coupling of contact cells along the face width: the Pasternak strip kernel W_k (1/m).

The cell-averaged Green's function of a Pasternak (shear-coupled Winkler) strip on the
tooth's face width [−b_k/2, b_k/2] with free (Neumann) ends,

    −λ² w'' + w = f,   w'(±b_k/2) = 0,   g(z, ζ) = cosh(z_</λ) cosh((L − z_>)/λ) /
    (λ sinh(L/λ))   (z measured from one face end, L = b_k),                   (4)

averaged exactly over the axial widths of the two cells. ∫ g(z, ζ) dζ = 1, so a load spread
uniformly over the whole face gives exactly the unit-width slice deflection B·q; a
concentrated load spreads over ~2λ; a load at a free face end deflects the tooth up to twice
as much as in the middle. W is the Gram matrix of a positive-definite kernel with box test
functions (PD), which makes C = B ∘ W PSD (:mod:`gear_twin.core.contact.compliance`).
"""
from __future__ import annotations

import math

import numpy as np


# --------------------------------------------------------------------------- face kernel
def _box_exp_neg(a1, b1, a2, b2, lam, same):
    """∫_{a1}^{b1} ∫_{a2}^{b2} exp(-|z - ζ|/λ) dζ dz for identical or disjoint boxes."""
    w = b1 - a1
    diag = 2 * lam * w - 2 * lam ** 2 * (1 - np.exp(-w / lam))
    # disjoint: order so that box 1 is left of box 2
    lo_a, lo_b = np.where(a1 <= a2, a1, a2), np.where(a1 <= a2, b1, b2)
    hi_a, hi_b = np.where(a1 <= a2, a2, a1), np.where(a1 <= a2, b2, b1)
    off = lam ** 2 * (np.exp(-(hi_a - lo_b) / lam) - np.exp(-(hi_a - lo_a) / lam)
                      - np.exp(-(hi_b - lo_b) / lam) + np.exp(-(hi_b - lo_a) / lam))
    return np.where(same, diag, off)


def _box_exp_pos(a1, b1, a2, b2, lam, same, L):
    """∫∫ exp((|z - ζ| - 2L)/λ) over identical or disjoint boxes."""
    w = b1 - a1
    e2L = math.exp(-2 * L / lam)
    diag = (2 * lam ** 2 * (np.exp(w / lam) - 1) - 2 * lam * w) * e2L
    lo_a, lo_b = np.where(a1 <= a2, a1, a2), np.where(a1 <= a2, b1, b2)
    hi_a, hi_b = np.where(a1 <= a2, a2, a1), np.where(a1 <= a2, b2, b1)
    # ∫_{lo}∫_{hi} exp((ζ - z)/λ) = λ² (e^{hi_b/λ} - e^{hi_a/λ})(e^{-lo_a/λ} - e^{-lo_b/λ})
    off = lam ** 2 * (np.exp((hi_b - 2 * L) / lam) - np.exp((hi_a - 2 * L) / lam)) * \
        (np.exp(-lo_a / lam) - np.exp(-lo_b / lam))
    return np.where(same, diag, off)


def face_kernel(z_i, z_j, width, face_width: float, lam: float,
                width_j=None) -> np.ndarray:
    """Cell-averaged Pasternak Green's function W(i, j) (1/m) of Eq. (4).

    ``z_i``, ``z_j``: cell centres (m from mid-face, broadcastable), ``width``: axial
    width of cell i (scalar or broadcastable array; ``width_j``, default the same, of cell
    j), ``face_width``: the tooth's face width b_k (free ends at ±b_k/2), ``lam``: the
    coupling length λ. Cells must be identical or disjoint (clipped cells of the contact
    grid are).

    W(i, j) = 1/(w²) ∫_cell_i ∫_cell_j g(z, ζ) dζ dz with (z, ζ in [0, L] from one end)
    g = [e^{-|z-ζ|/λ} + e^{-(z+ζ)/λ} + e^{(z+ζ-2L)/λ} + e^{(|z-ζ|-2L)/λ}] /
    (2 λ (1 - e^{-2L/λ})), i.e. the closed form of Eq. (4) written with exponentials.
    """
    L = face_width
    zi = np.asarray(z_i, dtype=float) + L / 2
    zj = np.asarray(z_j, dtype=float) + L / 2
    wj = width if width_j is None else width_j
    a1, b1 = zi - np.asarray(width) / 2, zi + np.asarray(width) / 2
    a2, b2 = zj - np.asarray(wj) / 2, zj + np.asarray(wj) / 2
    a1, b1 = np.clip(a1, 0, L), np.clip(b1, 0, L)
    a2, b2 = np.clip(a2, 0, L), np.clip(b2, 0, L)
    same = np.isclose(zi, zj, rtol=0, atol=1e-9 * max(L, 1e-9))
    t1 = _box_exp_neg(a1, b1, a2, b2, lam, same)
    # separable image terms
    t2 = lam ** 2 * (np.exp(-a1 / lam) - np.exp(-b1 / lam)) * \
        (np.exp(-a2 / lam) - np.exp(-b2 / lam))
    t3 = lam ** 2 * (np.exp((b1 - L) / lam) - np.exp((a1 - L) / lam)) * \
        (np.exp((b2 - L) / lam) - np.exp((a2 - L) / lam))
    t4 = _box_exp_pos(a1, b1, a2, b2, lam, same, L)
    norm = 2 * lam * (1 - math.exp(-2 * L / lam))
    wi, wj = b1 - a1, b2 - a2
    return (t1 + t2 + t3 + t4) / (norm * wi * wj)
