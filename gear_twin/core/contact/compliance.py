"""Tooth compliance of a helical pair at the contact cells of every mesh position.

Built ONCE per (geometry, positions per mesh cycle, points per contact line, model
options) and cached (in-memory LRU, plus an optional on-disk ``.npz`` cache): the
compliance depends on the geometry and the mesh position, never on the modification or
the load. Everything is in the **normal direction** of the flank: entry C[i, j] is the
deflection (m) along the flank normal at cell i per unit normal force (N) at cell j. For
each gear k (pinion 0, gear 1) and each pair of cells (i, j) of the same tooth pair

    C_ij = Σ_k  B_k(r_ki, r_kj) · W_k(cell_i, cell_j)                              (1)

with B_k (m²/N) the unit-axial-width slice + foundation compliance of the tooth between the
two cells' radii (Eqs. 2-3, :mod:`gear_twin.core.contact.tooth_beam`, on the rack-generated
tooth of :mod:`gear_twin.core.contact.tooth_profile`) and W_k (1/m) the Pasternak coupling
along the face width (Eq. 4, :mod:`gear_twin.core.contact.face_coupling`). B is a Gram
matrix of the unit-load functions plus a PSD quadratic form, W is PD, so by the Schur
product theorem B ∘ W is PSD (PD when diag B > 0). The beam part of B (bending, shear,
axial) carries the factor ``beam_compliance_factor``. Adjacent tooth pairs a and a ± 1 are
coupled through the body: a share κ (``rim_coupling``) of the foundation form F_k of Eq. (3)
is common to neighbouring teeth,

    C_ij = κ Σ_k  F_k(r_ki, r_kj) · W_k(cell_i, cell_j)     (|pair_i − pair_j| = 1)      (5)

and pairs further apart are uncoupled. Over all cells of a position this is T ∘ F ∘ W plus
the PSD diagonal blocks, T the tridiagonal pair matrix (1 on, κ beside the diagonal),
which is PSD for |κ| <= 1/2 whatever the number of pairs: C stays PSD. The coupling is what
the FE shows (docs/fe-compliance.md: with the FE's rim coupling off, its relative TVMS
ripple is the uncoupled slice model's). The model and its ISO 6336-1 comparison are
derived in docs/ltca-tvms.md; the four free parameters are calibrated to the FE tooth
compliance (docs/fe-compliance.md). The options are the config's ``slice_compliance``
section itself (:class:`~gear_twin.config.schema.ComplianceOptions`; defaults and
limits in :mod:`gear_twin.limits`).

Contact (Hertz) data stored per cell for :mod:`gear_twin.core.contact.ltca`: the effective
normal radius R = ρ_n1 ρ_n2 / (ρ_n1 + ρ_n2) with ρ_n = ρ_t / cos β_b
(:mod:`gear_twin.core.contact.hertz`), the cell length along the contact line, and the datum
depths d_k = half the normal tooth thickness at the contact point (Weber's centre-line
datum, consistent with Eq. 2 whose beam axis is the centre-line).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> comp = ToothCompliance.build(GearGeometry.from_config(load_config()), 48, 24)
>>> comp.C.shape[0], bool(np.allclose(comp.C, comp.C.transpose(0, 2, 1)))
(48, True)
"""
from __future__ import annotations

import hashlib
import io
import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from gear_twin.config.schema import ComplianceOptions
from gear_twin.core.contact.contact_grid import ContactGrid
from gear_twin.core.contact.face_coupling import face_kernel
from gear_twin.core.contact.hertz import (
    contact_modulus,
    effective_radius,
    normal_curvature_radii,
)
from gear_twin.core.contact.tooth_beam import (
    BeamIntegrals,
    LoadPoint,
    load_points,
    sainsot_coefficients,
    unit_width_parts,
)
from gear_twin.core.contact.tooth_profile import tooth_profile
from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError
from gear_twin.limits import SAINSOT_HF_RANGE
from gear_twin.runtime.memory import require_memory
from gear_twin.runtime.securefile import atomic_write, read_capped, seal, unseal

