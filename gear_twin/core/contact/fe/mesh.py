"""Tetrahedral mesh of a helical gear segment (three or more teeth) with its rim.

The transverse section is our own rack-generated tooth (:func:`gear_twin.core.contact.
tooth_profile.tooth_profile`: involute + trochoidal fillet, the envelope points ψ(r)) drawn
for the teeth at angles −p, 0, +p (p = 2π/z; ``teeth`` = 5: also ±2p), joined by
root-circle arcs, and closed by the rim: radial cuts at ±(teeth/2) p (±3p/2 for three)
down to the rim radius r_i = max(r_bore, r_f − t_rim) and the
inner arc. gmsh's OpenCASCADE kernel builds the section (one spline per flank through the
envelope points resampled by arc length, circle arcs for tips, roots and rim) and meshes it
with triangles, ``flank_size`` on the middle tooth, twice that on its neighbours and
``body_size`` at the rim.

The helical segment is the section twisted along the face: layer l at z_l (uniform, about
``layer_size`` thick, −b/2 .. b/2) is the section rotated by

    θ(z) = σ z tan β / r_p      (σ = −1 pinion, +1 gear),                           (1)

so every transverse section is the same tooth and the flanks are exact involute helicoids
at the layer nodes. On the +ψ flank of the middle tooth this makes the contact lines run
as the contact grid has them: the plane-of-action roll s_k = r_b tan α_r of a generator
changes along the face as ds_k/dz = σ r_b tan β / r_p = σ tan β_b (pinion roll falls, gear
roll rises with z). Each triangular prism between two layers is split into three tetrahedra
by the global-vertex-order rule (for a bottom triangle a < b < c: (a b c a'), (b c a' b'),
(c a' b' c')), which picks the same diagonal on a quad face from both sides, so the mesh
is conforming. scikit-fem puts quadratic (P2) fields on these tetrahedra.

A geometry gmsh cannot mesh (a tooth space closed at the root, crossing curves, an empty
section) raises :class:`gear_twin.errors.GearTwinError` naming the gear and the cause.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_twin.core.contact.tooth_profile import tooth_profile
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError

#: points per flank spline (fillet + involute), resampled by arc length
FLANK_POINTS = 48
#: neighbouring teeth are meshed this many times coarser than the middle one
NEIGHBOUR_FACTOR = 2.0
#: twist sign σ of Eq. (1) per gear (pinion, gear)
TWIST_SIGN = (-1.0, 1.0)


@dataclass(frozen=True)
class MeshSizes:
    """Element sizes (m) and rim depth of the segment mesh (see :mod:`.mesh`)."""

    flank_size: float      # triangle size on the middle tooth
    body_size: float       # triangle size at the rim
    layer_size: float      # layer thickness along the face
    rim_depth: float       # t_rim: the rim cut is r_f - t_rim below the root circle
    teeth: int = 3         # teeth of the segment (odd, >= 3)

    def refined(self, factor: float) -> MeshSizes:
        """All three element sizes divided by ``factor`` (the rim and teeth stay)."""
        return MeshSizes(self.flank_size / factor, self.body_size / factor,
                         self.layer_size / factor, self.rim_depth, self.teeth)


@dataclass(frozen=True, eq=False)
class SegmentMesh:
    """A linear tetrahedral mesh of gear ``gear``'s segment (SI).

    ``points`` (3, N), ``cells`` (4, M) vertex indices; ``rim_radius`` r_i, ``half_angle``
    (teeth/2) p of the side cuts, ``twist_rate`` θ'(z) = σ tan β / r_p (rad/m), ``face_width`` b_k.
    ``psi_r``/``psi`` the flank's half angle ψ(r) (rad) of the section.
    """

    gear: int
    points: np.ndarray
    cells: np.ndarray
    rim_radius: float
    half_angle: float
    twist_rate: float
    face_width: float
    psi_r: np.ndarray
    psi: np.ndarray

    def half_angle_at(self, r) -> np.ndarray:
        """ψ(r) of the flank (rad), from the section's envelope points."""
        return np.interp(r, self.psi_r, self.psi)


