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
helicoid (:func:`gear_twin.core.flank.surfaces.deviation_map`):

* ``tip_relief``: at the end of the path of contact (pinion tip of the active profile),
  mid-face;
* ``root_relief``: at the start of the active profile (SAP, start of the path of contact),
  mid-face;
* ``crown``: on the reference circle (where the profile relief is zero), mean of the two
  pinion face ends (z = +-b_1/2) minus mid-face. (Eq. 31 makes the two ends differ by
  ~1 % of the crown; both are listed by :func:`crown_ends`.)

Tip relief depends on a only; crown on b (and, below 0.01 um, on a); so
:func:`from_physical` solves a from the tip relief, then b from the crown, and is the exact
inverse of :func:`to_physical` (to 1e-14 m on the amounts).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> cfg = load_config(); geo = GearGeometry.from_config(cfg)
>>> phys = to_physical(Modification(7.45e-3, 2.54e-3), geo, cfg.modification)
>>> [round(v, 1) for v in phys.as_um().values()]   # tip, root, crown (um), scheme 4
[46.1, 8.6, 65.6]
>>> m = from_physical(phys.tip_relief, phys.crown, geo, cfg.modification)
>>> round(m.a, 6), round(m.b, 6)
(0.00745, 0.00254)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gear_twin.units import to_um
from gear_twin.errors import GearTwinError

#: metres per unit of the axial coordinate of Eq. 27-32 (``axial_length_unit``)
LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
#: metres per unit of u and y_a in Eq. 24 (a in 1/mm)
PROFILE_UNIT = 1e-3
#: upper bound of a (1/mm); a geometry may allow less (:func:`gear_twin.core.flank.surfaces.a_limit`)
A_MAX = 0.1
#: largest crown Delta_y (m) at the face ends that :func:`max_b` admits (2 mm: so that
#: every reading of Table 3, even b in 1/mm, stays admissible for comparison)
MAX_CROWN = 2e-3
#: absolute tolerance of :func:`from_physical` on the amounts (m); the deviation model
#: itself is converged to 1e-15 m
SOLVE_TOL = 1e-14


@dataclass(frozen=True)
class Modification:
    """The paper's coefficients: profile ``a`` (1/mm, Eq. 24, 0 <= a <= A_MAX), axial ``b``
    (1/unit, Eq. 27, b >= 0; unit = ``cfg.modification.axial_length_unit``). a = b = 0:
    unmodified. Bad values raise GearTwinError naming the coefficient."""

    a: float
    b: float

    def __post_init__(self) -> None:
        check_modification(self)

    @classmethod
    def from_scheme(cls, scheme) -> "Modification":
        """From a :class:`gear_twin.config.loader.Scheme` (Table 3 row)."""
        return cls(float(scheme.a), float(scheme.b))


def check_modification(mod: Modification, names: tuple[str, str] = ("a", "b")) -> None:
    """Raise GearTwinError unless a is finite in [0, A_MAX] and b finite and >= 0 (the
    upper bound of b depends on the unit and the face width: :func:`max_b`)."""
    for name, value, hi, unit in ((names[0], mod.a, A_MAX, "1/mm"),
                                  (names[1], mod.b, None, "1/axial unit")):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise GearTwinError(f"{name} = {value!r}: must be a number")
        if not math.isfinite(value):
            raise GearTwinError(f"{name} = {value!r}: must be finite")
        if value < 0 or (hi is not None and value > hi):
            rng = f"in [0, {hi:g}]" if hi is not None else ">= 0"
            raise GearTwinError(f"{name} = {value!r}: must be {rng} ({unit})")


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

    def as_um(self) -> dict[str, float | None]:
        """{'tip_relief_um', 'root_relief_um', 'crown_um'} in micrometres."""
        return {"tip_relief_um": to_um(self.tip_relief),
                "root_relief_um": None if self.root_relief is None else to_um(self.root_relief),
                "crown_um": to_um(self.crown)}


def _points(geo):
    """(s_tip, s_sap, s_ref, half pinion face) in m: where the amounts are measured."""
    s_sap, s_tip = geo.path_of_contact
    s_ref = geo.base_radius[0] * math.tan(geo.transverse_pressure_angle)
    return s_tip, s_sap, s_ref, geo.face_width[0] / 2


def _unit(mcfg) -> str:
    unit = mcfg.axial_length_unit
    if unit not in LENGTH_UNITS:
        raise GearTwinError(f"modification.axial_length_unit = {unit!r}: must be one of "
                            f"{', '.join(LENGTH_UNITS)}")
    return unit


def _model(geo, mod: Modification, unit: str, cached: bool = True):
    from gear_twin.core.flank import surfaces
    if cached:
        return surfaces.deviation_model(geo, mod, unit, "drive")
    return surfaces.DeviationModel.build(geo, mod, unit, "drive")


def crown_ends(mod: Modification, geo, mcfg) -> tuple[float, float]:
    """Crown (m) at the two pinion face ends (face = -b_1/2, +b_1/2), reference circle."""
    model = _model(geo, mod, _unit(mcfg))
    _, _, s_ref, half = _points(geo)
    mid = float(model(s_ref, 0.0))
    return float(model(s_ref, -half)) - mid, float(model(s_ref, half)) - mid