__all__ = [
    "ComplianceOptions",
    "ToothCompliance",
    "build_compliance",
    "clear_cache",
    "options_of",
]

#: peak memory of a build / (positions x cells^2 x 8 bytes), measured 21.6 (96 and 192
#: positions x 139 cells); :func:`gear_twin.runtime.memory.require_memory` checks it first
COMPLIANCE_PEAK_FACTOR = 22
MODEL_VERSION = 3                # bump when the model changes (on-disk cache key)


# --------------------------------------------------------------------------- compliance
@dataclass(frozen=True, eq=False)
class ToothCompliance:
    """Compliance and contact data of every mesh position, padded to a fixed size.

    Arrays are (n_positions, max_cells[, max_cells]); ``mask`` marks real cells.
    ``C`` is the tooth compliance (normal direction, m/N), symmetric positive definite on
    the real cells and block diagonal over tooth pairs; padded rows/columns are zero.
    ``radius_eff`` (m), ``depth`` (2, n, m) (m), ``length`` (m) are the Hertz data of
    each cell. ``components`` holds the diagonal of each part (m/N) for reports.
    """

    grid: ContactGrid
    C: np.ndarray
    mask: np.ndarray
    roll: np.ndarray
    face: np.ndarray
    length: np.ndarray
    pair: np.ndarray
    face_index: np.ndarray
    radius_eff: np.ndarray
    depth: np.ndarray
    youngs_modulus: float
    poisson_ratio: float
    options: ComplianceOptions
    components: dict = field(default_factory=dict, repr=False)

    @property
    def geometry(self) -> GearGeometry:
        return self.grid.geometry

    @property
    def n_positions(self) -> int:
        return self.C.shape[0]

    @property
    def max_cells(self) -> int:
        return self.C.shape[1]

    @property
    def phases(self) -> np.ndarray:
        return self.grid.phases

    @property
    def contact_modulus(self) -> float:
        E, nu = self.youngs_modulus, self.poisson_ratio
        return contact_modulus(E, nu, E, nu)

    @staticmethod
    def build(geo: GearGeometry, n_positions: int, points_per_line: int,
              options: ComplianceOptions | None = None,
              disk_cache: bool | str | None = None) -> ToothCompliance:
        """Cached constructor (see :func:`build_compliance`)."""
        return build_compliance(geo, n_positions, points_per_line, options, disk_cache)



def _hf_of(geo: GearGeometry, gear: int, solid_hf: float) -> float:
    bore = geo.pair.bore_diameter[gear]
    rf = geo.root_radius[gear]
    if bore <= 0:
        return solid_hf
    return float(np.clip(rf / (bore / 2), *SAINSOT_HF_RANGE))



def options_of(section: ComplianceOptions | None) -> ComplianceOptions:
    """The options of a config's ``slice_compliance`` section (it *is* a
    :class:`ComplianceOptions`; None: the defaults)."""
    return section if section is not None else ComplianceOptions()



def _disk_path(key: str, disk_cache) -> Path:
    if isinstance(disk_cache, (str, os.PathLike)):
        root = Path(disk_cache)
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "gear_twin"
    return root / f"compliance-{key}.npz"



def _cache_key(geo: GearGeometry, n_positions: int, ppl: int,
               opts: ComplianceOptions) -> str:
    text = repr((MODEL_VERSION, geo.pair, geo.material, geo.rack, n_positions, ppl, opts))
    return hashlib.sha256(text.encode()).hexdigest()[:20]



def build_compliance(geo: GearGeometry, n_positions: int, points_per_line: int,
                     options: ComplianceOptions | None = None,
                     disk_cache: bool | str | None = None) -> ToothCompliance:
    """The :class:`ToothCompliance` of ``geo`` at ``n_positions`` mesh positions per mesh
    cycle and ``points_per_line`` cells per contact line, from an in-memory LRU cache
    keyed by the geometry values and options (build once, reuse for every modification
    and load). ``disk_cache``: True (``$XDG_CACHE_HOME/gear_twin``) or a folder to also
    keep the arrays on disk across processes (a bonus: the build is ~0.1 s).
    """
    opts = options or ComplianceOptions()
    args = (geo, int(n_positions), int(points_per_line), opts)
    if disk_cache:
        return _build_disk_cached(*args, disk_cache)
    return _build_cached(*args)



