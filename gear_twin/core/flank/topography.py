"""A flank given as numbers: a topography grid, or a profile and a lead chart.

:class:`Topography` holds a transverse relief (m, + = material removed, the convention of
:mod:`gear_twin.core.flank.sheet`) on a rectangular (roll length × face) grid;
:meth:`Topography.normal_deviation` is a callable D_n(roll, face) with the signature of
:class:`~gear_twin.core.flank.deviation.DeviationModel`, so a measured flank can stand
where a generated one stands (the LTCA gaps: :mod:`gear_twin.core.optimize.measured`).

Between the grid points the relief is the bicubic interpolating spline; outside (a measuring machine evaluates
L_α and L_β only, not the whole active flank) it is extended linearly from the edge
(value and slope): the ``extrapolated`` share says how much of the active flank that is.

:func:`from_charts` builds a topography from one profile trace P(ξ) (at face z_P) and one
lead trace L(z) (at roll ξ_L), separably:

    R(ξ, z) = P(ξ) + L(z) − P(ξ_L)                                          (1)

exact for a relief that is a sum of a profile and a lead term (a pure profile
modification plus a lead crown), an approximation for the helical generated crown (its
lead curve changes slightly with the diameter; the error is in the test). The two traces
must agree where they cross, P(ξ_L) = L(z_P), to :data:`CROSSING_TOLERANCE`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RectBivariateSpline

from gear_twin.errors import DataError
from gear_twin.units import to_mm, to_um

#: largest disagreement (m) of a profile and a lead trace where they cross
CROSSING_TOLERANCE = 0.5e-6


def _interp_extrap(x: np.ndarray, xp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices i and weights w such that f(x) = (1 − w) f[i] + w f[i + 1], linear
    inside [xp[0], xp[-1]] and linearly extended outside."""
    i = np.clip(np.searchsorted(xp, x) - 1, 0, xp.size - 2)
    w = (x - xp[i]) / (xp[i + 1] - xp[i])
    return i, w


@dataclass(frozen=True, eq=False)
class Topography:
    """Transverse relief ``relief_t`` (n_roll, n_face) m on the grid ``roll`` (n_roll,)
    m × ``face`` (n_face,) m of the pinion flank ``flank``; ``cos_bb`` = cos β_b (normal =
    transverse × cos β_b); ``source`` says where it came from."""

    roll: np.ndarray
    face: np.ndarray
    relief_t: np.ndarray
    cos_bb: float
    flank: str = "drive"
    source: str = "topography"

    def __post_init__(self) -> None:
        r, z, v = self.roll, self.face, self.relief_t
        if r.ndim != 1 or z.ndim != 1 or r.size < 2 or z.size < 2 or v.shape != (r.size, z.size):
            raise DataError(f"flank topography: a grid of >= 2 x 2 points is needed, got "
                            f"{r.size} roll x {z.size} face values for {v.shape} reliefs")
        if np.any(np.diff(r) <= 0) or np.any(np.diff(z) <= 0):
            raise DataError("flank topography: roll_length_mm and face_mm must each form a "
                            "strictly increasing grid")
        if not np.all(np.isfinite(v)):
            raise DataError("flank topography: relief_um holds NaN or inf")

    def relief(self, roll, face) -> np.ndarray:
        """Transverse relief (m) at ``roll`` (m) and ``face`` (m): the bicubic
        interpolating spline of the grid (bilinear on a grid with fewer than 4 points in a
        direction), extended linearly (value and slope at the edge) outside it."""
        roll, face = np.broadcast_arrays(np.asarray(roll, float), np.asarray(face, float))
        sp = self._spline()
        rc = np.clip(roll, self.roll[0], self.roll[-1])
        fc = np.clip(face, self.face[0], self.face[-1])
        v = sp(rc, fc, grid=False)
        out_r, out_f = rc != roll, fc != face
        if np.any(out_r):
            v = v + np.where(out_r, sp(rc, fc, dx=1, grid=False) * (roll - rc), 0.0)
        if np.any(out_f):
            v = v + np.where(out_f, sp(rc, fc, dy=1, grid=False) * (face - fc), 0.0)
        return v

    def _spline(self):
        sp = self.__dict__.get("_sp")
        if sp is None:
            kx, ky = min(3, self.roll.size - 1), min(3, self.face.size - 1)
            sp = RectBivariateSpline(self.roll, self.face, self.relief_t, kx=kx, ky=ky, s=0)
            object.__setattr__(self, "_sp", sp)
        return sp

    def normal_deviation(self, roll, face) -> np.ndarray:
        """Normal deviation (m) at ``roll``, ``face``: the gap of this flank (a
        DeviationModel-like callable)."""
        return self.relief(roll, face) * self.cos_bb

    def extrapolated(self, roll_range: tuple[float, float], face_range: tuple[float, float]
                     ) -> float:
        """Share (0..1) of the rectangle roll_range × face_range outside the grid."""
        (r0, r1), (z0, z1) = roll_range, face_range
        inside_r = max(0.0, min(r1, self.roll[-1]) - max(r0, self.roll[0]))
        inside_z = max(0.0, min(z1, self.face[-1]) - max(z0, self.face[0]))
        return 1.0 - inside_r * inside_z / ((r1 - r0) * (z1 - z0))

    def covers(self, roll_range: tuple[float, float], face_range: tuple[float, float],
               slack: float = 1e-6) -> str | None:
        """None if the grid covers roll_range × face_range (to ``slack`` m), else the
        column and range it misses (for a one-line error)."""
        (r0, r1), (z0, z1) = roll_range, face_range
        if self.roll[0] > r0 + slack or self.roll[-1] < r1 - slack:
            return (f"roll_length_mm spans {to_mm(self.roll[0]):.3f}..{to_mm(self.roll[-1]):.3f}"
                    f" mm: must cover the profile evaluation range {to_mm(r0):.3f}.."
                    f"{to_mm(r1):.3f} mm")
        if self.face[0] > z0 + slack or self.face[-1] < z1 - slack:
            return (f"face_mm spans {to_mm(self.face[0]):.3f}..{to_mm(self.face[-1]):.3f} mm: "
                    f"must cover the lead evaluation range {to_mm(z0):.3f}..{to_mm(z1):.3f} mm")
        return None

    def max_relief_um(self) -> float:
        """Largest |relief| on the grid (µm)."""
        return float(np.max(np.abs(to_um(self.relief_t))))


