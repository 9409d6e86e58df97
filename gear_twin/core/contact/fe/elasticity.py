"""Linear elasticity on quadratic tetrahedra (scikit-fem), fixed at the rim cut.

Isotropic Hooke's law with the Lamé constants λ = E ν / ((1 + ν)(1 − 2ν)), μ = E / (2(1 + ν)):
find u ∈ [P2]³, u = 0 on Γ_D, with

    ∫ (2 μ ε(u):ε(v) + λ div u div v) dV = v(x_j)·f_j     for all v,                    (1)

a point force f_j at x_j (the load of one influence column). Γ_D is the rim cut: the
inner arc r = r_i and the two radial side cuts at ±(teeth/2) p of the section rotated with the
twist (the segment is clamped where it was cut from the blank). The stiffness of the free
degrees of freedom is factorised once (SuperLU with a symmetric minimum-degree ordering),
then every load column is a pair of triangular solves. Point values of the field are the
P2 interpolant at the point (:meth:`ElasticModel.probe`, a sparse row per component);
the point force is the transpose of the same operator (Eq. 1's right-hand side).
"""
from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from gear_twin.core.contact.fe.mesh import SegmentMesh
from gear_twin.errors import GearTwinError

#: a vertex within this fraction of the rim radius of a cut is on the cut
CUT_TOL = 1e-6
#: quadrature order of the stiffness (exact for P2 on straight tetrahedra)
QUADRATURE_ORDER = 2


@dataclass(eq=False)
class ElasticModel:
    """Assembled and factorised elasticity of one segment mesh.

    ``n_dofs`` all degrees of freedom (3 per P2 node), ``free`` the unconstrained ones.
    """

    mesh: SegmentMesh
    basis: object            # skfem scalar P2 basis (probes)
    n_dofs: int
    free: np.ndarray
    lu: object

    def probe(self, x: np.ndarray, direction: np.ndarray) -> sp.csr_matrix:
        """Rows (n_points, n_free): row i gives u(x_i)·direction_i from the free dofs."""
        P = self.basis.probes(np.asarray(x, dtype=float)).tocoo()
        d = np.asarray(direction, dtype=float)
        rows = np.concatenate([P.row] * 3)
        cols = np.concatenate([3 * P.col + c for c in range(3)])
        vals = np.concatenate([P.data * d[c, P.row] for c in range(3)])
        full = sp.csr_matrix((vals, (rows, cols)), shape=(P.shape[0], self.n_dofs))
        return full[:, self.free]

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Whether each point (3, n) lies in a tetrahedron of the mesh."""
        finder = self.basis.mesh.element_finder()
        inside = np.ones(x.shape[1], dtype=bool)
        for i in range(x.shape[1]):
            try:
                finder(*x[:, i:i + 1])
            except ValueError:
                inside[i] = False
        return inside

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """K⁻¹ rhs on the free dofs (rhs (n_free,) or (n_free, k))."""
        return self.lu.solve(np.asarray(rhs, dtype=float))


def _on_cut(mesh: SegmentMesh, x: np.ndarray) -> np.ndarray:
    """Whether points (3, n) lie on the rim cut. Exact at the mesh *vertices* (each is a
    section point rotated by θ(z) of its own layer); facet midpoints of the twisted side
    cuts are off the cut by the chord, so facets are tested by their vertices."""
    r = np.hypot(x[0], x[1])
    ang = np.arctan2(x[1], x[0]) - mesh.twist_rate * x[2]
    ang = (ang + np.pi) % (2 * np.pi) - np.pi
    tol = CUT_TOL * mesh.rim_radius
    return (r <= mesh.rim_radius + tol) | \
        (np.abs(np.abs(ang) - mesh.half_angle) * r <= tol)


def _cut_facets(m, mesh: SegmentMesh, fixed) -> np.ndarray:
    """Boundary facets whose three vertices all satisfy ``fixed`` (default the rim cut)."""
    test = fixed if fixed is not None else (lambda x: _on_cut(mesh, x))
    on = test(m.p)
    bf = m.boundary_facets()
    return bf[np.all(on[m.facets[:, bf]], axis=0)]


def elastic_model(mesh: SegmentMesh, youngs_modulus: float, poisson_ratio: float,
                  fixed: Callable[[np.ndarray], np.ndarray] | None = None) -> ElasticModel:
    """Assemble Eq. (1) on ``mesh`` with P2 elements, clamp the boundary facets whose
    vertices satisfy ``fixed`` (points (3, n) -> bool; default: the rim cut), factorise."""
    from skfem import Basis, ElementTetP2, ElementVector, MeshTet, asm
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    m = MeshTet(mesh.points, mesh.cells)
    # order 2 integrates the P1 x P1 strain products exactly on straight tetrahedra
    vb = Basis(m, ElementVector(ElementTetP2()), intorder=QUADRATURE_ORDER)
    sb = Basis(m, ElementTetP2(), intorder=QUADRATURE_ORDER)
    K = asm(linear_elasticity(*lame_parameters(youngs_modulus, poisson_ratio)), vb)
    facets = _cut_facets(m, mesh, fixed)
    if facets.size == 0:
        raise GearTwinError(f"fe mesh of gear {mesh.gear}: no boundary facet on the rim cut "
                            f"(the segment would be free)")
    fixed = vb.get_dofs(facets).all()
    free = np.setdiff1d(np.arange(vb.N), fixed)
    Kf = K[free][:, free].tocsc()
    lu = splu(Kf, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    return ElasticModel(mesh=mesh, basis=sb, n_dofs=vb.N, free=free, lu=lu)
