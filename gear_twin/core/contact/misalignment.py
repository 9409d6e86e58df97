"""Misalignment in the gap field, the load distribution along the face and K_Hβ.

Gap term of a lead slope deviation
----------------------------------
A lead (helix) slope deviation f (m, *along the line of action over the common face width
b*, as ISO 6336-1 / ISO 1328 state F_β, f_Hβ and f_ma) tilts the gap between the flanks
linearly along the face. In the normal direction of the LTCA (× cos β_b) it adds

    Δg(z) = cos β_b · f · z / b,      z ∈ [−b/2, b/2] from mid-face,               (1)

zero at mid-face: **the gap datum is the aligned pair's** (DESIGN.md §4: the approach Z is
measured from the unmodified, aligned conjugate position, as for every other flank
deviation), so the secant stiffness F/Z of Eq. 21 that the dynamics take is the one about
the aligned datum. An earlier version shifted Δg by cos β_b |f|/2 so that its minimum was
zero; that added the same constant to Z and cut the secant stiffness by a datum choice
(27–43 % at 10–20 µm, 200–250 N·m) that the physics does not have. The tangent dF/dZ and
the loads do not depend on the datum (a constant gap offset moves Z by that constant and
changes nothing else; tested). Under edge loading at light load (the contact has left part
of the face: e.g. f ≥ 30 µm at 100 N·m on the unmodified pair) every secant depends on its
datum; there the datum-free tangent (``ltca.stiffness_definition: tangent``) is the
consistent choice (docs/misalignment.md §1).
**Sign:** f > 0 opens the gap towards z = +b/2, so the load moves to the end z = −b/2.

The slope of the LTCA is the sum (all along the line of action, m over b)

    f(T) = f_ma + f_Hβ + C_β + s_sh · T                                           (2)

with f_ma the mesh misalignment, f_Hβ the helix slope deviation of the pinion, C_β the
lead slope correction (a design variable, :attr:`Modification.lead_slope`, the same sign
convention: C_β = −f cancels a deviation f) and s_sh (m per N·m of pinion torque) the
shafts' static tilt under load from the 12-DOF model (:func:`shaft_slope_per_Nm`): with
the static state x of :meth:`DynamicModel.static_state` at the mean mesh stiffness, a
point at face z of gear i moves by θ_i × (z e_z) = z (θ_yi, −θ_xi, 0); its component on
the transverse line of action t = (sin φ, cos φ, 0), pinion minus gear, is the approach
z·[(θ_y1 − θ_y2) sin φ − (θ_x1 − θ_x2) cos φ]; the gap slope is minus its value at z = b:

    s_sh · T = −b [(θ_y1 − θ_y2) sin φ − (θ_x1 − θ_x2) cos φ].                     (3)

(The blanks' translations on their bearings are uniform along the face: no slope.)

Load distribution and face load factor
--------------------------------------
At every mesh position the cell loads are summed per face bin i (axial width Δz = b/N of
the grid) and divided by Δz: the line load w_k(z_i) (N/m, normal). Its mean over the mesh
cycle w(z_i) is the load distribution along the face (∫ w dz = F_n), and

    K_Hβ,LTCA = max_i w(z_i) / mean_i w(z_i)                                        (4)

is the LTCA face load factor (mean = F_n / b), compared against ISO 6336-1 method C in
:mod:`gear_twin.core.contact.iso_khb`. The contact pattern is the largest Hertz pressure
(Pa) over the cycle on a (roll × face) raster of the pinion flank.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.pair import GearPair
>>> pair = GearPair(load_config())
>>> mis = Misalignment(f_ma=20e-6)
>>> res = pair.ltca((0.0, 0.0), [300.0], misalignment=mis)[0]
>>> dist = face_load(res, pair.compliance)
>>> bool(dist.khb > 1.2), bool(dist.line_load[0] > dist.line_load[-1])  # load at z = -b/2
(True, True)
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.errors import GearTwinError
from gear_twin.units import MM, MPA, UM, to_mm, to_um

__all__ = [
    "FaceLoad",
    "Misalignment",
    "contact_pattern",
    "face_load",
    "face_load_of",
    "lead_gap",
    "misalignment_from_config",
    "shaft_slope_per_Nm",
]

#: largest lead slope (deviation, correction or their sum) the gap model admits (m over b)
MAX_SLOPE = 1e-3
#: roll bins of the contact pattern raster
PATTERN_ROLL_BINS = 16
_FACE_BINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def check_slope(name: str, value: float) -> float:
    """``value`` (m) if finite and |value| <= MAX_SLOPE, else a GearTwinError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise GearTwinError(f"{name} = {value!r}: must be a finite length (m)")
    if abs(value) > MAX_SLOPE:
        raise GearTwinError(f"{name} = {to_um(value):g} um: must be within "
                            f"+-{to_um(MAX_SLOPE):g} um")
    return float(value)


