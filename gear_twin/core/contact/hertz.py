"""Hertzian line contact of two elastic cylinders: half-width, pressure, approach.

Every cell of a contact line is treated as a short piece of a *line* contact between two
cylinders whose radii are the radii of curvature of the flanks in the normal section
(plane strain). All functions are vectorised over numpy arrays; SI units throughout
(N, m, Pa).

Equations (K. L. Johnson, *Contact Mechanics*, Cambridge 1985, §4.2(b) and §5.6)
-----------------------------------------------------------------------------
With the load per unit length ``q`` (N/m), the effective radius ``1/R = 1/R1 + 1/R2`` and
the contact modulus ``1/E* = (1 - ν1²)/E1 + (1 - ν2²)/E2`` (Johnson §4.2, with
E* as defined there):

* half-width          a  = sqrt(4 q R / (π E*))                      (Johnson §4.2(b))
* maximum pressure    p0 = 2 q / (π a) = sqrt(q E* / (π R))           (Johnson §4.2(b))
* pressure            p(x) = p0 sqrt(1 - x²/a²)

Approach. In two dimensions the approach of two bodies is only defined relative to datum
points inside them (Johnson §5.6). We take the approach of the two points on the load
axis at depths ``d1`` and ``d2`` below the contact (for a gear tooth: the tooth
centre-line, i.e. half the tooth thickness — Weber's classical choice, so that the
Hertzian term joins the tooth bending/shear model at the centre-line). Integrating the
plane-strain strain ε_z = [(1 - ν²) σ_z - ν (1 + ν) σ_x] / E along the axis with the
axis stresses of the Hertz pressure (Johnson §4.2(b)),

    σ_z(0, z) = -p0 a / sqrt(a² + z²),
    σ_x(0, z) = -p0 [(a² + 2 z²) / (a sqrt(a² + z²)) - 2 z / a],

gives exactly (t = d / a)

    δ_k = (2 q / (π E_k)) [ (1 - ν_k²) asinh(t_k) - ν_k (1 + ν_k) t_k (sqrt(1 + t_k²) - t_k) ]

and δ = δ_1 + δ_2. For t >> 1 this is Weber's formula
δ_k ≈ 2 q (1 - ν_k²)/(π E_k) [ln(2 d_k / a) - ν_k / (2 (1 - ν_k))]  (the form of Johnson §5.6).
δ(q) is nonlinear in the load through ln(1/a) ∝ -½ ln q.

Curvature of involute flanks
----------------------------
At roll length s from T1 (see :mod:`gear_twin.core.geometry`) the transverse radii of
curvature are the roll lengths themselves, ρ_t1 = s and ρ_t2 = T1T2 - s; in the normal
section of a helical flank ρ_n = ρ_t / cos(β_b) (Euler/Meusnier on the involute helicoid;
ISO 6336-2 uses the same ρ_n for the contact stress).

Example
-------
>>> from gear_twin.units import MPA, to_um
>>> E, nu = 210e9, 0.3
>>> Es = contact_modulus(E, nu, E, nu)
>>> a = half_width(1e5, 5e-3, Es)          # 100 N/mm on R = 5 mm
>>> round(float(to_um(a)), 2)              # µm
74.28
>>> round(float(max_pressure(1e5, 5e-3, Es)) / MPA, 1)   # MPa
857.1
"""
from __future__ import annotations

import math

import numpy as np

__all__ = [
    "approach",
    "approach_and_slope",
    "contact_modulus",
    "effective_radius",
    "half_width",
    "max_pressure",
    "normal_curvature_radii",
]


def contact_modulus(E1: float, nu1: float, E2: float, nu2: float) -> float:
    """E* with 1/E* = (1 - ν1²)/E1 + (1 - ν2²)/E2 (Pa), Johnson §4.2."""
    return 1.0 / ((1.0 - nu1 ** 2) / E1 + (1.0 - nu2 ** 2) / E2)


def effective_radius(R1, R2):
    """R = R1 R2 / (R1 + R2) (m) for two convex cylinders."""
    R1 = np.asarray(R1, dtype=float)
    R2 = np.asarray(R2, dtype=float)
    return R1 * R2 / (R1 + R2)


