"""Finite elements of a shaft: Timoshenko beam, bar, torsion; bearings, disk, coupling.

Node DOFs (the order of the 12-DOF model per gear): ``[x, y, z, θx, θy, θz]`` with the
shaft along +z. Bending in the x–z plane uses (x, θy) with θy = dx/dz, in the y–z plane
(y, θx) with θx = −dy/dz (right-handed rotations), so both planes share one 4×4 beam.

Timoshenko beam (Friswell et al., *Dynamics of Rotating Machines*, 2010, §5.4.3; the
element of ROSS's ``ShaftElement``), with the shear parameter φ = 12 E I / (κ G A L²)
and plane DOFs [w1, θ1, w2, θ2] (θ = dw/dz)::

    K = E I / ((1+φ) L³) [[12, 6L, −12, 6L], [6L, (4+φ)L², −6L, (2−φ)L²], …]
    M = ρ A L / (840 (1+φ)²) [translational] + ρ I / (30 L (1+φ)²) [rotary]

κ is Cowper's shear coefficient of a (hollow) circular section. Axial: bar, E A / L and
ρ A L / 6 [[2, 1], [1, 2]]; torsion: G J / L and ρ J L / 6 [[2, 1], [1, 2]], J = 2 I.
Gyroscopic terms are left out (non-rotating modes; the pair runs below 0.2 of the first
bending critical speed, docs/system-model.md).

>>> import numpy as np
>>> K, M = beam_element(0.1, 0.04, 0.0, 2.1e11, 0.3, 7850.0)
>>> K.shape, bool(np.allclose(K, K.T)), bool(np.isclose(M[2, 2] + M[2, 8], 7850 * np.pi * 0.02**2 * 0.1 / 2))
((12, 12), True, True)
"""
from __future__ import annotations

import math

import numpy as np

#: plane bending DOFs (w, θ) inside a 6-DOF node, and the sign of θ against dw/dz
_PLANES = (((0, 4), 1.0), ((1, 3), -1.0))


def section(d_out: float, d_in: float) -> tuple[float, float]:
    """Area A (m²) and second moment I (m⁴) of a circular ring."""
    return (math.pi / 4 * (d_out ** 2 - d_in ** 2), math.pi / 64 * (d_out ** 4 - d_in ** 4))


def shear_coefficient(d_out: float, d_in: float, nu: float) -> float:
    """Cowper's κ (1966) of a hollow circular section (solid: 6(1+ν)/(7+6ν))."""
    m2 = (d_in / d_out) ** 2
    return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