@dataclass(frozen=True)
class Misalignment:
    """Lead slope deviations of the mesh (m over the face, along the line of action; the
    sign convention of Eq. 1): mesh misalignment ``f_ma``, helix slope deviation ``f_hb``
    and the shafts' static tilt ``shaft_per_Nm`` (m per N·m of pinion torque, Eq. 3)."""

    f_ma: float = 0.0
    f_hb: float = 0.0
    shaft_per_Nm: float = 0.0

    def __post_init__(self) -> None:
        check_slope("misalignment.f_ma", self.f_ma)
        check_slope("misalignment.f_hb", self.f_hb)
        if not math.isfinite(self.shaft_per_Nm):
            raise GearTwinError(f"misalignment.shaft_per_Nm = {self.shaft_per_Nm!r}: "
                                f"must be finite")

    def slope(self, torque_Nm: float, correction: float = 0.0) -> float:
        """f(T) of Eq. 2 (m): deviations + ``correction`` C_β + the shafts' tilt at T."""
        return self.f_ma + self.f_hb + correction + self.shaft_per_Nm * float(torque_Nm)

    @property
    def load_dependent(self) -> bool:
        return self.shaft_per_Nm != 0.0

    def key(self) -> tuple[float, float, float]:
        return (float(self.f_ma), float(self.f_hb), float(self.shaft_per_Nm))

    def shifted(self, d_f_ma: float) -> Misalignment:
        """The same misalignment with ``d_f_ma`` (m) added to f_ma."""
        return Misalignment(self.f_ma + d_f_ma, self.f_hb, self.shaft_per_Nm)

    def to_dict(self) -> dict:
        return {"f_ma_um": to_um(self.f_ma), "f_hb_um": to_um(self.f_hb),
                "shaft_um_per_Nm": to_um(self.shaft_per_Nm)}


def lead_gap(geo, face: np.ndarray, slope: float) -> np.ndarray:
    """Δg(z) of Eq. 1 (m, normal) at the face positions ``face`` (m from mid-face): zero
    at mid-face (the aligned datum), negative towards the closed end."""
    b = geo.common_face_width
    return math.cos(geo.base_helix_angle) * slope * np.asarray(face) / b


def shaft_slope_per_Nm(model, k_mesh: float) -> float:
    """s_sh of Eq. 3 (m per N·m): the gap slope over b from the static tilts of the
    12-DOF ``model`` (:class:`~gear_twin.core.dynamics.model.DynamicModel`) at the mesh
    stiffness ``k_mesh`` (N/m) under 1 N·m of pinion torque (the static model is linear)."""
    xr = model.static_state(1.0, float(k_mesh))[:model.reduced_mass.size]
    x = model.reduced_matrices()["T"] @ xr
    phi = model.geo.working_pressure_angle
    b = model.geo.common_face_width
    dtx, dty = x[3] - x[9], x[4] - x[10]
    return float(-b * (dty * math.sin(phi) - dtx * math.cos(phi)))


def misalignment_from_config(cfg, geo, model=None) -> Misalignment:
    """The nominal :class:`Misalignment` of ``cfg.misalignment`` (the shafts' tilt from
    the 12-DOF static solution at the ISO 6336-1 mesh stiffness c_γα·b when
    ``shaft_deflection`` is on; ``model`` may be given to reuse one)."""
    mc = cfg.misalignment
    shaft = 0.0
    if mc.shaft_deflection:
        if model is None:
            model = DynamicModel(cfg, geo)
        shaft = shaft_slope_per_Nm(model, iso_mesh_stiffness(geo))
    return Misalignment(mc.f_ma, mc.f_hb, shaft)


def iso_mesh_stiffness(geo) -> float:
    """c_γα · b (N/m, ISO 6336-1 method B per unit face width times the face width)."""
    return geo.iso6336().mesh_stiffness_alpha / (MM * UM) * geo.common_face_width