def _flank_points(r: np.ndarray, psi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(r, ψ) resampled at ``n`` points equally spaced along the arc of the flank."""
    x, y = r * np.sin(psi), r * np.cos(psi)
    seg = np.hypot(np.diff(x), np.diff(y))
    keep = np.concatenate([[True], seg > 0])
    x, y = x[keep], y[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    t = np.linspace(0.0, s[-1], n)
    xs, ys = np.interp(t, s, x), np.interp(t, s, y)
    return np.hypot(xs, ys), np.arctan2(xs, ys)


def _section_mesh(geo: GearGeometry, gear: int, sizes: MeshSizes):
    """gmsh (OpenCASCADE) triangle mesh of the transverse section: (xy (2, N), tri (3, M),
    r_i, envelope r, ψ)."""
    import gmsh

    prof = tooth_profile(geo, gear)
    z = geo.teeth[gear]
    p = 2 * math.pi / z
    rf, ra = geo.root_radius[gear], geo.tip_radius[gear]
    bore = geo.pair.bore_diameter[gear] / 2
    r_i = max(bore, rf - sizes.rim_depth)
    if not 0 < r_i < rf:
        raise GearTwinError(f"fe rim radius of gear {gear} = {r_i:.4g} m: must lie between "
                            f"0 and the root radius {rf:.4g} m (rim depth or bore)")
    r_env, psi_env = _flank_points(prof.env_r, prof.env_psi, FLANK_POINTS)
    theta_root, psi_tip = float(psi_env[0]), float(psi_env[-1])
    if not 0 < theta_root < p / 2 or psi_tip <= 0 or np.any(np.diff(r_env) < -1e-9 * ra):
        raise GearTwinError(
            f"fe mesh of gear {gear}: the tooth section cannot be meshed (root half angle "
            f"{theta_root:.4f} rad against half a pitch {p / 2:.4f} rad, tip half angle "
            f"{psi_tip:.4f} rad, flank radius monotone: {bool(np.all(np.diff(r_env) >= 0))})")
    if not gmsh.isInitialized():
        gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add(f"gear{gear}")
    try:
        occ = gmsh.model.occ
        origin = occ.addPoint(0, 0, 0)

        def pt(r, ang, h):
            return occ.addPoint(r * math.cos(ang), r * math.sin(ang), 0.0, h)

        h_f, h_n, h_b = sizes.flank_size, NEIGHBOUR_FACTOR * sizes.flank_size, sizes.body_size
        curves = []
        half = sizes.teeth // 2
        cut = (half + 0.5) * p
        start = pt(rf, -cut, h_n)
        first = start
        prev = start
        for c in range(-half, half + 1):
            h = h_f if c == 0 else h_n
            a = c * p
            side_a = [pt(r, a - s, h) for r, s in zip(r_env, psi_env)]
            side_b = [pt(r, a + s, h) for r, s in zip(r_env[::-1], psi_env[::-1])]
            curves.append(occ.addCircleArc(prev, origin, side_a[0]))
            curves.append(occ.addSpline(side_a))
            curves.append(occ.addCircleArc(side_a[-1], origin, side_b[0]))
            curves.append(occ.addSpline(side_b))
            prev = side_b[-1]
        end = pt(rf, cut, h_n)
        curves.append(occ.addCircleArc(prev, origin, end))
        inner_end = pt(r_i, cut, h_b)
        inner_start = pt(r_i, -cut, h_b)
        curves.append(occ.addLine(end, inner_end))
        curves.append(occ.addCircleArc(inner_end, origin, inner_start))
        curves.append(occ.addLine(inner_start, first))
        loop = occ.addCurveLoop(curves)
        occ.addPlaneSurface([loop])
        occ.remove([(0, origin)])
        occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 1)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h_b)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, tri_nodes = gmsh.model.mesh.getElementsByType(2)
    except GearTwinError:
        raise
    except Exception as exc:   # gmsh raises a bare Exception with its last error
        raise GearTwinError(f"fe mesh of gear {gear}: gmsh cannot mesh the tooth section "
                            f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                            ) from None
    finally:
        gmsh.model.remove()
    if len(tri_nodes) == 0:
        raise GearTwinError(f"fe mesh of gear {gear}: gmsh made no triangles of the section")
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    xy = coords.reshape(-1, 3)[:, :2].T.copy()
    tri = index[tri_nodes.astype(np.int64)].reshape(-1, 3).T
    used = np.unique(tri)
    remap = np.full(xy.shape[1], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return xy[:, used], remap[tri], r_i, r_env, psi_env


def _extrude(xy: np.ndarray, tri: np.ndarray, z: np.ndarray, twist_rate: float):
    """Twisted layered extrusion of a triangle mesh into conforming tetrahedra."""
    n = xy.shape[1]
    pts = []
    for zl in z:
        c, s = math.cos(twist_rate * zl), math.sin(twist_rate * zl)
        pts.append(np.vstack([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1],
                              np.full(n, zl)]))
    points = np.hstack(pts)
    a, b, c = np.sort(tri, axis=0)
    cells = []
    for layer in range(z.size - 1):
        lo, hi = layer * n, (layer + 1) * n
        A, B, C, A2, B2, C2 = a + lo, b + lo, c + lo, a + hi, b + hi, c + hi
        cells += [np.vstack([A, B, C, A2]), np.vstack([B, C, A2, B2]),
                  np.vstack([C, A2, B2, C2])]
    return points, np.hstack(cells)


def segment_mesh(geo: GearGeometry, gear: int, sizes: MeshSizes) -> SegmentMesh:
    """The tetrahedral mesh of gear ``gear``'s segment (see module doc)."""
    for name in ("flank_size", "body_size", "layer_size", "rim_depth"):
        if not getattr(sizes, name) > 0:
            raise GearTwinError(f"fe {name} = {getattr(sizes, name)!r}: must be > 0")
    if sizes.teeth < 3 or sizes.teeth % 2 == 0 or sizes.teeth >= geo.teeth[gear]:
        raise GearTwinError(f"fe segment teeth = {sizes.teeth!r}: must be odd, >= 3 and "
                            f"below the gear's {geo.teeth[gear]} teeth")
    xy, tri, r_i, r_env, psi_env = _section_mesh(geo, gear, sizes)
    b = geo.face_width[gear]
    n_layers = max(2, int(math.ceil(b / sizes.layer_size)))
    z = np.linspace(-b / 2, b / 2, n_layers + 1)
    rate = TWIST_SIGN[gear] * math.tan(geo.pair.helix_angle) / geo.pitch_radius[gear]
    points, cells = _extrude(xy, tri, z, rate)
    return SegmentMesh(gear=gear, points=points, cells=cells, rim_radius=r_i,
                       half_angle=(sizes.teeth // 2 + 0.5) * 2 * math.pi / geo.teeth[gear],
                       twist_rate=rate,
                       face_width=b, psi_r=r_env, psi=psi_env)
