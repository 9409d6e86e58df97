"""Section 1, the geometry of the pair (paper Table 2): the config's pair, the derived
quantities of :meth:`gear_twin.core.geometry.GearGeometry.summary` (diameters, centre
distance, contact and overlap ratios) and the ISO 6336-1 single and mesh stiffness
(c′, c_γα)."""
from __future__ import annotations

import html
import math

from gear_twin.report.html import html_table
from gear_twin.units import MM


def add_section(b) -> None:
    """Pinion / gear columns of the pair's data and derived quantities."""
    s = b.geo.summary()
    b.numbers["geometry"] = s
    iso = s["iso6336"]
    pair = b.cfg.pair

    def per_gear(key):
        v = s[key]
        return [v[0], v[1]] if isinstance(v, (list, tuple)) else [v, None]

    rows = [["teeth z", *pair.teeth],
            ["normal module m_n (mm)", pair.normal_module / MM, None],
            ["normal pressure angle (deg)", math.degrees(pair.normal_pressure_angle), None],
            ["helix angle β (deg)", math.degrees(pair.helix_angle), None],
            ["profile shift x", *pair.profile_shift],
            ["face width (mm)", *(w / MM for w in pair.face_width)],
            ["pitch diameter d (mm)", *per_gear("pitch_diameter_mm")],
            ["base diameter d_b (mm)", *per_gear("base_diameter_mm")],
            ["tip diameter d_a (mm)", *per_gear("tip_diameter_mm")],
            ["root diameter d_f (mm)", *per_gear("root_diameter_mm")],
            ["blank mass (kg)", *per_gear("mass_kg")],
            ["center distance a (mm)", s["center_distance_mm"], None],
            ["working pressure angle (deg)", s["working_pressure_angle_deg"], None],
            ["base helix angle β_b (deg)", s["base_helix_angle_deg"], None],
            ["transverse contact ratio ε_α", s["transverse_contact_ratio"], None],
            ["overlap ratio ε_β", s["overlap_ratio"], None],
            ["gear ratio i12", s["gear_ratio"], None],
            ["ISO 6336-1 c′ (N/(mm·µm))", iso["single_stiffness"], None],
            ["ISO 6336-1 c_γα (N/(mm·µm))", iso["mesh_stiffness_alpha"], None]]
    b.add("geometry", "1. Geometry of the pair (paper Table 2)",
          "<p>The embedded default pair (config <code>" + html.escape(b.cfg.source) +
          "</code>); values the paper does not give follow DESIGN.md §5.</p>" +
          html_table(["quantity", "pinion", "gear"], rows))
