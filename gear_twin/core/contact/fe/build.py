"""The FE tooth compliance of a pair: build or load each gear's flank influence, map to cells.

For each gear k the flank influence matrix G_k (:mod:`.influence`, m/N, on the gear's
``grid_roll`` x ``grid_face`` flank grid) is taken from the in-memory memo, else from the
disk cache (:mod:`.cache`), else built: mesh (:mod:`.mesh`), P2 elasticity
(:mod:`.elasticity`), the load columns. The cell compliance of mesh position p is

    C_p = Σ_k  W_kp G_k W_kpᵀ          on the cells of one tooth pair,                  (1)
    C_p = Σ_k  W_kp G_next,k W_kpᵀ     row on pair j + 1, column on pair j (and its
                                       transpose), with ``fe_mesh.rim_coupling``,

W_kp the bilinear weights of the cells' (roll, face) on gear k's grid, G_next,k the
response of the tooth that carries pair j + 1 (pinion: the next tooth at +p; gear: at
−p, i.e. the transpose of G_next) to loads on the middle tooth. Pairs further apart are
uncoupled (only the next tooth on either side is used). The coupled C is projected onto
the PSD cone per position (the truncation need not keep it PSD; the clipped share is
reported). Everything else of
the :class:`~gear_twin.core.contact.compliance.ToothCompliance` (grid, Hertz radii, datum
depths d_k, cell lengths) is the slice model's: the LTCA adds the same Hertz approach to
the datum on top (the FE response is taken at that datum, :mod:`.influence`).

Mesh sizes are multiples of the normal module (``fe_mesh`` settings, :class:`FeConfig`);
``refine`` divides the three element sizes (mesh-convergence study).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from functools import lru_cache
from collections.abc import Callable

import numpy as np

from gear_twin.config.schema import FeConfig
from gear_twin.core.contact.compliance import ToothCompliance, build_compliance
from gear_twin.core.contact.fe import cache
from gear_twin.core.contact.fe.elasticity import elastic_model
from gear_twin.core.contact.fe.influence import (
    FlankGrid,
    bilinear_weights,
    flank_grid,
    influence_matrix,
)
from gear_twin.core.contact.fe.mesh import MeshSizes, segment_mesh
from gear_twin.core.contact.tooth_beam import load_points
from gear_twin.core.contact.tooth_profile import tooth_profile
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError
from gear_twin.runtime.memory import require_memory
from gear_twin.runtime.securefile import disk_full_message

#: memory of an FE build: measured 1.51 GB peak RSS for the default mesh (15 609 tetrahedra,
#: `/usr/bin/time -v gear-twin fe-compliance --build`), a sparse factorisation's fill
#: growing as cells^(4/3) in 3-D
FE_REFERENCE_CELLS = 15_609
FE_BYTES_PER_CELL = 1.51e9 / FE_REFERENCE_CELLS
#: bump when the FE model changes: every cache file becomes stale and is rebuilt
FE_MODEL_VERSION = 4
#: order of the diagnostics in a cache file's ``info`` array
INFO_FIELDS = ("n_dofs", "n_cells", "build_s", "asymmetry", "clipped", "neighbour",
               "reciprocity")
#: the neighbour tooth (+1 or -1 in the FE frame) that carries tooth pair j + 1 (the pair
#: one transverse base pitch further along the path of contact): pinion +p, gear -p
NEXT_PAIR_TOOTH = (1, -1)


@dataclass(frozen=True, eq=False)
class FlankInfluence:
    """Gear ``gear``'s flank influence matrix G (m/N) on ``grid`` and how it was got."""

    gear: int
    grid: FlankGrid
    G: np.ndarray
    G_next: np.ndarray   # response on the next tooth (+p) to loads on the middle one
    info: dict
    source: str          # built | disk | memory
    path: str

    def to_dict(self) -> dict:
        return {"gear": self.gear, "grid": [int(self.grid.roll.size),
                                            int(self.grid.face.size)],
                "source": self.source, "path": self.path,
                "diag_mean_m_per_N": float(np.mean(np.diag(self.G))), **self.info}


