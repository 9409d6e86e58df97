"""ISO 1328-1:2013 flank tolerances and evaluation ranges of a cylindrical gear.

Tolerances (µm, d reference diameter, b face width, m_n normal module, all in mm; A the
accuracy grade 1..11, each grade a step of √2, grade 5 the base):

    f_HαT = (0.4 m_n + 0.001 d + 4)      · √2^(A−5)     profile slope
    f_fαT = (0.55 m_n + 5)               · √2^(A−5)     profile form
    F_αT  = √(f_HαT² + f_fαT²)                          total profile
    f_HβT = (0.05 √d + 0.35 √b + 4)      · √2^(A−5)     helix slope
    f_fβT = (0.07 √d + 0.45 √b + 4)      · √2^(A−5)     helix form
    F_βT  = √(f_HβT² + f_fβT²)                          total helix

The values are the unrounded formula values (ISO 1328-1 rounds them for tables; a
difference below 0.5 µm). They are transverse values: ISO 1328-1 measures profile and helix
deviations in the transverse plane along the base tangent (the line of action); the normal
deviation is the transverse one × cos β_b.

Evaluation ranges (ISO 1328-1:2013, clause 5 defaults):

* profile: L_α = 92 % of the active profile length L_AE (roll length from the start of
  the active profile, SAP, to the tip end of the active profile), from the SAP end (the
  8 % next to the tip is excluded);
* helix: L_β = b − 2·min(0.05 b, m_n), centred on the face.

>>> tol = tolerances(51.88, 33.0, 2.0, 6)
>>> round(tol["f_Halpha"] * 1e6, 3), round(tol["F_alpha"] * 1e6, 3)
(6.862, 11.023)
"""
from __future__ import annotations

import math

from gear_twin.errors import GearTwinError
from gear_twin.units import MM, UM

#: the accuracy grades ISO 1328-1:2013 defines
GRADES = range(1, 12)
#: share of the active profile length L_AE inside the profile evaluation range
PROFILE_EVALUATION_SHARE = 0.92
#: helix evaluation range: each face end shortened by min(LEAD_END_SHARE·b, m_n)
LEAD_END_SHARE = 0.05


def check_grade(grade, key: str = "tolerance.iso1328_grade") -> int:
    """``grade`` as an int in 1..11, else GearTwinError naming ``key``."""
    if isinstance(grade, bool) or not isinstance(grade, int) or grade not in GRADES:
        raise GearTwinError(f"{key} = {grade!r}: must be an integer in [1, 11]")
    return int(grade)


def tolerances(d_mm: float, b_mm: float, m_n_mm: float, grade: int) -> dict[str, float]:
    """The six ISO 1328-1:2013 profile / helix tolerances (m) of a gear of reference
    diameter ``d_mm``, face width ``b_mm`` and normal module ``m_n_mm`` (mm) at ``grade``:
    keys f_Halpha, f_falpha, F_alpha, f_Hbeta, f_fbeta, F_beta (module doc)."""
    step = math.sqrt(2.0) ** (check_grade(grade) - 5)
    f_ha = (0.4 * m_n_mm + 0.001 * d_mm + 4.0) * step
    f_fa = (0.55 * m_n_mm + 5.0) * step
    f_hb = (0.05 * math.sqrt(d_mm) + 0.35 * math.sqrt(b_mm) + 4.0) * step
    f_fb = (0.07 * math.sqrt(d_mm) + 0.45 * math.sqrt(b_mm) + 4.0) * step
    um = {"f_Halpha": f_ha, "f_falpha": f_fa, "F_alpha": math.hypot(f_ha, f_fa),
          "f_Hbeta": f_hb, "f_fbeta": f_fb, "F_beta": math.hypot(f_hb, f_fb)}
    return {k: v * UM for k, v in um.items()}


def pinion_tolerances(geo, grade: int) -> dict[str, float]:
    """:func:`tolerances` of the pinion of ``geo`` (a GearGeometry), m."""
    return tolerances(geo.pitch_diameter[0] / MM, geo.face_width[0] / MM,
                      geo.normal_module / MM, grade)


def profile_evaluation_range(s_sap: float, s_tip: float) -> tuple[float, float]:
    """(start, end) roll lengths (m) of L_α for the active profile [s_sap, s_tip]."""
    return s_sap, s_sap + PROFILE_EVALUATION_SHARE * (s_tip - s_sap)


def lead_evaluation_range(b: float, m_n: float) -> tuple[float, float]:
    """(start, end) face positions (m from mid-face) of L_β for face width ``b``."""
    half = 0.5 * b - min(LEAD_END_SHARE * b, m_n)
    return -half, half
