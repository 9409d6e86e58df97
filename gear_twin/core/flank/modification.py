"""Tooth-surface modification: the paper's coefficients (a, b) and physical amounts.

Interpretation of the coefficients (Section 2.3, DESIGN.md section 4)
--------------------------------------------------------------------
* **a** (1/mm), profile: the rack cutter's normal profile is y_a = a u^2 (Eq. 24) with u
  and y_a in mm. The vertex O_a is on the *generating pitch line* of the rack, the rack
  line that rolls on the pinion reference circle (r_1 = z_1 m_n / (2 cos beta)); so the
  pinion is unmodified on its reference circle and relieved towards the tip (u > 0) and
  the root (u < 0), by about a u^2 with u = (s - s_ref) sin(alpha_t) / cos(alpha_n)
  (s roll from T1, s_ref = r_b1 tan(alpha_t)).
* **b** (1/unit), axial: y_g = b z_g^2 along the helix (Eqs. 27-32), z_g and y_g in
  ``cfg.modification.axial_length_unit`` (default cm). In metres y = b z^2 / L with L the
  unit length (1e-3, 1e-2, 1), so the same printed b gives 1000x, 100x or 1x b z^2 [m].
  For Table 3 (b = 1.84e-3 ... 4.89e-3) at the pinion face ends (z = +-16.5 mm) that is
  0.50-1.33 mm (mm), 50-133 um (cm) or 0.5-1.3 um (m) of crown before the projection on
  the flank normal (docs/surfaces-tca.md gives the normal amounts).

Physical amounts (:class:`PhysicalModification`, metres)
--------------------------------------------------------
Measured on the generated pinion flank (drive side) as normal deviation from the involute
helicoid (:func:`gear_twin.core.flank.deviation.deviation_map`):

* ``tip_relief``: at the end of the path of contact (pinion tip of the active profile),
  mid-face;
* ``root_relief``: at the start of the active profile (SAP, start of the path of contact),
  mid-face;
* ``crown``: on the reference circle (where the profile relief is zero), mean of the two
  pinion face ends (z = +-b_1/2) minus mid-face. (Eq. 31 makes the two ends differ by
  ~1 % of the crown; both are listed by :func:`crown_ends`.)

The conversion to and from these amounts is :mod:`gear_twin.core.flank.physical`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from gear_twin.errors import GearTwinError
from gear_twin.limits import A_MAX
from gear_twin.units import CM, MM, to_um

#: metres per unit of the axial coordinate of Eq. 27-32 (``axial_length_unit``)
LENGTH_UNITS = {"mm": MM, "cm": CM, "m": 1.0}

#: metres per unit of u and y_a in Eq. 24 (a in 1/mm)
PROFILE_UNIT = MM

#: largest crown Delta_y (m) at the face ends that :func:`max_b` admits (2 mm: so that
#: every reading of Table 3, even b in 1/mm, stays admissible for comparison)
MAX_CROWN = 2e-3

#: largest lead slope correction |C_β| (m over the face)
MAX_LEAD_SLOPE = 1e-3

#: absolute tolerance of :func:`from_physical` on the amounts (m); the deviation model
#: itself is converged to 1e-15 m
SOLVE_TOL = 1e-14


@dataclass(frozen=True)
class Modification:
    """The paper's coefficients: profile ``a`` (1/mm, Eq. 24, 0 <= a <= A_MAX), axial ``b``
    (1/unit, Eq. 27, b >= 0; unit = ``cfg.modification.axial_length_unit``), and the lead
    slope correction ``lead_slope`` C_β (m over the face along the line of action, a helix
    angle modification; gap term and sign: :mod:`gear_twin.core.contact.misalignment`).
    a = b = lead_slope = 0: unmodified. Bad values raise GearTwinError naming the
    coefficient."""

    a: float
    b: float
    lead_slope: float = 0.0

    def __post_init__(self) -> None:
        check_modification(self)
        check_lead_slope(self.lead_slope)

    @classmethod
    def from_scheme(cls, scheme) -> Modification:
        """From a :class:`gear_twin.config.loader.Scheme` (Table 3 row)."""
        return cls(float(scheme.a), float(scheme.b))


def check_lead_slope(value, name: str = "lead_slope") -> None:
    """Raise GearTwinError unless the lead slope correction (m) is finite and within
    +-MAX_LEAD_SLOPE."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise GearTwinError("must be a finite length (m)", key=name, value=value, unit="m")
    if abs(value) > MAX_LEAD_SLOPE:
        raise GearTwinError(f"must be within +-{to_um(MAX_LEAD_SLOPE):g} um", key=name,
                            value=value, shown=f"{to_um(value):g} um", unit="m")


def check_modification(mod: Modification, names: tuple[str, str] = ("a", "b")) -> None:
    """Raise GearTwinError unless a is finite in [0, A_MAX] and b finite and >= 0 (the
    upper bound of b depends on the unit and the face width: :func:`max_b`)."""
    for name, value, hi, unit in ((names[0], mod.a, A_MAX, "1/mm"),
                                  (names[1], mod.b, None, "1/axial unit")):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise GearTwinError("must be a number", key=name, value=value, unit=unit)
        if not math.isfinite(value):
            raise GearTwinError("must be finite", key=name, value=value, unit=unit)
        if value < 0 or (hi is not None and value > hi):
            rng = f"in [0, {hi:g}]" if hi is not None else ">= 0"
            raise GearTwinError(f"must be {rng} ({unit})", key=name, value=value, unit=unit)


@dataclass(frozen=True)
class PhysicalModification:
    """Physical amounts of a modification, metres of normal deviation (see module doc).

    The one physical modification type: a design candidate (the optimizer's genes) gives
    tip relief and crown; one measured on a generated flank (:func:`to_physical`) also
    carries the root relief.
    """

    tip_relief: float   # at the end of the path of contact (pinion active tip), mid-face
    crown: float        # at the pinion face ends relative to mid-face, reference circle
    root_relief: float | None = None  # at the start of the active profile (SAP), mid-face
    lead_slope: float = 0.0   # lead slope correction C_β over the face (Modification)

    def as_um(self) -> dict[str, float | None]:
        """{'tip_relief_um', 'root_relief_um', 'crown_um', 'lead_slope_um'} in µm."""
        return {"tip_relief_um": to_um(self.tip_relief),
                "root_relief_um": None if self.root_relief is None else to_um(self.root_relief),
                "crown_um": to_um(self.crown), "lead_slope_um": to_um(self.lead_slope)}