# --------------------------------------------------------------------------- distribution
@dataclass(frozen=True, eq=False)
class FaceLoad:
    """Load distribution along the face (Eq. 4): bin centres ``face`` (m from mid-face),
    cycle-mean line load ``line_load`` (N/m, normal), its maximum over the cycle per bin
    ``line_load_max`` (N/m) and K_Hβ = max / mean of the cycle mean."""

    face: np.ndarray
    line_load: np.ndarray
    line_load_max: np.ndarray
    khb: float
    peak_face: float

    def to_dict(self) -> dict:
        return {"face_mm": [to_mm(v) for v in self.face],
                "line_load_N_per_mm": [float(v) * MM for v in self.line_load],
                "line_load_max_N_per_mm": [float(v) * MM for v in self.line_load_max],
                "khb": self.khb, "peak_face_mm": to_mm(self.peak_face)}


def face_load(res, comp) -> FaceLoad:
    """The :class:`FaceLoad` of an LTCA result ``res`` on its compliance ``comp``."""
    return face_load_of(res.loads, comp)


def _face_bins(comp):
    """(flat bin index, share) of each cell's two face bins, cached per compliance: a cell
    (width <= dz, rolling cells straddle two bins) shares its load between the face bins
    it overlaps, by overlap; padded cells -> bin ppl (dropped)."""
    out = _FACE_BINS.get(comp)
    if out is None:
        ppl = comp.grid.points_per_line
        dz = comp.grid.cell_width
        b = comp.geometry.common_face_width
        n = comp.mask.shape[0]
        width = comp.length * math.cos(comp.geometry.base_helix_angle)
        lo = (comp.face - width / 2 + b / 2) / dz
        k0 = np.clip(np.floor(lo + 1e-9).astype(int), 0, ppl - 1)
        share = np.clip((k0 + 1 - lo) * dz / np.maximum(width, 1e-300), 0.0, 1.0)
        out = []
        for k, frac in ((k0, share), (np.minimum(k0 + 1, ppl - 1), 1.0 - share)):
            idx = np.where(comp.mask, k, ppl)
            out.append(((np.arange(n)[:, None] * (ppl + 1) + idx).ravel(), frac))
        out = _FACE_BINS[comp] = tuple(out)
    return out


def face_load_of(loads: np.ndarray, comp) -> FaceLoad:
    """The :class:`FaceLoad` of cell loads ``loads`` (N, (n, m) as ``comp.mask``)."""
    ppl = comp.grid.points_per_line
    dz = comp.grid.cell_width
    b = comp.geometry.common_face_width
    n = comp.mask.shape[0]
    p = np.where(comp.mask, loads, 0.0)
    w = np.zeros(n * (ppl + 1))
    for flat, frac in _face_bins(comp):
        w += np.bincount(flat, weights=(p * frac).ravel(), minlength=n * (ppl + 1))
    w = w.reshape(n, ppl + 1)[:, :ppl] / dz
    mean = w.mean(axis=0)
    face = -b / 2 + (np.arange(ppl) + 0.5) * dz
    k = int(np.argmax(mean))
    return FaceLoad(face=face, line_load=mean, line_load_max=w.max(axis=0),
                    khb=float(mean.max() / mean.mean()), peak_face=float(face[k]))


def contact_pattern(res, comp, roll_bins: int = PATTERN_ROLL_BINS) -> dict:
    """Contact pattern: the largest Hertz pressure (MPa) over the mesh cycle per (roll bin
    along the path of contact, face bin) of the pinion flank; rows = roll from the start
    of active profile (SAP) to the tip, columns = face bins from z = −b/2."""
    if roll_bins < 1:
        raise GearTwinError(f"roll_bins = {roll_bins}: must be >= 1")
    geo = comp.geometry
    s_a, s_e = geo.path_of_contact
    ppl = comp.grid.points_per_line
    m = comp.mask
    r = np.clip(((comp.roll[m] - s_a) / (s_e - s_a) * roll_bins).astype(int), 0,
                roll_bins - 1)
    out = np.zeros((roll_bins, ppl))
    np.maximum.at(out, (r, comp.face_index[m]), res.pressure[m])
    edges = s_a + (s_e - s_a) * (np.arange(roll_bins) + 0.5) / roll_bins
    return {"roll_mm": [to_mm(v) for v in edges],
            "radius_mm": [to_mm(math.hypot(geo.base_radius[0], v)) for v in edges],
            "max_pressure_MPa": (out / MPA).tolist(),
            "loaded_fraction": float((out > 0).mean())}
