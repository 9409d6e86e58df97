"""ISO 6336-1 method C face load factor K_Hβ, to compare with the LTCA's.

ISO 6336-1 method C (the same formulas as DIN 3990-1 §3.4) from the effective equivalent
misalignment F_βy (µm) and the mesh stiffness c_γβ (N/(mm·µm)), with F_m/b the mean
transverse tangential load per unit face width (N/mm; here K_A = K_v = 1, F_m = F_t):

    F_βx = |1.33 B1 f_sh + B2 f_ma|      (initial equivalent misalignment; B1 = B2 = 1,
                                            no lead correction; f_ma enters with its sign)
    y_β  = 0.15 F_βx, y_β <= 6 µm          (running-in, case-hardened steel)
    F_βy = F_βx − y_β
    K_Hβ = 1 + F_βy c_γβ / (2 F_m/b)       if that is <= 2,
    K_Hβ = sqrt(2 F_βy c_γβ / (F_m/b))     otherwise,

c_γβ = 0.85 c_γα from method B (:meth:`gear_twin.core.geometry.GearGeometry.iso6336`).
f_sh, the pinion shaft's bending misalignment, is given (µm; 0 by default: the LTCA's
shaft term is the 12-DOF tilt, :mod:`gear_twin.core.contact.misalignment`). The same
misalignment goes into the LTCA (``Misalignment(f_ma=...)``), whose K_Hβ is max/mean of
the cycle-mean line load (no running-in: it is compared with both F_βy and F_βx).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> geo = GearGeometry.from_config(load_config())
>>> r = iso_khb_method_c(geo, 400.0, f_ma=20e-6)
>>> round(r.to_dict()["F_betay_um"], 2), r.khb > 1
(17.0, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from gear_twin.errors import GearTwinError
from gear_twin.units import MM, UM, to_um

#: running-in allowance factor y_β / F_βx and its upper limit (µm), case-hardened steel
RUNNING_IN_FACTOR = 0.15
RUNNING_IN_MAX = 6e-6
#: ISO 6336-1 method C factor on the shaft bending misalignment f_sh
F_SH_FACTOR = 1.33


@dataclass(frozen=True)
class IsoKhb:
    """ISO 6336-1 method C K_Hβ and its inputs (SI, plus the ISO units in the names)."""

    torque_Nm: float
    f_ma: float
    f_sh: float
    F_betax: float
    y_beta: float
    F_betay: float
    c_gamma_beta: float        # N/(mm µm)
    line_load_N_per_mm: float  # F_m / b
    khb: float                 # with running-in (F_βy)
    khb_no_running_in: float   # with F_βx

    def to_dict(self) -> dict:
        return {"torque_Nm": self.torque_Nm, "f_ma_um": to_um(self.f_ma),
                "f_sh_um": to_um(self.f_sh), "F_betax_um": to_um(self.F_betax),
                "y_beta_um": to_um(self.y_beta), "F_betay_um": to_um(self.F_betay),
                "c_gamma_beta_N_per_mm_um": self.c_gamma_beta,
                "Fm_over_b_N_per_mm": self.line_load_N_per_mm,
                "khb_iso": self.khb, "khb_iso_no_running_in": self.khb_no_running_in}


def _khb(F_um: float, c: float, w: float) -> float:
    k = 1.0 + F_um * c / (2.0 * w)
    return k if k <= 2.0 else math.sqrt(2.0 * F_um * c / w)


def iso_khb_method_c(geo, torque_Nm: float, f_ma: float = 0.0, f_sh: float = 0.0,
                     c_gamma_beta: float | None = None) -> IsoKhb:
    """K_Hβ of ISO 6336-1 method C at the pinion torque ``torque_Nm`` (N·m) for the mesh
    misalignment ``f_ma`` and shaft misalignment ``f_sh`` (m); ``c_gamma_beta``
    (N/(mm·µm)) default: 0.85 c_γα of method B."""
    T = float(torque_Nm)
    if not math.isfinite(T) or T <= 0:
        raise GearTwinError("must be > 0", key="torque", value=T, shown=f"{T!r} N·m")
    for name, v in (("f_ma", f_ma), ("f_sh", f_sh)):
        if not math.isfinite(v):
            raise GearTwinError(f"{name} = {v!r}: must be finite")
    c = geo.iso6336().mesh_stiffness_beta if c_gamma_beta is None else float(c_gamma_beta)
    Ft = T / geo.pitch_radius[0]                           # N, transverse tangential
    w = Ft / (geo.common_face_width / MM)                  # N/mm
    Fx = abs(F_SH_FACTOR * f_sh + f_ma)
    y = min(RUNNING_IN_FACTOR * Fx, RUNNING_IN_MAX)
    Fy = Fx - y
    return IsoKhb(torque_Nm=T, f_ma=float(f_ma), f_sh=float(f_sh), F_betax=Fx, y_beta=y,
                  F_betay=Fy, c_gamma_beta=c, line_load_N_per_mm=w,
                  khb=_khb(Fy / UM, c, w), khb_no_running_in=_khb(Fx / UM, c, w))