def mesh_sizes(geo: GearGeometry, fe: FeConfig, refine: float = 1.0) -> MeshSizes:
    """The :class:`MeshSizes` (m) of ``fe`` for ``geo``, element sizes divided by refine."""
    if not refine > 0:
        raise GearTwinError("must be > 0", key="refine", value=refine)
    mn = geo.normal_module
    return MeshSizes(fe.flank_size * mn, fe.body_size * mn, fe.layer_size * mn,
                     fe.rim_depth * mn, fe.segment_teeth).refined(refine)


def _identity(geo: GearGeometry, gear: int) -> str:
    return repr(("fe", geo.pair, geo.rack, geo.material, gear))


def _key(geo: GearGeometry, gear: int, fe: FeConfig, refine: float) -> str:
    # the switch and the rim coupling only change how the stored matrices are used
    settings = dataclasses.replace(fe, compliance="-", rim_coupling=False)
    return repr((FE_MODEL_VERSION, _identity(geo, gear), settings, float(refine)))


def datum_depth(geo: GearGeometry, gear: int) -> Callable[[np.ndarray], np.ndarray]:
    """d_k(s_k) (m): the Hertz datum depth of the slice model (half the normal tooth
    thickness, :func:`gear_twin.core.contact.tooth_beam.load_points`) at roll s_k."""
    prof = tooth_profile(geo, gear)
    rb, rp = geo.base_radius[gear], geo.pitch_radius[gear]
    cbb, tan_b = math.cos(geo.base_helix_angle), math.tan(geo.pair.helix_angle)

    def depth(s):
        r = np.sqrt(rb ** 2 + np.asarray(s, float) ** 2)
        return load_points(prof, r, cbb, tan_b, rp, "normal").y
    return depth


def _build(geo: GearGeometry, gear: int, fe: FeConfig, refine: float,
           progress: Callable[[str], None] | None) -> tuple[np.ndarray, dict]:
    t0 = time.perf_counter()
    mesh = segment_mesh(geo, gear, mesh_sizes(geo, fe, refine))
    cells = mesh.cells.shape[1]
    require_memory(FE_BYTES_PER_CELL * cells * (cells / FE_REFERENCE_CELLS) ** (1 / 3),
                   f"FE model of gear {gear} (refine {refine:g}: {cells} tetrahedra)")
    if progress is not None:
        progress(f"fe gear {gear}: {cells} tetrahedra, factorising")
    model = elastic_model(mesh, geo.material.youngs_modulus, geo.material.poisson_ratio)
    grid = flank_grid(geo, gear, fe.grid_roll, fe.grid_face)
    G, G_next, diag = influence_matrix(model, geo, grid, datum_depth(geo, gear), progress)
    info = {"n_dofs": int(model.n_dofs), "n_cells": int(mesh.cells.shape[1]),
            "build_s": time.perf_counter() - t0, **diag}
    return G, G_next, info


def gear_influence(geo: GearGeometry, gear: int, fe: FeConfig, refine: float = 1.0,
                   folder=None, progress: Callable[[str], None] | None = None,
                   force: bool = False) -> FlankInfluence:
    """Gear ``gear``'s :class:`FlankInfluence`: memory, else the disk cache in ``folder``
    (default :func:`.cache.cache_dir`), else built and stored. A stale or corrupt cache
    file is reported through ``progress`` in one line and rebuilt; ``force`` rebuilds."""
    mesh_sizes(geo, fe, refine)            # a bad refine is refused before the cache
    root = cache.cache_dir(folder)
    if not force:
        hit = _memo.get((_key(geo, gear, fe, refine), str(root)))
        if hit is not None:
            return dataclasses.replace(hit, source="memory")
    path = cache.cache_path(root, gear, _identity(geo, gear), refine)
    key = _key(geo, gear, fe, refine)
    grid = flank_grid(geo, gear, fe.grid_roll, fe.grid_face)
    status, data, cause = ("missing", None, "") if force else \
        cache.read(path, key, grid.roll.size, grid.face.size, len(INFO_FIELDS))
    if status == "ok":
        info = dict(zip(INFO_FIELDS, (float(v) for v in data["info"])))
        result = FlankInfluence(gear, grid, data["G"], data["G_next"], info, "disk",
                                str(path))
    else:
        if status in ("stale", "corrupt") and progress is not None:
            progress(f"FE cache file {path} is {status} ({cause}): rebuilding")
        G, G_next, info = _build(geo, gear, fe, refine, progress)
        try:
            cache.write(path, key, G, G_next, grid.roll, grid.face,
                        np.array([info[f] for f in INFO_FIELDS], dtype=float))
        except OSError as exc:
            raise GearTwinError(f"FE cache {disk_full_message(path, exc)}") from None
        result = FlankInfluence(gear, grid, G, G_next, info, "built", str(path))
    _memo[(key, str(root))] = result
    return result