def timoshenko_plane(L: float, E: float, G: float, A: float, I: float, rho: float,
                     kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """4×4 stiffness and mass of a Timoshenko beam in one plane, DOFs [w1, θ1, w2, θ2]."""
    phi = 12 * E * I / (kappa * G * A * L ** 2)
    k = E * I / ((1 + phi) * L ** 3) * np.array([
        [12, 6 * L, -12, 6 * L],
        [6 * L, (4 + phi) * L ** 2, -6 * L, (2 - phi) * L ** 2],
        [-12, -6 * L, 12, -6 * L],
        [6 * L, (2 - phi) * L ** 2, -6 * L, (4 + phi) * L ** 2]])
    m1 = 312 + 588 * phi + 280 * phi ** 2
    m2 = (44 + 77 * phi + 35 * phi ** 2) * L
    m3 = 108 + 252 * phi + 140 * phi ** 2
    m4 = -(26 + 63 * phi + 35 * phi ** 2) * L
    m5 = (8 + 14 * phi + 7 * phi ** 2) * L ** 2
    m6 = -(6 + 14 * phi + 7 * phi ** 2) * L ** 2
    mt = rho * A * L / (840 * (1 + phi) ** 2) * np.array([
        [m1, m2, m3, m4], [m2, m5, -m4, m6], [m3, -m4, m1, -m2], [m4, m6, -m2, m5]])
    r1, r2 = 36.0, (3 - 15 * phi) * L
    r3, r4 = (4 + 5 * phi + 10 * phi ** 2) * L ** 2, (-1 - 5 * phi + 5 * phi ** 2) * L ** 2
    mr = rho * I / (30 * L * (1 + phi) ** 2) * np.array([
        [r1, r2, -r1, r2], [r2, r3, -r2, r4], [-r1, -r2, r1, -r2], [r2, r4, -r2, r3]])
    return k, mt + mr


def beam_element(L: float, d_out: float, d_in: float, E: float, nu: float,
                 rho: float) -> tuple[np.ndarray, np.ndarray]:
    """12×12 stiffness and mass of one shaft element (two 6-DOF nodes)."""
    A, I = section(d_out, d_in)
    G = E / (2 * (1 + nu))
    kp, mp = timoshenko_plane(L, E, G, A, I, rho, shear_coefficient(d_out, d_in, nu))
    K, M = np.zeros((12, 12)), np.zeros((12, 12))
    for (w, t), s in _PLANES:
        idx = [w, t, 6 + w, 6 + t]
        sg = np.array([1.0, s, 1.0, s])
        K[np.ix_(idx, idx)] += kp * np.outer(sg, sg)
        M[np.ix_(idx, idx)] += mp * np.outer(sg, sg)
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    lumped = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    J = 2 * I
    for dof, stiff, mass in ((2, E * A / L, rho * A * L), (5, G * J / L, rho * J * L)):
        idx = [dof, 6 + dof]
        K[np.ix_(idx, idx)] += stiff * bar
        M[np.ix_(idx, idx)] += mass * lumped
    return K, M


def node_positions(shaft, element_length: float) -> np.ndarray:
    """FE node positions (m): every segment end, gear, bearing and coupling position, and
    enough nodes between them that no element is longer than ``element_length``."""
    cuts = {0.0}
    z = 0.0
    for s in shaft.segments:
        z += s.length
        cuts.add(z)
    cuts.update([shaft.gear_at] + [b.at for b in shaft.bearings])
    if shaft.coupling_at is not None:
        cuts.add(shaft.coupling_at)
    cuts = sorted(cuts)
    keep = [cuts[0]]
    for c in cuts[1:]:                       # merge positions closer than 1 µm
        if c - keep[-1] > 1e-6:
            keep.append(c)
    nodes = [keep[0]]
    for a, b in zip(keep[:-1], keep[1:]):
        n = max(1, math.ceil((b - a) / element_length - 1e-9))
        nodes += list(a + (b - a) * np.arange(1, n + 1) / n)
    return np.array(nodes)


def nearest(nodes: np.ndarray, z: float) -> int:
    """Index of the node at position ``z`` (m)."""
    return int(np.argmin(np.abs(nodes - z)))


def assemble_shaft(shaft, element_length: float, disk, coupling):
    """Unreduced K, C (bearings only), M of one shaft with its disk and coupling.

    ``disk`` = (m, I_d, I_p) of the gear blank at ``shaft.gear_at``; ``coupling`` = (k_t,
    J[, ζ_c]) of the drive-line coupling and the machine rotor behind it, or None; its
    dashpot (ζ_c default 0) is the lumped drive line's, c = 2 ζ_c sqrt(k_t J I_p/(J + I_p)). DOFs: 6 per
    node, then one for the rotor. Returns (K, C, M, nodes, gear_node)."""
    nodes = node_positions(shaft, element_length)
    extra = 1 if coupling is not None and shaft.coupling_at is not None else 0
    n = 6 * nodes.size + extra
    K, C, M = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    bounds = np.cumsum([0.0] + [s.length for s in shaft.segments])
    for e in range(nodes.size - 1):
        mid = 0.5 * (nodes[e] + nodes[e + 1])
        s = shaft.segments[min(int(np.searchsorted(bounds, mid)) - 1, len(shaft.segments) - 1)]
        ke, me = beam_element(nodes[e + 1] - nodes[e], s.outer_diameter, s.inner_diameter,
                              s.youngs_modulus, s.poisson_ratio, s.density)
        sl = slice(6 * e, 6 * e + 12)
        K[sl, sl] += ke
        M[sl, sl] += me
    for b in shaft.bearings:
        i = 6 * nearest(nodes, b.at)
        for d, k, c in ((0, b.radial, b.radial_damping), (1, b.radial, b.radial_damping),
                        (2, b.axial, b.axial_damping), (3, b.tilt, 0.0), (4, b.tilt, 0.0)):
            K[i + d, i + d] += k
            C[i + d, i + d] += c
    g = nearest(nodes, shaft.gear_at)
    m, Id, Ip = disk
    M[np.arange(6 * g, 6 * g + 6), np.arange(6 * g, 6 * g + 6)] += [m, m, m, Id, Id, Ip]
    if extra:
        kt, J, *zeta = coupling
        zc = zeta[0] if zeta else 0.0
        idx = [6 * nearest(nodes, shaft.coupling_at) + 5, n - 1]
        K[np.ix_(idx, idx)] += kt * np.array([[1.0, -1.0], [-1.0, 1.0]])
        C[np.ix_(idx, idx)] += 2 * zc * math.sqrt(kt * J * Ip / (J + Ip)) * \
            np.array([[1.0, -1.0], [-1.0, 1.0]])
        M[n - 1, n - 1] += J
    return K, C, M, nodes, g
