"""FE influence coefficients of one gear's flank and their mapping onto the contact cells.

Flank grid. The loaded (+ψ) flank of the middle tooth is sampled at ``n_roll`` × ``n_face``
points (s_k, z): roll s_k of the gear's own base tangent point equally spaced over the
path of contact (pinion s, gear T1T2 − s; ``ROLL_INSET`` short of its ends), z equally spaced over the common face width.
The flank point at (s_k, z) is X = (r cos φ, r sin φ, z), r = sqrt(r_b² + s_k²),
φ = ψ(r) + θ(z) (Eq. 1 of :mod:`.mesh`); its outward unit normal n = ±X_r × X_z.

Loads and responses. Load column j is a unit normal force −n_j (into the tooth) spread
uniformly over a segment of the contact line through grid point j, one grid spacing Δz
long (``SUB_POINTS`` point forces; the contact line runs along the face with
ds_k/dz = σ tan β_b). The response of row i is the displacement along −n_i averaged over
the same segment of row i's contact line, taken at the *datum* points
X − d(s_k) n at the depth d of the Hertz term (half the normal tooth thickness, the depth
``ToothCompliance.depth`` the LTCA's Hertz approach uses):

    G_ij = (1/S²) Σ_a Σ_b  (−n_i)·u(X_ia − d_i n_i ; unit force −n_j at X_jb).          (1)

Near-field correction. The FE's displacement of the loaded surface itself contains the
local (Hertz/Boussinesq) indentation of the point forces, which is mesh-dependent and
singular; the LTCA already has the exact Hertz approach between the surface and the
datum at depth d (:func:`gear_twin.core.contact.hertz.approach`, Weber's split). Taking the
FE response at the datum removes the FE's near field between surface and datum, so the
two terms add without double counting: total = Hertz(surface → datum) + FE(datum). This is
the datum-point correction of Weber / Banaschek carried over to FE influence coefficients
(as in the combined surface-integral / FE LTCA of Vijayakar, where the FE near field is
replaced by the half-space solution). G is symmetrised, (G + Gᵀ)/2, and projected onto the
positive semi-definite cone (eigenvalues clipped at 0) so that the contact problem stays
convex; the size of both corrections is reported (``asymmetry``, ``clipped``).

Rim coupling. The same datum points rotated by ±p lie on the neighbour teeth; their
responses to the same load columns give the coupling of adjacent tooth pairs through the
rim, G_next (next tooth, +p), symmetrised by reciprocity (the +p response equals the
transpose of the −p one for identical teeth).

Cells. A contact cell at (roll, face) gets bilinear weights w on the grid of each gear
(pinion roll s, gear roll T1T2 − s); the cell compliance is C_k = W G_k Wᵀ on the cells
of one tooth pair and W G_next Wᵀ between adjacent pairs (:mod:`.build`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Callable

import numpy as np

from gear_twin.core.contact.fe.elasticity import ElasticModel
from gear_twin.core.contact.fe.mesh import TWIST_SIGN
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError

#: point forces per load segment (and datum points per response segment)
SUB_POINTS = 5
#: load points sit this fraction of the normal module inside the flank (the meshed flank
#: is the spline through the envelope points, faceted between layers)
LOAD_INSET = 0.02
#: the grid's roll range stops this fraction of m_n short of the tip and start of active
#: profile (the meshed tip edge is a chord; cells beyond take the edge values)
ROLL_INSET = 0.05
#: central-difference step of the flank tangents, in normal modules
DIFF_STEP = 1e-6
#: load columns solved per progress step
CHUNK = 16


@dataclass(frozen=True, eq=False)
class FlankGrid:
    """The flank grid of gear ``gear``: rolls (n_roll,) and faces (n_face,) in m."""

    gear: int
    roll: np.ndarray
    face: np.ndarray

    @property
    def size(self) -> int:
        return self.roll.size * self.face.size

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """(s_k, z) of every grid point, roll-major (index i_roll * n_face + i_face)."""
        s, z = np.meshgrid(self.roll, self.face, indexing="ij")
        return s.ravel(), z.ravel()


def flank_grid(geo: GearGeometry, gear: int, n_roll: int, n_face: int) -> FlankGrid:
    """The grid over the path of contact (gear ``gear``'s own roll) and common face."""
    if n_roll < 2 or n_face < 2:
        raise GearTwinError(f"fe grid = {n_roll} x {n_face}: both must be >= 2")
    s_a, s_e = geo.path_of_contact
    if gear == 1:
        s_a, s_e = geo.line_of_action_length - s_e, geo.line_of_action_length - s_a
    inset = ROLL_INSET * geo.normal_module
    b = geo.common_face_width
    return FlankGrid(gear, np.linspace(s_a + inset, s_e - inset, n_roll), np.linspace(-b / 2, b / 2, n_face))


def _flank_point(geo: GearGeometry, gear: int, psi_of_r: Callable, s, z):
    rb = geo.base_radius[gear]
    rate = TWIST_SIGN[gear] * math.tan(geo.pair.helix_angle) / geo.pitch_radius[gear]
    r = np.sqrt(rb ** 2 + np.asarray(s) ** 2)
    phi = psi_of_r(r) + rate * np.asarray(z)
    return np.vstack([r * np.cos(phi), r * np.sin(phi), np.broadcast_to(z, r.shape)])


def flank_frame(geo: GearGeometry, gear: int, psi_of_r: Callable, s, z):
    """Flank points X (3, n) and outward unit normals n (3, n) at (s_k, z)."""
    s, z = np.asarray(s, float), np.asarray(z, float)
    X = _flank_point(geo, gear, psi_of_r, s, z)
    ds = dz = DIFF_STEP * geo.normal_module
    Xs = (_flank_point(geo, gear, psi_of_r, s + ds, z) -
          _flank_point(geo, gear, psi_of_r, s - ds, z)) / (2 * ds)
    Xz = (_flank_point(geo, gear, psi_of_r, s, z + dz) -
          _flank_point(geo, gear, psi_of_r, s, z - dz)) / (2 * dz)
    n = np.cross(Xs.T, Xz.T).T
    n /= np.linalg.norm(n, axis=0)
    phi = np.arctan2(X[1], X[0])
    outward = -np.sin(phi) * n[0] + np.cos(phi) * n[1]      # +ψ flank faces +φ
    return X, n * np.sign(outward)


def _segments(geo: GearGeometry, grid: FlankGrid, s, z):
    """Sub-point (s, z) of each grid point's contact-line segment, (SUB_POINTS, n) each."""
    dz = grid.face[1] - grid.face[0]
    off = (np.arange(SUB_POINTS) + 0.5) / SUB_POINTS - 0.5
    half = geo.common_face_width / 2
    zz = np.clip(z[None, :] + dz * off[:, None], -half, half)
    slope = TWIST_SIGN[grid.gear] * math.tan(geo.base_helix_angle)
    ss = np.clip(s[None, :] + slope * (zz - z[None, :]), grid.roll[0], grid.roll[-1])
    return ss, zz


def _rotate(x: np.ndarray, angle: float) -> np.ndarray:
    """Points or vectors (3, n) rotated by ``angle`` about the gear axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.vstack([c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]])


def _inside(model: ElasticModel, Y: np.ndarray, step_dir: np.ndarray, step: float,
            tries: int = 6) -> np.ndarray:
    """``Y`` with each point outside the mesh moved along ``step_dir`` by step, 2 step, ...
    until it is inside (a flank point on the faceted boundary); else a one-line error."""
    Y = Y.copy()
    for attempt in range(tries + 1):
        out = ~model.contains(Y)
        if not out.any():
            return Y
        Y[:, out] += step * 2 ** attempt * step_dir[:, out]
    raise GearTwinError(f"fe flank grid of gear {model.mesh.gear}: {int(out.sum())} load or "
                        f"datum points lie outside the mesh (geometry and mesh disagree)")


def influence_matrix(model: ElasticModel, geo: GearGeometry, grid: FlankGrid,
                     depth_of_roll: Callable, progress: Callable[[str], None] | None = None
                     ) -> tuple[np.ndarray, dict]:
    """G (n, n) of Eq. (1) on ``grid`` (m/N), G_next (n, n): the response on the next
    tooth (+p) to the loads on the middle one, and diagnostics: ``asymmetry``, ``clipped``,
    ``neighbour`` (the largest row sum of a neighbour's response over the loaded tooth's)
    and ``reciprocity`` (relative difference of the +p and transposed −p responses)."""
    k = grid.gear
    psi = model.mesh.half_angle_at
    s, z = grid.points()
    ss, zz = _segments(geo, grid, s, z)
    n_g = s.size
    F = R = R_nb = None
    pitch = 2 * math.pi / geo.teeth[k]
    inset = LOAD_INSET * geo.normal_module
    half = model.mesh.face_width / 2 - inset
    rate = model.mesh.twist_rate
    for a in range(SUB_POINTS):
        X, n = flank_frame(geo, k, psi, ss[a], np.clip(zz[a], -half, half))
        Y = _inside(model, X - inset * n, -n, inset)
        D = X - depth_of_roll(ss[a]) * n
        # a datum beyond a face end goes back along the helix (the tooth is invariant
        # under the screw motion z -> z + t, rotation rate * t)
        t = np.clip(D[2], -half, half) - D[2]
        c, sn = np.cos(rate * t), np.sin(rate * t)
        D = np.vstack([c * D[0] - sn * D[1], sn * D[0] + c * D[1], D[2] + t])
        D = _inside(model, D, -n, inset)
        load = model.probe(Y, -n)
        resp = model.probe(D, -n)
        # the same datum points and normals on the neighbour teeth (rotated by ±p)
        nb = [model.probe(_rotate(D, sign * pitch), _rotate(-n, sign * pitch))
              for sign in (-1, 1)]
        F = load if F is None else F + load
        R = resp if R is None else R + resp
        R_nb = nb if R_nb is None else [x + y for x, y in zip(R_nb, nb)]
    F = (F / SUB_POINTS).T.tocsc()
    R = (R / SUB_POINTS).tocsr()
    R_nb = [(x / SUB_POINTS).tocsr() for x in R_nb]
    G = np.empty((n_g, n_g))
    G_nb = [np.empty((n_g, n_g)) for _ in R_nb]
    for lo in range(0, n_g, CHUNK):
        hi = min(lo + CHUNK, n_g)
        U = model.solve(F[:, lo:hi].toarray())
        G[:, lo:hi] = R @ U
        for x, Gx in zip(R_nb, G_nb):
            Gx[:, lo:hi] = x @ U
        if progress is not None:
            progress(f"fe gear {k}: load columns {hi}/{n_g}")
    # rim coupling to the neighbour teeth: their flank response to a whole contact-line
    # load relative to the loaded tooth's; by reciprocity and the teeth's rotational
    # symmetry the response on tooth +1 to a load on tooth 0 is the transpose of that on
    # tooth -1: G_next is the mean of the two estimates
    neighbour = float(max(np.abs(Gx.sum(axis=1)).max() for Gx in G_nb) /
                      np.abs(G.sum(axis=1)).max())
    G_next = 0.5 * (G_nb[1] + G_nb[0].T)
    reciprocity = float(np.linalg.norm(G_nb[1] - G_nb[0].T) / np.linalg.norm(G_next))
    asym = float(np.linalg.norm(G - G.T) / np.linalg.norm(G))
    Gs = 0.5 * (G + G.T)
    w, V = np.linalg.eigh(Gs)
    clipped = float(-w[w < 0].sum() / w[w > 0].sum()) if np.any(w < 0) else 0.0
    Gp = (V * np.maximum(w, 0.0)) @ V.T
    return 0.5 * (Gp + Gp.T), G_next, {"asymmetry": asym, "clipped": clipped,
                                       "neighbour": neighbour, "reciprocity": reciprocity}


def bilinear_weights(grid: FlankGrid, s: np.ndarray, z: np.ndarray) -> np.ndarray:
    """W (n_points, grid.size): bilinear interpolation weights of (s_k, z) on the grid
    (points outside are clamped to the grid's edge)."""
    def axis(nodes, x):
        x = np.clip(x, nodes[0], nodes[-1])
        i = np.clip(np.searchsorted(nodes, x) - 1, 0, nodes.size - 2)
        t = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
        return i, t

    i, t = axis(grid.roll, np.asarray(s, float))
    j, u = axis(grid.face, np.asarray(z, float))
    nf = grid.face.size
    W = np.zeros((np.size(s), grid.size))
    rows = np.arange(np.size(s))
    for di, wi in ((0, 1 - t), (1, t)):
        for dj, wj in ((0, 1 - u), (1, u)):
            np.add.at(W, (rows, (i + di) * nf + j + dj), wi * wj)
    return W