_memo: dict = {}


def cache_status(geo: GearGeometry, gear: int, fe: FeConfig, refine: float = 1.0,
                 folder=None) -> tuple[str, str, str]:
    """(status, path, cause) of gear ``gear``'s cache file (see :mod:`.cache`)."""
    path = cache.cache_path(cache.cache_dir(folder), gear, _identity(geo, gear), refine)
    grid = flank_grid(geo, gear, fe.grid_roll, fe.grid_face)
    status, _, cause = cache.read(path, _key(geo, gear, fe, refine), grid.roll.size,
                                  grid.face.size, len(INFO_FIELDS))
    return status, str(path), cause


def clear_memory() -> None:
    """Forget the in-memory influence matrices (the disk cache stays)."""
    _memo.clear()
    _fe_cached.cache_clear()


def fe_compliance(geo: GearGeometry, n_positions: int, points_per_line: int,
                  fe: FeConfig, refine: float = 1.0, folder=None,
                  progress: Callable[[str], None] | None = None) -> ToothCompliance:
    """The :class:`ToothCompliance` with the FE tooth compliance of Eq. (1)."""
    if folder is None and refine == 1.0:
        return _fe_cached(geo, int(n_positions), int(points_per_line), fe,
                          str(cache.cache_dir()), progress)
    return _assemble(geo, n_positions, points_per_line, fe, refine, folder, progress)


@lru_cache(maxsize=8)
def _fe_cached(geo, n_positions, ppl, fe, folder, progress):
    return _assemble(geo, n_positions, ppl, fe, 1.0, folder, progress)


def _assemble(geo, n_positions, ppl, fe, refine, folder, progress) -> ToothCompliance:
    base = build_compliance(geo, n_positions, ppl)
    mask = base.mask
    same = (base.pair[:, :, None] == base.pair[:, None, :]) & \
        mask[:, :, None] & mask[:, None, :]
    L = geo.line_of_action_length
    C = np.zeros_like(base.C)
    nxt = (base.pair[:, :, None] == base.pair[:, None, :] + 1) & \
        mask[:, :, None] & mask[:, None, :]
    comps = {}
    for k in (0, 1):
        infl = gear_influence(geo, k, fe, refine, folder, progress)
        s_k = base.roll if k == 0 else L - base.roll
        W = bilinear_weights(infl.grid, s_k.ravel(), base.face.ravel())
        W = W.reshape(mask.shape + (infl.grid.size,)) * mask[:, :, None]
        Ck = np.einsum("pig,gh,pjh->pij", W, infl.G, W, optimize=True)
        Ck = np.where(same, Ck, 0.0)
        C += Ck
        comps[f"gear{k}_diag"] = np.where(mask, np.einsum("kii->ki", Ck), 0.0)
        comps[f"gear{k}_fe"] = infl.to_dict()
        if fe.rim_coupling:
            Gn = infl.G_next if NEXT_PAIR_TOOTH[k] == 1 else infl.G_next.T
            # row i on pair j + 1 (response), column j on pair j (load)
            Cn = np.where(nxt, np.einsum("pig,gh,pjh->pij", W, Gn, W, optimize=True), 0.0)
            C += Cn + Cn.transpose(0, 2, 1)
    C = 0.5 * (C + C.transpose(0, 2, 1))
    C, comps["rim_coupling_clipped"] = _psd(C, mask)
    return dataclasses.replace(base, C=C, components=comps)


def _psd(C: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, float]:
    """C of every position projected onto the PSD cone on its real cells (the nearest-
    neighbour rim coupling is a truncation and need not keep C PSD); the largest clipped
    eigenvalue mass relative to the trace."""
    worst = 0.0
    out = C.copy()
    for p in range(C.shape[0]):
        m = mask[p]
        w, V = np.linalg.eigh(C[p][np.ix_(m, m)])
        if w.min() < 0:
            worst = max(worst, float(-w[w < 0].sum() / w[w > 0].sum()))
            out[p][np.ix_(m, m)] = (V * np.maximum(w, 0.0)) @ V.T
    return out, worst
