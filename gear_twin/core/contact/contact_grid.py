"""Contact lines of a helical pair in the plane of action, discretised into cells.

The plane of action is tangent to both base cylinders. A point in it is given by

* ``roll`` s (m): distance along the transverse line of action from T1, the tangent point
  of the pinion's base circle (a pinion flank point at roll s lies at radius
  ``sqrt(r_b1^2 + s^2)``, see :mod:`gear_twin.core.geometry`);
* ``face`` z (m): axial position from the middle of the common face width b.

The theoretical contact line of tooth pair j at pinion rotation φ (rigid, unloaded,
unmodified flanks) is the straight line

    s_j(z) = s_A + (phase + j) · p_bt − (z + b/2) · tan(β_b),   phase = φ z1 / (2π) mod 1,

inclined by the base helix angle β_b to the axis (the same inclination for either hand; the
hand only mirrors z). The zone of action is s_A <= s <= s_E (start and end of the path of
contact) and |z| <= b/2. Rotating the pinion by one angular pitch 2π/z1 (one mesh cycle)
moves every line by one transverse base pitch p_bt, so pair j at phase 1 is pair j+1 at
phase 0.

Each line is cut into cells of axial width Δz = b / N (N = ``points_per_line``). The
cells **roll with the contact lines** (``LAYOUT = "rolling"``): at phase φ the cell
boundaries are z = −b/2 + (i + f(φ)) Δz, i = −1 .. N − 1, with f = (φ p_bt / (Δz tan β_b))
mod 1, so every cell keeps its roll s while the line moves and the cells sit at the
same roll stations at every mesh position; the cells cut by the face ends (|z| <= b/2)
are clipped there (N or N + 1 cells per line). A cell is also clipped to the part of it
that lies in the zone of action (s_A <= s <= s_E): its ``width`` is that axial extent,
its centre (``face``, ``roll``) the middle of it and its ``length`` along the contact
line width / cos(β_b). ``face_index`` is the fixed face bin ⌊(z + b/2) / Δz⌋ of the
centre (0 .. N − 1: face-load bins, face-end cells). Slivers narrower than
``MIN_CELL_FRACTION`` Δz are dropped.

Why rolling: with cells at fixed axial positions (``LAYOUT = "fixed"``, the grid before)
the pattern of roll stations repeats N/ε_β times per mesh cycle, and everything fixed in
roll (the tip relief's start, the path ends, the profile's compliance) is sampled
differently at each phase: a spurious TVMS harmonic at N/ε_β (the 9th at N = 24, the
6th at N = 16) that the 10.4 kHz mode amplifies, so the Eq. 34 objective oscillated with
N (docs/ltca-tvms.md §5). With rolling cells that pattern is the same at every phase;
what moves across the cells is fixed in face (the crown's patch edges), which the
partial contact of a cell (:mod:`gear_twin.core.contact.partial_contact`) integrates.
Clipping (instead of keeping or dropping cells whole) keeps the contact length, and with
it the stiffness, continuous in the mesh phase. A spur pair (β_b = 0) keeps fixed cells.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> grid = ContactGrid.build(GearGeometry.from_config(load_config()), 48, 24)
>>> len(grid.positions)
48
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gear_twin.core.geometry import GearGeometry
from gear_twin.errors import GearTwinError

#: clipped cells narrower than this fraction of the nominal axial width are dropped
MIN_CELL_FRACTION = 1e-3
#: cell layout: "rolling" (cell boundaries move with the contact lines, module docstring)
#: or "fixed" (cells at fixed axial positions; the grid before, for the study of
#: docs/ltca-tvms.md §5)
LAYOUT = "rolling"


@dataclass(frozen=True, eq=False)
class MeshPosition:
    """Contact cells of all tooth pairs in mesh at one pinion rotation.

    Arrays have one entry per cell in contact (unloaded theoretical contact).
    """

    phase: float            # fraction of the mesh cycle, [0, 1)
    pinion_angle: float     # rad, phase * 2π / z1
    roll: np.ndarray        # (N,) m, from T1 along the transverse line of action
    face: np.ndarray        # (N,) m, from mid-face
    length: np.ndarray      # (N,) m, cell length along the contact line
    width: np.ndarray       # (N,) m, axial width of the (clipped) cell
    pair: np.ndarray        # (N,) int, tooth-pair index j (increases toward the pinion tip)
    face_index: np.ndarray  # (N,) int, cell index i along the face, 0 .. points_per_line-1

    @property
    def n_cells(self) -> int:
        return int(self.roll.size)

    @property
    def pairs(self) -> np.ndarray:
        """Distinct tooth-pair indices in mesh, sorted."""
        return np.unique(self.pair)


@dataclass(frozen=True, eq=False)
class ContactGrid:
    """All mesh positions of one mesh cycle (pinion rotation 0 .. 2π/z1)."""

    geometry: GearGeometry
    n_positions: int
    points_per_line: int
    positions: tuple[MeshPosition, ...]

    @property
    def phases(self) -> np.ndarray:
        return np.array([p.phase for p in self.positions])

    @property
    def max_cells(self) -> int:
        return max(p.n_cells for p in self.positions)

    @property
    def cell_width(self) -> float:
        """Nominal axial width Δz of a cell (m); clipped cells are narrower (``width``)."""
        return self.geometry.common_face_width / self.points_per_line

    def padded(self) -> dict[str, np.ndarray]:
        """Cells of all positions in fixed-size arrays (positions × max_cells) with a mask,
        for batched solvers: keys roll, face, length, width, pair, face_index, mask
        (padding: zeros, pair -10**6, face_index -1)."""
        n, m = self.n_positions, self.max_cells
        out = {k: np.zeros((n, m)) for k in ("roll", "face", "length", "width")}
        out["pair"] = np.full((n, m), -10**6, dtype=int)
        out["face_index"] = np.full((n, m), -1, dtype=int)
        out["mask"] = np.zeros((n, m), dtype=bool)
        for k, pos in enumerate(self.positions):
            c = pos.n_cells
            out["roll"][k, :c] = pos.roll
            out["face"][k, :c] = pos.face
            out["length"][k, :c] = pos.length
            out["width"][k, :c] = pos.width
            out["pair"][k, :c] = pos.pair
            out["face_index"][k, :c] = pos.face_index
            out["mask"][k, :c] = True
        return out

    @staticmethod
    def build(geo: GearGeometry, n_positions: int, points_per_line: int) -> ContactGrid:
        """Discretise one mesh cycle into ``n_positions`` equally spaced pinion rotations."""
        return _build(geo, int(n_positions), int(points_per_line))


@lru_cache(maxsize=32)
def _build(geo: GearGeometry, n_positions: int, points_per_line: int) -> ContactGrid:
    if n_positions < 1 or points_per_line < 1:
        raise GearTwinError(f"n_positions = {n_positions}, points_per_line = "
                            f"{points_per_line}: both must be >= 1")
    s_a, s_e = geo.path_of_contact
    p_bt = geo.transverse_base_pitch
    b = geo.common_face_width
    tan_bb = math.tan(geo.base_helix_angle)
    dz = b / points_per_line
    rolling = LAYOUT == "rolling" and tan_bb > 0
    cos_bb = math.cos(geo.base_helix_angle)
    # pair indices whose line can intersect the zone for any phase in [0, 1)
    j_min = int(math.floor(-(b * tan_bb) / p_bt)) - 1
    j_max = int(math.ceil((s_e - s_a) / p_bt)) + 1
    positions = []
    z1 = geo.teeth[0]
    for k in range(n_positions):
        phase = k / n_positions
        if rolling:
            # cell boundaries move with the contact lines: the same roll stations at every
            # phase; cells cut by the face ends are clipped there
            f = (phase * p_bt / (tan_bb * dz)) % 1.0
            lo = -b / 2 + (np.arange(-1, points_per_line) + f) * dz
            hi = np.minimum(lo + dz, b / 2)
            lo = np.maximum(lo, -b / 2)
        else:
            lo = -b / 2 + np.arange(points_per_line) * dz       # cell i spans [lo_i, lo_i + dz]
            hi = lo + dz
        rolls, faces, widths, pairs, idx = [], [], [], [], []
        for j in range(j_min, j_max + 1):
            s0 = s_a + (phase + j) * p_bt          # roll of the line at z = -b/2
            if tan_bb > 0:
                # s = s0 - (z + b/2) tan(beta_b) in [s_a, s_e]  <=>  z in [z_in, z_out]
                z_in = (s0 - s_e) / tan_bb - b / 2
                z_out = (s0 - s_a) / tan_bb - b / 2
                a = np.maximum(lo, z_in)
                e = np.minimum(hi, z_out)
            else:  # spur: the line is parallel to the axis, the whole line is in or out
                inside_line = s_a <= s0 <= s_e
                a = lo if inside_line else hi
                e = hi
            w = e - a
            keep = w > MIN_CELL_FRACTION * dz
            if keep.any():
                zc = 0.5 * (a + e)[keep]
                rolls.append(s0 - (zc + b / 2) * tan_bb)
                faces.append(zc)
                widths.append(w[keep])
                pairs.append(np.full(int(keep.sum()), j))
                idx.append(np.clip(np.floor((zc + b / 2) / dz).astype(int), 0,
                                   points_per_line - 1))
        roll = np.concatenate(rolls)
        width = np.concatenate(widths)
        positions.append(MeshPosition(
            phase=phase, pinion_angle=phase * 2 * math.pi / z1, roll=roll,
            face=np.concatenate(faces), length=width / cos_bb, width=width,
            pair=np.concatenate(pairs), face_index=np.concatenate(idx)))
    return ContactGrid(geo, n_positions, points_per_line, tuple(positions))
