"""Unit-axial-width compliance of one tooth between two load points: beam slices + foundation.

B_k(r_i, r_j) (m²/N) is the compliance of the tooth of gear k between unit NORMAL forces at
the radii of two contact cells: the potential-energy (slice) method written in its
Maxwell–Betti (unit-load) form, symmetric by construction — the classical Yang–Lin / Tian
model (bending, shear, axial compression) generalised to two load points, plus the
fillet-foundation flexibility of Sainsot, Velex and Duverger (J. Mech. Des. 126 (2004) 748):

    B(i, j) = ∫ w [M_i M_j / (E' I) + κ V_i V_j / (G A) + N_i N_j / (E' A)] dh
              + F_found(i, j)                                                     (2)

over the sections h from the root circle to min(h_i, h_j); unit-load moment
M_i(h) = c_i (H_i − h), shear V_i = c_i, axial force N_i = s_i; H_i where the load line
crosses the centre-line; A = 2y, I = (2y)³/12 per unit width, y(h) the real half thickness
(:mod:`gear_twin.core.contact.tooth_profile`); E' = E/(1 − ν²), G = E/(2(1 + ν)), κ = 1.2.
With α = α_r − ψ(r): ``transverse`` sections c = cos β_b cos α, s = cos β_b sin α, w = 1;
``normal`` (plate) sections normal to the local helix (tan β_h = tan β · h / r, half
thickness y cos β_h), c = cos β_b cos α / cos β_r, s = cos β_b sin α, w = cos β_h. The
foundation as a symmetric quadratic form,

    F(i, j) = (w_f/E) [ L* (c_i ξ_i)(c_j ξ_j) + M*/2 (c_i ξ_i c_j + c_i c_j ξ_j)
                        + P* c_i c_j + P* Q* s_i s_j ],    ξ = u_f / S_f,             (3)

u_f = H − r_f, S_f = 2 r_f sin θ_f (× cos β_f for plate sections, w_f = cos β_f), L*, M*,
P*, Q* Sainsot's polynomials in θ_f and h_f = r_f / r_int; PSD when L* P* >= (M*/2)² and
P* Q* >= 0. The derivation and the ISO 6336 comparison are in docs/ltca-tvms.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_twin.core.contact.tooth_profile import ToothProfile

#: Sainsot et al. (2004) Table 1: rows L*, M*, P*, Q*; columns A..F of
#: X* = A/θf² + B hf² + C hf/θf + D/θf + E hf + F
SAINSOT_COEFFICIENTS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])

SHEAR_COEFFICIENT = 1.2          # κ of a rectangular section (Timoshenko)


# --------------------------------------------------------------------------- slices
@dataclass(frozen=True, eq=False)
class BeamIntegrals:
    """Cumulative section integrals of a tooth (unit face width) for Eq. (2).

    With ``section='normal'`` the sections are those of the helical tooth plate normal to
    the local helix (half thickness y cos β_h, β_h the helix angle at the section radius)
    and every integrand carries the factor cos β_h that converts "per unit length of the
    root helix" to "per unit axial width" (see the module docstring)."""

    h0: float
    h: np.ndarray
    J0: np.ndarray   # ∫ w/(E'I) dh
    J1: np.ndarray   # ∫ w (h - h0)/(E'I) dh
    J2: np.ndarray   # ∫ w (h - h0)²/(E'I) dh
    K0: np.ndarray   # ∫ w/A dh

    @classmethod
    def of(cls, prof: ToothProfile, E_plane: float, tan_beta_ref: float = 0.0,
           r_ref: float = 1.0) -> BeamIntegrals:
        h = prof.h
        u = h - h[0]
        cbh = np.cos(np.arctan(tan_beta_ref * h / r_ref))   # 1 for transverse sections
        A = 2.0 * prof.y * cbh
        EI = E_plane * A ** 3 / 12.0

        def cum(f):
            out = np.zeros_like(h)
            out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(h))
            return out
        return cls(h[0], h, cum(cbh / EI), cum(cbh * u / EI), cum(cbh * u * u / EI),
                   cum(cbh / A))

    def at(self, m):
        m = np.clip(m, self.h[0], self.h[-1])
        return (np.interp(m, self.h, self.J0), np.interp(m, self.h, self.J1),
                np.interp(m, self.h, self.J2), np.interp(m, self.h, self.K0))