def half_width(q, R, E_star):
    """Hertz half-width a = sqrt(4 q R / (π E*)) (m); q load per unit length (N/m)."""
    q = np.maximum(np.asarray(q, dtype=float), 0.0)
    return np.sqrt(4.0 * q * np.asarray(R, dtype=float) / (math.pi * E_star))


def max_pressure(q, R, E_star):
    """Hertz maximum pressure p0 = sqrt(q E* / (π R)) (Pa); q in N/m."""
    q = np.maximum(np.asarray(q, dtype=float), 0.0)
    return np.sqrt(q * E_star / (math.pi * np.asarray(R, dtype=float)))


def _depth_term(t, nu):
    """(1 - ν²) asinh(t) - ν (1 + ν) t (sqrt(1 + t²) - t), evaluated stably for large t."""
    # t (sqrt(1+t^2) - t) = t / (sqrt(1+t^2) + t): no cancellation
    return (1.0 - nu ** 2) * np.arcsinh(t) - nu * (1.0 + nu) * t / (np.sqrt(1.0 + t * t) + t)


def _depth_term_slope(t, nu):
    """-t d/dt of :func:`_depth_term` times -1/2, i.e. the extra term of dδ/dq (see
    :func:`approach_and_slope`)."""
    r = np.sqrt(1.0 + t * t)
    g_prime = 1.0 / ((r + t) ** 2 * r)           # d/dt [t sqrt(1+t^2) - t^2], stable
    return 0.5 * (-(1.0 - nu ** 2) * t / r + nu * (1.0 + nu) * t * g_prime)


def approach(q, R, E1, nu1, E2, nu2, d1, d2):
    """Approach δ (m) of the datum points at depths d1, d2 under a line load q (N/m).

    δ = Σ_k (2 q / (π E_k)) [(1 - ν_k²) asinh(d_k/a) - ν_k (1 + ν_k)(d_k/a)(sqrt(1 +
    (d_k/a)²) - d_k/a)], a the Hertz half-width (module docstring). Zero for q <= 0.
    """
    return approach_and_slope(q, R, E1, nu1, E2, nu2, d1, d2)[0]


def approach_and_slope(q, R, E1, nu1, E2, nu2, d1, d2):
    """(δ, dδ/dq): the approach (m) and its tangent compliance per unit length (m²/N).

    δ(q) = q f(a(q)) with a ∝ sqrt(q), so dδ/dq = f + (a/2) f'(a). For q -> 0 the slope
    grows like ln(1/q) (a line contact has no finite initial stiffness); callers use a
    small positive floor on q.
    """
    q = np.maximum(np.asarray(q, dtype=float), 0.0)
    E_star = contact_modulus(E1, nu1, E2, nu2)
    a = half_width(q, R, E_star)
    tiny = np.finfo(float).tiny
    f = np.zeros(np.broadcast(q, a, d1, d2).shape)
    df = np.zeros_like(f)
    for E, nu, d in ((E1, nu1, d1), (E2, nu2, d2)):
        # t = d/a, capped (q -> 0 gives a -> 0; the cap keeps t*t finite)
        t = np.minimum(np.asarray(d, dtype=float) / np.maximum(a, tiny), 1e100)
        c = 2.0 / (math.pi * E)
        f = f + c * _depth_term(t, nu)
        df = df + c * _depth_term_slope(t, nu)
    delta = np.where(q > 0, q * f, 0.0)
    return delta, f + df


def normal_curvature_radii(geometry, roll):
    """Normal-section radii of curvature (ρ_n1, ρ_n2) (m) of pinion and gear flanks at the
    roll lengths ``roll`` (m from T1): ρ_n = ρ_t / cos(β_b) with ρ_t1 = s, ρ_t2 = T1T2 - s.
    """
    s = np.asarray(roll, dtype=float)
    cb = math.cos(geometry.base_helix_angle)
    return s / cb, (geometry.line_of_action_length - s) / cb