@lru_cache(maxsize=16)
def _build_cached(geo, n_positions, ppl, opts) -> ToothCompliance:
    return _build(geo, n_positions, ppl, opts)



def _build_disk_cached(geo, n_positions, ppl, opts, disk_cache) -> ToothCompliance:
    key = _cache_key(geo, n_positions, ppl, opts)
    path = _disk_path(key, disk_cache)
    grid = ContactGrid.build(geo, n_positions, ppl)
    if path.exists():
        try:   # a regular file of bounded size whose seal (this user's HMAC) verifies
            with np.load(io.BytesIO(read_capped(path, 1 << 30, "compliance cache")),
                         allow_pickle=False) as d:
                pad = grid.padded()
                arrays = [np.asarray(d[k], dtype=float) for k in ("C", "radius_eff", "depth")]
                if d["C"].shape[:2] == pad["mask"].shape and unseal(
                        str(d["seal"]), key.encode(), *(a.tobytes() for a in arrays)):
                    return ToothCompliance(
                        grid=grid, C=d["C"], mask=pad["mask"], roll=pad["roll"],
                        face=pad["face"], length=np.where(pad["mask"], pad["length"], 1.0),
                        pair=pad["pair"], face_index=pad["face_index"],
                        radius_eff=d["radius_eff"], depth=d["depth"],
                        youngs_modulus=geo.material.youngs_modulus,
                        poisson_ratio=geo.material.poisson_ratio, options=opts)
        except (OSError, KeyError, ValueError, GearTwinError):
            pass
    comp = _build_cached(geo, n_positions, ppl, opts)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: np.asarray(getattr(comp, k), dtype=float)
                  for k in ("C", "radius_eff", "depth")}
        tag = seal(key.encode(), *(a.tobytes() for a in arrays.values()))
        atomic_write(path, writer=lambda fh: np.savez(fh, seal=np.array(tag), **arrays),
                     perm=0o600)
    except (OSError, GearTwinError):
        pass
    return comp



def clear_cache() -> None:
    """Empty the in-memory cache (benchmarks measure the uncached build with it)."""
    _build_cached.cache_clear()



def foundation_is_psd(coefficients) -> bool:
    """True if Sainsot's (L*, M*, P*, Q*) give a positive semi-definite foundation form."""
    Lp, Mp, Pp, Qp = coefficients
    return bool(Lp * Pp >= 0.25 * Mp ** 2 and Pp * Qp >= 0 and Pp > 0)


def foundation_hf(geo: GearGeometry, k: int,
                  opts: ComplianceOptions = ComplianceOptions()) -> float:
    """Sainsot's h_f = r_f / r_int of gear ``k`` (``opts.solid_blank_hf`` for a solid blank)."""
    return _hf_of(geo, k, opts.solid_blank_hf)


def foundation(geo: GearGeometry, k: int, opts: ComplianceOptions = ComplianceOptions(),
               prof=None) -> np.ndarray:
    """Sainsot's foundation coefficients of gear ``k``; GearTwinError naming θ_f and h_f
    where their form is not positive semi-definite (the model cannot be built)."""
    prof = prof if prof is not None else tooth_profile(geo, k)
    hf = foundation_hf(geo, k, opts)
    found = sainsot_coefficients(prof.theta_root, hf)
    if not foundation_is_psd(found):
        raise GearTwinError(f"root half angle theta_f = {prof.theta_root:.4f} rad, h_f = "
                            f"{hf:.3f} (gear {k}): Sainsot's foundation form is not "
                            f"positive semi-definite there")
    return found