def sainsot_coefficients(theta_f: float, h_f: float) -> np.ndarray:
    """(L*, M*, P*, Q*) of Sainsot et al. (2004) for the root half angle θ_f (rad) and
    h_f = r_f / r_int."""
    A, B, C, D, E, F = SAINSOT_COEFFICIENTS.T
    return (A / theta_f ** 2 + B * h_f ** 2 + C * h_f / theta_f + D / theta_f + E * h_f
            + F)


@dataclass(frozen=True, eq=False)
class LoadPoint:
    """Unit-load data of contact points on one gear's tooth (arrays over points), per
    unit NORMAL force on the flank."""

    h: np.ndarray       # height of the contact point along the centre-line (m)
    H: np.ndarray       # load line / centre-line intersection (m from gear centre)
    c: np.ndarray       # bending (perpendicular to the centre-line) load component
    s: np.ndarray       # axial (along the centre-line) load component
    y: np.ndarray       # half thickness of the section at the contact point (m)


def load_points(prof: ToothProfile, radius: np.ndarray, cos_bb: float = 1.0,
                 tan_beta_ref: float = 0.0, r_ref: float = 1.0,
                 section: str = "normal") -> LoadPoint:
    """Components of a unit normal force at the contact radius.

    transverse: the transverse component cos β_b acts in the transverse slice at angle α
    to the centre-line perpendicular: (c, s) = cos β_b (cos α, sin α).
    normal: the force resolved on the helical tooth plate (mid-surface spanned by the
    radius and the local helix β_r): plate-normal component cos β_b cos α / cos β_r (the
    axial component of the flank normal adds to it), radial component cos β_b sin α, lever
    of the radial component y cos β_r.
    """
    r = np.asarray(radius, dtype=float)
    psi = prof.involute_half_angle(r)
    a_r = np.arccos(np.clip(prof.base_radius / r, -1.0, 1.0))
    alpha = a_r - psi
    h = r * np.cos(psi)
    y = r * np.sin(psi)
    if section == "normal":
        cbr = np.cos(np.arctan(tan_beta_ref * r / r_ref))
        c = cos_bb * np.cos(alpha) / cbr
        s = cos_bb * np.sin(alpha)
        y = y * cbr
    else:
        c = cos_bb * np.cos(alpha)
        s = cos_bb * np.sin(alpha)
    H = h - y * s / c
    return LoadPoint(h, H, c, s, y)


def unit_width_parts(beam: BeamIntegrals, found: np.ndarray, E: float, E_plane: float,
                      G: float, Sf: float, rf: float, found_width: float,
                      pi: LoadPoint, pj: LoadPoint) -> dict:
    """The four parts of B(i, j) of Eq. (2) + (3), broadcasting pi against pj (m²/N).

    ``Sf`` the root thickness of the section (transverse, or normal: × cos β_f),
    ``found_width`` the per-unit-axial-width factor of the foundation term (1, or cos β_f
    for the plate sections)."""
    m = np.minimum(pi.h, pj.h)
    J0, J1, J2, K0 = beam.at(m)
    Hi, Hj = pi.H - beam.h0, pj.H - beam.h0
    bend = pi.c * pj.c * (Hi * Hj * J0 - (Hi + Hj) * J1 + J2)
    shear = SHEAR_COEFFICIENT * pi.c * pj.c * K0 / G
    axial = pi.s * pj.s * K0 / E_plane
    L, M, P, Q = found
    xi, xj = (pi.H - rf) / Sf, (pj.H - rf) / Sf
    fnd = found_width * (L * (pi.c * xi) * (pj.c * xj)
                         + 0.5 * M * (pi.c * xi * pj.c + pi.c * pj.c * xj)
                         + P * pi.c * pj.c + P * Q * pi.s * pj.s) / E
    return {"bending": bend, "shear": shear, "axial": axial, "foundation": fnd}
