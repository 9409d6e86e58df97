"""Partial contact of a cell: the initial gap's variation over the cell's width.

A cell of the contact grid (:mod:`gear_twin.core.contact.contact_grid`) is one load
unknown p (N) at its centre gap g. Where the gap varies across the cell (the crown, the
tip relief, a lead slope: at the edge of the loaded patch) only part of it may touch.
With the gap linear over the cell's axial width w, g(ξ) = g + γ ξ, |ξ| <= w/2, half-range
r = |γ| w / 2 (:func:`subcell_range`, γ from the neighbouring cells of the same contact
line), and a local layer of compliance c per unit length (the Hertz secant at the mean
line load, :func:`local_compliance`), the line load is q(ξ) = (Δ − γ ξ)₊ / c for a
penetration Δ at the centre, and the cell's load

    p = ℓ Δ / c                      (Δ >= r: all of the cell touches)
    p = ℓ (Δ + r)² / (4 r c)         (|Δ| < r: part of it),   0 for Δ <= −r,

ℓ the cell's length along the contact line. Inverted, the cell's approach gains

    δ_s(p) = −(√r − √u)²  for u = c p / ℓ < r,  else 0                 (m, <= 0)

(:func:`partial_contact`): a cell starts to touch at its smallest gap g − r, and its load
grows continuously (C¹) instead of jumping when the patch edge crosses its centre. δ_s
is increasing in p (slope (c/ℓ)(√(r/u) − 1) >= 0), so the contact problem stays monotone.
As the cells shrink r → 0 and δ_s → 0: the converged solution is unchanged, the grid
reaches it sooner and without oscillating (docs/ltca-tvms.md §5).

Example
-------
>>> import numpy as np
>>> d, s = partial_contact(np.array([0.0, 1.0, 4.0]), 1e-6, 1e-6, 1.0)
>>> [round(float(v) * 1e6, 3) for v in d]       # µm: −r at no load, 0 once all touches
[-1.0, 0.0, 0.0]
"""
from __future__ import annotations

import math

import numpy as np

from gear_twin.core.contact.hertz import approach_and_slope

__all__ = ["LINEAR_BELOW", "local_compliance", "partial_contact", "subcell_range"]

#: δ_s is the chord from (0, −r) below u = LINEAR_BELOW r (its √ slope is infinite at 0);
#: the largest change of the law this makes is r √LINEAR_BELOW / 4 (0.25 nm at r = 1 µm)
LINEAR_BELOW = 1e-4


def subcell_range(comp, gaps: np.ndarray) -> np.ndarray:
    """Half-range r (m) of the initial gap over each cell's axial width: |dg/dz| w / 2,
    the slope dg/dz along the contact line from the neighbouring cells of the same
    tooth pair (central difference, one-sided at the ends of a line). gaps (..., n, m)."""
    g = np.asarray(gaps, dtype=float)
    mask, pair, face = comp.mask, comp.pair, comp.face
    width = comp.length * math.cos(comp.geometry.base_helix_angle)
    nb = np.zeros(mask.shape, dtype=bool)
    prev = np.concatenate([nb[:, :1], mask[:, 1:] & mask[:, :-1] & (pair[:, 1:] == pair[:, :-1])], axis=1)
    nxt = np.concatenate([prev[:, 1:], nb[:, :1]], axis=1)
    gp = np.concatenate([g[..., :1], g[..., :-1]], axis=-1)
    gn = np.concatenate([g[..., 1:], g[..., -1:]], axis=-1)
    zp = np.concatenate([face[:, :1], face[:, :-1]], axis=-1)
    zn = np.concatenate([face[:, 1:], face[:, -1:]], axis=-1)
    hi_g = np.where(nxt, gn, g)
    lo_g = np.where(prev, gp, g)
    hi_z = np.where(nxt, zn, face)
    lo_z = np.where(prev, zp, face)
    dz = hi_z - lo_z
    slope = np.where(dz > 0, (hi_g - lo_g) / np.where(dz > 0, dz, 1.0), 0.0)
    return np.where(mask, 0.5 * np.abs(slope) * width, 0.0)


def local_compliance(comp, F: np.ndarray) -> np.ndarray:
    """c (m per N/m): the Hertz secant compliance per unit length of every cell at the
    mean line load F_n / (contact length of the position); F (L,) -> (L, n, m)."""
    E, nu = comp.youngs_modulus, comp.poisson_ratio
    total = np.where(comp.mask, comp.length, 0.0).sum(axis=1)          # (n,)
    q = (np.asarray(F, dtype=float)[:, None] / total)[:, :, None] * np.ones(comp.mask.shape)
    d, _ = approach_and_slope(q, comp.radius_eff, E, nu, E, nu, comp.depth[0], comp.depth[1])
    return d / q


def partial_contact(p, r, c, length):
    """(δ_s, dδ_s/dp): the cell's extra approach (<= 0, m) when only part of it is in
    contact: −(√r − √u)² for u = c p / ℓ < r, else 0; linear between u = 0 and
    ``LINEAR_BELOW`` r (a finite slope at no load, so the Newton needs no load floor for
    it: the solver linearises it at the load itself, and the gaps it checks are exact)."""
    u = c * np.maximum(p, 0.0) / length
    sr = np.sqrt(r)
    su = np.sqrt(np.maximum(u, LINEAR_BELOW * r))
    d = np.where(u < r, -(sr - su) ** 2, 0.0)
    s = np.where(u < r, (c / length) * (sr / np.maximum(su, 1e-300) - 1.0), 0.0)
    lin = u < LINEAR_BELOW * r
    k = (2.0 / math.sqrt(LINEAR_BELOW) - 1.0) * c / length      # the chord's slope
    return np.where(lin, -r + k * np.maximum(p, 0.0), d), np.where(lin, k, s)