def to_physical(mod: Modification, geo, mcfg) -> PhysicalModification:
    """Physical amounts of ``mod`` measured on the generated pinion flank (m)."""
    model = _model(geo, mod, _unit(mcfg))
    s_tip, s_sap, _, _ = _points(geo)
    lo, hi = crown_ends(mod, geo, mcfg)
    return PhysicalModification(tip_relief=float(model(s_tip, 0.0)), crown=0.5 * (lo + hi),
                                root_relief=float(model(s_sap, 0.0)))


def _amounts(a: float, b: float, geo, unit: str) -> tuple[float, float]:
    """(tip relief, crown) in m of Modification(a, b), from a freshly built model."""
    model = _model(geo, Modification(a, b), unit, cached=False)
    s_tip, _, s_ref, half = _points(geo)
    v = model(np.array([s_tip, s_ref, s_ref, s_ref]), np.array([0.0, -half, half, 0.0]))
    return float(v[0]), float(0.5 * (v[1] + v[2]) - v[3])


def max_b(geo, mcfg) -> float:
    """Largest admitted b (1/unit): the smaller of the limit where Eq. 31 stops having a
    real root on the pinion face (times 0.999) and the b that gives MAX_CROWN (2 mm) of
    Delta_y at the face ends."""
    return _max_b(geo, _unit(mcfg))


@lru_cache(maxsize=32)
def _max_b(geo, unit: str) -> float:
    from gear_twin.core.flank.surfaces import flank_frame
    L = LENGTH_UNITS[unit]
    frame = flank_frame(geo, 0, "drive")
    z_end = frame.half_face / L
    by_crown = MAX_CROWN / L / z_end ** 2
    r = geo.tip_radius[0] + 0.3 * geo.normal_module
    tg = r * abs(math.tan(frame.beta_s)) / frame.r_ref
    if tg == 0:
        return by_crown
    cg = 1 / math.sqrt(1 + tg * tg)
    return min(by_crown, 0.999 * cg * cg / (4 * z_end * tg * cg))


@lru_cache(maxsize=32)
def _reach(geo, unit: str) -> tuple[float, float, float, float, float, float, float, float]:
    """(a_max, b_max, tip at a_max, crown at b_max, a_ref, b_ref, tip(a_ref), crown(b_ref))
    of a geometry: the bounds and first secant slopes of :func:`from_physical`."""
    from gear_twin.core.flank.surfaces import a_limit
    amax, bmax = a_limit(geo), _max_b(geo, unit)
    a_ref, b_ref = 0.25 * amax, 0.25 * bmax
    return (amax, bmax, _amounts(amax, 0.0, geo, unit)[0], _amounts(0.0, bmax, geo, unit)[1],
            a_ref, b_ref, _amounts(a_ref, 0.0, geo, unit)[0],
            _amounts(0.0, b_ref, geo, unit)[1])


def from_physical(tip_relief: float, crown: float, geo, mcfg) -> Modification:
    """(a, b) giving ``tip_relief`` and ``crown`` (m) on the generated flank.

    Inverse of :func:`to_physical` (the root relief then follows from a). The tip relief
    depends on a (and ~1e-6 relatively on b), the crown on b (and ~1e-4 on a): the 2 x 2
    system is solved by per-coefficient secant steps to 1e-14 m, typically in 4-6
    evaluations (~2 ms). Raises GearTwinError naming the amount if it is negative, not
    finite or out of reach (a <= :func:`gear_twin.core.flank.surfaces.a_limit`, b <= :func:`max_b`).
    """
    unit = _unit(mcfg)
    for name, v in (("tip relief", tip_relief), ("crown", crown)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v < 0:
            raise GearTwinError(f"{name} = {v!r} m: must be finite and >= 0")
    amax, bmax, top_tip, top_crown, a_ref, b_ref, t_ref, c_ref = _reach(geo, unit)
    if tip_relief > top_tip:
        raise GearTwinError(f"tip relief = {tip_relief * 1e6:g} um: more than the "
                            f"{top_tip * 1e6:.1f} um reachable with a <= {amax:.4g} (1/mm; "
                            f"a larger a undercuts the active profile)")
    if crown > top_crown:
        raise GearTwinError(f"crown = {crown * 1e6:g} um: more than the {top_crown * 1e6:.1f}"
                            f" um reachable with b <= {bmax:.4g} (1/{unit})")
    # first guesses from chords through the origin (T(0, b) = 0, C(a, 0) = 0)
    a, b = tip_relief * a_ref / t_ref, crown * b_ref / c_ref
    ka, kb = t_ref / a_ref, c_ref / b_ref          # secant slopes dT/da, dC/db
    prev = None
    for _ in range(40):
        t, c = _amounts(a, b, geo, unit)
        ea, eb = t - tip_relief, c - crown
        if abs(ea) <= SOLVE_TOL and abs(eb) <= SOLVE_TOL:
            break
        if prev is not None:
            (pa, pb, pt, pc) = prev
            if a != pa and t != pt:
                ka = (t - pt) / (a - pa)
            if b != pb and c != pc:
                kb = (c - pc) / (b - pb)
        prev = (a, b, t, c)
        a = min(max(a - ea / ka, 0.0), amax) if tip_relief > 0 else 0.0
        b = min(max(b - eb / kb, 0.0), bmax) if crown > 0 else 0.0
    else:
        raise GearTwinError(f"tip relief = {tip_relief * 1e6:g} um, crown = "
                            f"{crown * 1e6:g} um: no (a, b) found")
    return Modification(a, b)