def from_charts(profile_roll: np.ndarray, profile_relief: np.ndarray, profile_face: float,
                lead_face: np.ndarray, lead_relief: np.ndarray, lead_roll: float,
                cos_bb: float, flank: str = "drive") -> Topography:
    """The separable topography (1) of a profile trace (roll (n,) m, relief (n,) m at face
    ``profile_face``) and a lead trace (face (m,) m, relief (m,) m at roll ``lead_roll``).
    Raises DataError if a trace is too short or they disagree where they cross."""
    pr, pv = np.asarray(profile_roll, float), np.asarray(profile_relief, float)
    lz, lv = np.asarray(lead_face, float), np.asarray(lead_relief, float)
    for name, x in (("profile", pr), ("lead", lz)):
        if x.size < 2 or np.any(np.diff(x) <= 0):
            raise DataError(f"{name} trace: needs >= 2 points with increasing "
                            f"{'roll_length_mm' if name == 'profile' else 'face_mm'}")
    i, w = _interp_extrap(np.array([lead_roll]), pr)
    p_cross = float((1 - w[0]) * pv[i[0]] + w[0] * pv[i[0] + 1])
    j, u = _interp_extrap(np.array([profile_face]), lz)
    l_cross = float((1 - u[0]) * lv[j[0]] + u[0] * lv[j[0] + 1])
    if not math.isfinite(p_cross) or abs(p_cross - l_cross) > CROSSING_TOLERANCE:
        raise DataError(f"relief_um: the profile trace ({to_um(p_cross):.3f} um) and the "
                        f"lead trace ({to_um(l_cross):.3f} um) disagree by more than "
                        f"{to_um(CROSSING_TOLERANCE):g} um where they cross "
                        f"(roll {to_mm(lead_roll):.3f} mm, face {to_mm(profile_face):.3f} mm)")
    grid = pv[:, None] + lv[None, :] - p_cross
    return Topography(pr, lz, grid, float(cos_bb), flank, "profile and lead charts")
