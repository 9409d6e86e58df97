"""Flank-modification sheet: the designed pinion flank in the terms of ISO 21771 / VDI 2607.

What a grinding or measuring department takes from a design: the modification amounts
with their start points, the profile and lead charts of the designed flank over the ISO
1328-1 evaluation ranges, the tolerances of the configured grade, and the flank
topography. Everything here is read off the generated flank
(:func:`gear_twin.core.flank.deviation.deviation_map`, exact to 1e-15 m) plus the lead
slope correction C_β of the design (a helix-angle correction, linear across the face).

Conventions (stated on the sheet):

* **Direction.** Charts and amounts are *transverse* values along the base tangent (the
  line of action), as ISO 1328-1 measures and ISO 21771 specifies modifications:
  transverse = normal / cos β_b. The normal values are listed beside them.
* **Sign.** ``relief`` > 0 is material removed from the involute helicoid (the sign of
  the modification amounts C_α, C_β of ISO 21771). A gear measuring machine plots the
  deviation, plus material positive: its trace is −relief.
* **Profile.** Roll length ξ_L from the base-circle tangent point (m; roll angle
  ξ = ξ_L / r_b; diameter d = 2 √(r_b² + ξ_L²)). The parabolic rack (Eq. 24) gives a
  parabolic profile modification with its vertex on the reference circle: tip relief
  C_αa and root relief C_αf both *start at the reference diameter* (no unmodified
  stretch), C_α is the profile crowning over L_α (height of the curve below the chord
  through its ends), f_Hα,design the slope of its least-squares line over L_α.
* **Lead.** Face position z from mid-face. C_β is the lead crowning over L_β at the
  reference diameter (chord definition), f_Hβ,design the lead slope over L_β; no end
  relief (C_I = C_II = 0: the crown covers the face ends).
* The mating gear is unmodified (the paper modifies the pinion only).

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> from gear_twin.core.flank.modification import Modification
>>> cfg = load_config(); geo = GearGeometry.from_config(cfg)
>>> sh = flank_sheet(geo, Modification(7.45e-3, 2.54e-3), cfg.modification, grade=6)
>>> f = sh.flanks[0]
>>> f.flank, round(f.tip_relief_um, 1), round(f.lead_crowning_um, 1)
('drive', 53.3, 61.5)
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from gear_twin.core.flank.deviation import deviation_map
from gear_twin.core.flank.iso1328 import (
    lead_evaluation_range,
    pinion_tolerances,
    profile_evaluation_range,
)
from gear_twin.core.flank.modification import Modification
from gear_twin.units import MM, to_deg, to_mm, to_um

#: points of a chart trace (profile: along L_AE, lead: along the face)
CHART_POINTS = 201
#: topography grid (roll × face) of :func:`topography_grid`
TOPOGRAPHY_ROLL, TOPOGRAPHY_FACE = 61, 45


@dataclass(frozen=True)
class Chart:
    """One chart trace: ``position`` (m; roll length ξ_L for a profile, face z for a lead),
    ``relief_t`` transverse relief (m, + = material removed), ``relief_n`` the normal
    relief, ``at`` the fixed coordinate (face z for a profile, roll ξ_L for a lead),
    ``evaluation`` the (start, end) of the ISO 1328 evaluation range (m)."""

    kind: str
    position: np.ndarray
    relief_t: np.ndarray
    relief_n: np.ndarray
    at: float
    evaluation: tuple[float, float]


@dataclass(frozen=True)
class FlankEntry:
    """The modification of one pinion flank (µm transverse unless named ``_n``; lengths
    mm; angles deg). See the module doc for each definition."""

    flank: str
    tip_relief_um: float
    root_relief_um: float
    relief_start_diameter_mm: float
    relief_start_roll_angle_deg: float
    profile_crowning_um: float
    profile_slope_um: float
    lead_crowning_um: float
    lead_slope_um: float
    end_relief_um: float
    tip_relief_n_um: float
    lead_crowning_n_um: float


@dataclass(frozen=True)
class FlankSheet:
    """The sheet of one design: per-flank entries, the charts, ranges and tolerances."""

    design: dict
    flanks: tuple[FlankEntry, ...]
    profile_charts: dict = field(repr=False)   # flank -> tuple of Chart (3 face positions)
    lead_charts: dict = field(repr=False)      # flank -> tuple of Chart (3 diameters)
    ranges: dict = field(default_factory=dict)
    tolerances_um: dict = field(default_factory=dict)
    grade: int = 6
    conventions: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """JSON-ready summary (no chart arrays)."""
        return {"design": self.design, "grade": self.grade,
                "tolerances_um": self.tolerances_um, "ranges_mm": self.ranges,
                "flanks": [asdict(f) for f in self.flanks],
                "mating_gear": "unmodified", "conventions": list(self.conventions)}


def _active(geo) -> tuple[float, float]:
    s_sap, s_tip = geo.path_of_contact
    return float(s_sap), float(s_tip)


def relief(geo, mod: Modification, mcfg, roll, face, flank: str = "drive"
           ) -> tuple[np.ndarray, np.ndarray]:
    """(transverse, normal) relief (m) of the designed flank at roll ``roll`` (m) and face
    ``face`` (m from mid-face): the generated deviation plus, on the drive flank, the lead
    slope term C_β·z/b (transverse)."""
    cos_bb = math.cos(geo.base_helix_angle)
    roll, face = np.broadcast_arrays(np.asarray(roll, float), np.asarray(face, float))
    d_n = deviation_map(geo, mod, mcfg, roll, face, flank)
    d_t = d_n / cos_bb
    if flank == "drive" and mod.lead_slope:
        d_t = d_t + mod.lead_slope * face / geo.face_width[0]
    return d_t, d_t * cos_bb


def chord_crowning(x: np.ndarray, y: np.ndarray) -> float:
    """Height of the curve ``y(x)`` below the chord through its end points (ISO 21771
    crowning; > 0 for a crowned flank whose relief grows towards both ends)."""
    chord = y[0] + (y[-1] - y[0]) * (x - x[0]) / (x[-1] - x[0])
    return float(np.max(chord - y))


def mean_line_slope(x: np.ndarray, y: np.ndarray) -> float:
    """Rise of the least-squares line of ``y(x)`` over the range of ``x``."""
    return float(np.polyfit(x, y, 1)[0] * (x[-1] - x[0]))


def profile_chart(geo, mod, mcfg, flank: str = "drive", face: float = 0.0,
                  n: int = CHART_POINTS) -> Chart:
    """Profile trace at ``face`` over the active profile (SAP → tip of the path of contact)."""
    s_sap, s_tip = _active(geo)
    s = np.linspace(s_sap, s_tip, n)
    t, nn = relief(geo, mod, mcfg, s, face, flank)
    return Chart("profile", s, t, nn, float(face), profile_evaluation_range(s_sap, s_tip))


def lead_chart(geo, mod, mcfg, flank: str = "drive", roll: float | None = None,
               n: int = CHART_POINTS) -> Chart:
    """Lead trace at roll ``roll`` (default: the reference circle) over the pinion face."""
    s_ref = geo.base_radius[0] * math.tan(geo.transverse_pressure_angle)
    roll = s_ref if roll is None else float(roll)
    b = geo.face_width[0]
    z = np.linspace(-0.5 * b, 0.5 * b, n)
    t, nn = relief(geo, mod, mcfg, roll, z, flank)
    return Chart("lead", z, t, nn, roll, lead_evaluation_range(b, geo.normal_module))


def _inside(c: Chart) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = c.evaluation
    m = (c.position >= lo - 1e-12) & (c.position <= hi + 1e-12)
    return c.position[m], c.relief_t[m]


def flank_entry(geo, mod, mcfg, flank: str) -> tuple[FlankEntry, tuple, tuple]:
    """(entry, profile charts at z = −L_β/2, 0, +L_β/2, lead charts at the L_α start,
    the reference circle and the L_α end) of one flank."""
    rb = geo.base_radius[0]
    s_sap, s_tip = _active(geo)
    s_ref = rb * math.tan(geo.transverse_pressure_angle)
    z_lo, z_hi = lead_evaluation_range(geo.face_width[0], geo.normal_module)
    a_lo, a_hi = profile_evaluation_range(s_sap, s_tip)
    profiles = tuple(profile_chart(geo, mod, mcfg, flank, z) for z in (z_lo, 0.0, z_hi))
    leads = tuple(lead_chart(geo, mod, mcfg, flank, s) for s in (a_lo, s_ref, a_hi))
    mid_p, ref_l = profiles[1], leads[1]
    xp, yp = _inside(mid_p)
    xl, yl = _inside(ref_l)
    (tip_t, root_t), (tip_n, _) = relief(geo, mod, mcfg, np.array([s_tip, s_sap]), 0.0, flank)
    crown_n = ref_l.relief_n
    _, crown_n_in = xl, crown_n[(ref_l.position >= xl[0]) & (ref_l.position <= xl[-1])]
    entry = FlankEntry(
        flank=flank, tip_relief_um=to_um(float(tip_t)), root_relief_um=to_um(float(root_t)),
        relief_start_diameter_mm=to_mm(2 * math.hypot(rb, s_ref)),
        relief_start_roll_angle_deg=to_deg(s_ref / rb),
        profile_crowning_um=to_um(chord_crowning(xp, yp)),
        profile_slope_um=to_um(mean_line_slope(xp, yp)),
        lead_crowning_um=to_um(chord_crowning(xl, yl)),
        lead_slope_um=to_um(mean_line_slope(xl, yl)),
        end_relief_um=0.0, tip_relief_n_um=to_um(float(tip_n)),
        lead_crowning_n_um=to_um(chord_crowning(xl, crown_n_in)))
    return entry, profiles, leads


CONVENTIONS = (
    "transverse values along the base tangent (ISO 1328-1 / ISO 21771); normal = "
    "transverse x cos(beta_b)",
    "relief > 0 = material removed; a measuring machine's deviation trace is -relief",
    "tip and root relief parabolic, both starting at the reference diameter (parabolic "
    "rack cutter, Eq. 24)",
    "C_alpha / C_beta: height below the chord over the ISO 1328-1 evaluation range; "
    "f_H design: rise of the least-squares line over the range",
    "no end relief (C_I = C_II = 0); lead slope C_beta given on the drive flank only",
    "the mating gear is unmodified",
)


def flank_sheet(geo, mod: Modification, mcfg, grade: int,
                flanks: tuple[str, ...] = ("drive", "coast")) -> FlankSheet:
    """The flank-modification sheet of ``mod`` on the pinion of ``geo`` at the ISO 1328
    accuracy ``grade`` (``mcfg`` = ``cfg.modification``)."""
    tol = {k: to_um(v) for k, v in pinion_tolerances(geo, grade).items()}
    entries, profiles, leads = [], {}, {}
    for fl in flanks:
        e, p, l_ = flank_entry(geo, mod, mcfg, fl)
        entries.append(e)
        profiles[fl], leads[fl] = p, l_
    s_sap, s_tip = _active(geo)
    a_lo, a_hi = profile_evaluation_range(s_sap, s_tip)
    z_lo, z_hi = lead_evaluation_range(geo.face_width[0], geo.normal_module)
    rb = geo.base_radius[0]
    ranges = {"active_profile_roll_mm": [to_mm(s_sap), to_mm(s_tip)],
              "active_profile_diameter_mm": [to_mm(2 * math.hypot(rb, s_sap)),
                                             to_mm(2 * math.hypot(rb, s_tip))],
              "L_alpha_roll_mm": [to_mm(a_lo), to_mm(a_hi)],
              "L_beta_face_mm": [to_mm(z_lo), to_mm(z_hi)],
              "face_width_mm": to_mm(geo.face_width[0]),
              "base_radius_mm": to_mm(rb), "base_helix_angle_deg": to_deg(geo.base_helix_angle)}
    design = {"a_per_mm": float(mod.a), "b_per_unit": float(mod.b),
              "axial_length_unit": mcfg.axial_length_unit,
              "lead_slope_um": to_um(float(mod.lead_slope))}
    return FlankSheet(design, tuple(entries), profiles, leads, ranges, tol, int(grade),
                      CONVENTIONS)


def topography_grid(geo, mod: Modification, mcfg, flank: str = "drive",
                    n_roll: int = TOPOGRAPHY_ROLL, n_face: int = TOPOGRAPHY_FACE
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll (n_roll,) m, face (n_face,) m, transverse relief (n_roll, n_face) m) over the
    whole active flank: the flank topography a CAM or measuring program takes."""
    s_sap, s_tip = _active(geo)
    b = geo.face_width[0]
    s = np.linspace(s_sap, s_tip, n_roll)
    z = np.linspace(-0.5 * b, 0.5 * b, n_face)
    t, _ = relief(geo, mod, mcfg, s[:, None], z[None, :], flank)
    return s, z, t


def diameter_of_roll(geo, roll) -> np.ndarray:
    """Pinion diameter (m) at roll length ``roll`` (m)."""
    return 2.0 * np.hypot(geo.base_radius[0], np.asarray(roll, float))


__all__ = [
    "MM",
    "Chart",
    "FlankEntry",
    "FlankSheet",
    "chord_crowning",
    "diameter_of_roll",
    "flank_sheet",
    "lead_chart",
    "mean_line_slope",
    "profile_chart",
    "relief",
    "topography_grid",
]