def _build(geo: GearGeometry, n_positions: int, ppl: int,
           opts: ComplianceOptions) -> ToothCompliance:
    grid = ContactGrid.build(geo, n_positions, ppl)
    pad = grid.padded()
    mask = pad["mask"]
    require_memory(COMPLIANCE_PEAK_FACTOR * mask.shape[0] * mask.shape[1] ** 2 * 8,
                   f"contact grid {n_positions} positions x {ppl} cells per line "
                   f"(ltca.positions_per_mesh_cycle / points_per_contact_line, --positions "
                   f"/ --points; {mask.shape[1]} cells per position)")
    roll, face = pad["roll"], pad["face"]
    E = geo.material.youngs_modulus
    nu = geo.material.poisson_ratio
    E_plane = E / (1 - nu ** 2)
    G = E / (2 * (1 + nu))
    cbb = math.cos(geo.base_helix_angle)
    tan_b = math.tan(geo.pair.helix_angle)
    Lroll = geo.line_of_action_length
    wid = np.where(mask, pad["width"], grid.cell_width)   # clipped axial cell widths
    n, m = mask.shape
    real = mask[:, :, None] & mask[:, None, :]
    same_pair = (pad["pair"][:, :, None] == pad["pair"][:, None, :]) & real
    next_pair = (np.abs(pad["pair"][:, :, None] - pad["pair"][:, None, :]) == 1) & real
    safe_roll = np.where(mask, roll, 0.5 * sum(geo.path_of_contact))
    C = np.zeros((n, m, m))
    comps = {}
    depth = np.zeros((2, n, m))
    plate = opts.section == "normal"
    for k in (0, 1):
        prof = tooth_profile(geo, k)
        rp = geo.pitch_radius[k]
        beam = BeamIntegrals.of(prof, E_plane, tan_b if plate else 0.0, rp)
        found = foundation(geo, k, opts, prof)
        rf = prof.root_radius
        cbf = math.cos(math.atan(tan_b * rf / rp)) if plate else 1.0
        Sf = 2 * rf * math.sin(prof.theta_root) * cbf
        rb = geo.base_radius[k]
        s_k = safe_roll if k == 0 else Lroll - safe_roll
        radius = np.sqrt(rb ** 2 + s_k ** 2)
        lp = load_points(prof, radius, cbb, tan_b, rp, opts.section)
        pi = LoadPoint(*(a[:, :, None] for a in (lp.h, lp.H, lp.c, lp.s, lp.y)))
        pj = LoadPoint(*(a[:, None, :] for a in (lp.h, lp.H, lp.c, lp.s, lp.y)))
        parts = unit_width_parts(beam, found, E, E_plane, G, Sf, rf, cbf, pi, pj)
        B = opts.beam_compliance_factor * (parts["bending"] + parts["shear"] + parts["axial"]) + \
            parts["foundation"]
        lam = opts.coupling_length_factor * (geo.tip_radius[k] - geo.root_radius[k])
        W = face_kernel(face[:, :, None], face[:, None, :], wid[:, :, None],
                        geo.face_width[k], lam, wid[:, None, :])
        Ck = np.where(same_pair, B * W, 0.0)
        if opts.rim_coupling:
            Ck += np.where(next_pair, opts.rim_coupling * parts["foundation"] * W, 0.0)
        C += Ck
        comps[f"gear{k}_diag"] = np.where(mask, np.einsum("kii->ki", Ck), 0.0)
        for name, part in parts.items():
            comps[f"gear{k}_{name}_unit_width_diag"] = \
                np.where(mask, np.einsum("kii->ki", part), 0.0)
        depth[k] = np.where(mask, lp.y if plate else lp.y * cbb, 1.0)
    C = 0.5 * (C + C.transpose(0, 2, 1))    # exact symmetry against rounding
    r1, r2 = normal_curvature_radii(geo, safe_roll)
    Reff = np.where(mask, effective_radius(r1, r2), 1.0)
    length = np.where(mask, pad["length"], 1.0)
    return ToothCompliance(grid=grid, C=C, mask=mask, roll=roll, face=face, length=length,
                           pair=pad["pair"], face_index=pad["face_index"],
                           radius_eff=Reff, depth=depth, youngs_modulus=E, poisson_ratio=nu,
                           options=opts, components=comps)
