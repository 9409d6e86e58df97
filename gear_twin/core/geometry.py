"""Derived geometry of an external involute helical pair and its ISO 6336-1 stiffness.

All quantities SI (m, rad). Tuples are (pinion, gear). Formulas are the standard ones of
ISO 21771 (geometry) and ISO 6336-1:2019 method B §9 (stiffness); the equation used is given
in each property's docstring.

Coordinates along the line of action (transverse plane) are *roll lengths* measured from
the pinion's base-circle tangent point T1: a point at roll length ``s`` lies on the pinion
involute at radius ``sqrt(r_b1^2 + s^2)`` and on the gear involute at radius
``sqrt(r_b2^2 + (L - s)^2)`` with ``L = a sin(alpha_wt)`` (the length T1T2).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> geo = GearGeometry.from_config(load_config())
>>> round(to_mm(geo.center_distance), 3)  # mm
95.806
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from gear_twin.config.schema import Config, MaterialConfig, PairConfig, RackConfig
from gear_twin.errors import ConfigError, GearTwinError
from gear_twin.units import to_mm

# ISO 6336-1:2019 Table 9 (coefficients of the single stiffness q', method B)
ISO6336_C = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188,
             0.00529, 0.00182)


def involute(alpha: float) -> float:
    """inv(alpha) = tan(alpha) - alpha (rad)."""
    return math.tan(alpha) - alpha


def inverse_involute(value: float) -> float:
    """alpha with inv(alpha) = value, by Newton's method (rad); 0 <= alpha < pi/2."""
    if value < 0:
        raise GearTwinError(f"involute function value = {value!r}: must be >= 0")
    alpha = (3.0 * value) ** (1.0 / 3.0) if value < 1.0 else 1.0
    for _ in range(60):
        f = involute(alpha) - value
        step = f / math.tan(alpha) ** 2
        alpha -= step
        if abs(step) < 1e-15:
            break
    return alpha


@dataclass(frozen=True)
class Iso6336Stiffness:
    """ISO 6336-1 method B stiffness, all in N/(mm·µm) (per mm of face width).

    ``single_stiffness_theoretical`` c'_th = 1/q' (Eq. 47/48), ``single_stiffness``
    c' = c'_th C_M C_R C_B cos(beta) (Eq. 45), ``mesh_stiffness_alpha``
    c_γα = c' (0.75 ε_α + 0.25) (Eq. 61), ``mesh_stiffness_beta`` c_γβ = 0.85 c_γα (Eq. 62).
    """

    q_prime: float            # mm·µm/N, minimum flexibility of a tooth pair
    single_stiffness_theoretical: float
    C_M: float                # theoretical correction factor, 0.8
    C_R: float                # gear blank factor, 1 for solid blanks
    C_B: float                # basic rack factor
    single_stiffness: float
    mesh_stiffness_alpha: float
    mesh_stiffness_beta: float
    virtual_teeth: tuple[float, float]

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class GearGeometry:
    """Macro-geometry of the pair (derived from :class:`~gear_twin.config.loader.PairConfig`)."""

    pair: PairConfig
    material: MaterialConfig
    rack: RackConfig

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, cfg: Config) -> GearGeometry:
        geo = cls(cfg.pair, cfg.material, cfg.rack)
        geo.validate()
        return geo

    # ------------------------------------------------------------------ basics
    @cached_property
    def teeth(self) -> tuple[int, int]:
        return self.pair.teeth

    @cached_property
    def gear_ratio(self) -> float:
        """i12 = z2 / z1 (speed ratio pinion/gear)."""
        return self.pair.teeth[1] / self.pair.teeth[0]

    @cached_property
    def normal_module(self) -> float:
        return self.pair.normal_module

    @cached_property
    def transverse_module(self) -> float:
        """m_t = m_n / cos(beta) (m)."""
        return self.pair.normal_module / math.cos(self.pair.helix_angle)

    @cached_property
    def helix_angle(self) -> float:
        return self.pair.helix_angle

    @cached_property
    def normal_pressure_angle(self) -> float:
        return self.pair.normal_pressure_angle

    @cached_property
    def transverse_pressure_angle(self) -> float:
        """alpha_t = atan(tan(alpha_n) / cos(beta)) (rad)."""
        return math.atan(math.tan(self.pair.normal_pressure_angle) /
                         math.cos(self.pair.helix_angle))

    @cached_property
    def base_helix_angle(self) -> float:
        """beta_b = atan(tan(beta) cos(alpha_t)) (rad)."""
        return math.atan(math.tan(self.pair.helix_angle) *
                         math.cos(self.transverse_pressure_angle))

    @cached_property
    def pitch_diameter(self) -> tuple[float, float]:
        """d = z m_n / cos(beta) (m)."""
        return tuple(z * self.transverse_module for z in self.pair.teeth)

    @cached_property
    def pitch_radius(self) -> tuple[float, float]:
        return tuple(d / 2 for d in self.pitch_diameter)

    @cached_property
    def base_diameter(self) -> tuple[float, float]:
        """d_b = d cos(alpha_t) (m)."""
        c = math.cos(self.transverse_pressure_angle)
        return tuple(d * c for d in self.pitch_diameter)

    @cached_property
    def base_radius(self) -> tuple[float, float]:
        return tuple(d / 2 for d in self.base_diameter)

    @cached_property
    def reference_center_distance(self) -> float:
        """a_d = (d1 + d2) / 2 (m)."""
        return sum(self.pitch_diameter) / 2

    @cached_property
    def working_pressure_angle(self) -> float:
        """alpha_wt: inv(alpha_wt) = inv(alpha_t) + 2 tan(alpha_n)(x1+x2)/(z1+z2), or from a
        given center distance: cos(alpha_wt) = a_d cos(alpha_t) / a (rad)."""
        if self.pair.center_distance is not None:
            c = self.reference_center_distance * math.cos(self.transverse_pressure_angle) \
                / self.pair.center_distance
            if not -1.0 < c < 1.0:
                raise ConfigError(f"gear_pair.center_distance_mm = "
                                  f"{to_mm(self.pair.center_distance):g}: smaller than the "
                                  f"sum of the base radii")
            return math.acos(c)
        x1, x2 = self.pair.profile_shift
        z1, z2 = self.pair.teeth
        inv_wt = involute(self.transverse_pressure_angle) + \
            2 * math.tan(self.pair.normal_pressure_angle) * (x1 + x2) / (z1 + z2)
        if inv_wt <= 0:
            raise ConfigError(f"gear_pair.profile_shift = {[x1, x2]}: profile-shift sum "
                              f"gives no working pressure angle")
        return inverse_involute(inv_wt)

    @cached_property
    def center_distance(self) -> float:
        """a = a_d cos(alpha_t) / cos(alpha_wt) (m), unless given in the config."""
        if self.pair.center_distance is not None:
            return self.pair.center_distance
        return self.reference_center_distance * math.cos(self.transverse_pressure_angle) \
            / math.cos(self.working_pressure_angle)

    @cached_property
    def working_pitch_diameter(self) -> tuple[float, float]:
        """d_w = 2 a z_i / (z1 + z2) (m)."""
        z1, z2 = self.pair.teeth
        a = self.center_distance
        return (2 * a * z1 / (z1 + z2), 2 * a * z2 / (z1 + z2))

    @cached_property
    def tip_shortening(self) -> float:
        """k = (x1 + x2) - y with y = (a - a_d)/m_n, clipped at 0 (dimensionless)."""
        y = (self.center_distance - self.reference_center_distance) / self.pair.normal_module
        return max(0.0, sum(self.pair.profile_shift) - y)

    @cached_property
    def tip_diameter(self) -> tuple[float, float]:
        """d_a = d + 2 m_n (h_aP* + x - k) (m), DESIGN.md §5, unless given."""
        if self.pair.tip_diameter is not None:
            return self.pair.tip_diameter
        mn, k, ha = self.pair.normal_module, self.tip_shortening, self.rack.addendum_coefficient
        return tuple(d + 2 * mn * (ha + x - k)
                     for d, x in zip(self.pitch_diameter, self.pair.profile_shift))

    @cached_property
    def tip_radius(self) -> tuple[float, float]:
        return tuple(d / 2 for d in self.tip_diameter)

    @cached_property
    def root_diameter(self) -> tuple[float, float]:
        """d_f = d - 2 m_n (h_fP* - x) (m)."""
        mn, hf = self.pair.normal_module, self.rack.dedendum_coefficient
        return tuple(d - 2 * mn * (hf - x)
                     for d, x in zip(self.pitch_diameter, self.pair.profile_shift))

    @cached_property
    def root_radius(self) -> tuple[float, float]:
        return tuple(d / 2 for d in self.root_diameter)

    @cached_property
    def face_width(self) -> tuple[float, float]:
        return self.pair.face_width

    @cached_property
    def common_face_width(self) -> float:
        """b = min(b1, b2): the face width in contact (m)."""
        return min(self.pair.face_width)

    # ------------------------------------------------------------------ line of action
    @cached_property
    def line_of_action_length(self) -> float:
        """T1T2 = a sin(alpha_wt) (m): distance between the base-circle tangent points."""
        return self.center_distance * math.sin(self.working_pressure_angle)

    @cached_property
    def transverse_base_pitch(self) -> float:
        """p_bt = pi m_t cos(alpha_t) (m)."""
        return math.pi * self.transverse_module * math.cos(self.transverse_pressure_angle)

    @cached_property
    def roll_tip(self) -> tuple[float, float]:
        """Roll lengths of the tips, measured from T1: pinion sqrt(r_a1^2 - r_b1^2) and, for
        the gear, T1T2 - sqrt(r_a2^2 - r_b2^2) (m). The path of contact runs from the gear
        tip (start of active profile of the pinion) to the pinion tip."""
        (ra1, ra2), (rb1, rb2) = self.tip_radius, self.base_radius
        return (math.sqrt(ra1**2 - rb1**2),
                self.line_of_action_length - math.sqrt(ra2**2 - rb2**2))

    @cached_property
    def path_of_contact(self) -> tuple[float, float]:
        """(start, end) roll lengths of the path of contact from T1 (m)."""
        return (self.roll_tip[1], self.roll_tip[0])

    @cached_property
    def length_of_path_of_contact(self) -> float:
        """g_alpha = end - start (m)."""
        s, e = self.path_of_contact
        return e - s

    @cached_property
    def pitch_point_roll(self) -> float:
        """Roll length of the pitch point C from T1: r_b1 tan(alpha_wt) (m)."""
        return self.base_radius[0] * math.tan(self.working_pressure_angle)

    def form_roll(self, gear: int) -> float:
        """Roll length (from the gear's own base-tangent point) of the root form circle,
        where the generated involute meets the trochoid of the rack tip (m):
        rho_F = r sin(alpha_t) - (h_fP* - x - rho_fP*(1 - sin alpha_n)) m_n / sin(alpha_t)."""
        mn = self.pair.normal_module
        x = self.pair.profile_shift[gear]
        at = self.transverse_pressure_angle
        h = (self.rack.dedendum_coefficient - x -
             self.rack.root_radius_coefficient * (1 - math.sin(self.normal_pressure_angle))) * mn
        return self.pitch_radius[gear] * math.sin(at) - h / math.sin(at)

    def form_diameter(self, gear: int) -> float:
        """Root form diameter d_Ff = 2 sqrt(r_b^2 + rho_F^2) (m)."""
        rho = max(self.form_roll(gear), 0.0)
        return 2 * math.sqrt(self.base_radius[gear] ** 2 + rho ** 2)

    @cached_property
    def transverse_contact_ratio(self) -> float:
        """epsilon_alpha = g_alpha / p_bt."""
        return self.length_of_path_of_contact / self.transverse_base_pitch

    @cached_property
    def overlap_ratio(self) -> float:
        """epsilon_beta = b sin(beta) / (pi m_n), b the common face width."""
        return self.common_face_width * math.sin(self.pair.helix_angle) / \
            (math.pi * self.pair.normal_module)

    @cached_property
    def total_contact_ratio(self) -> float:
        return self.transverse_contact_ratio + self.overlap_ratio

    def tip_thickness(self, gear: int) -> float:
        """Transverse tooth thickness at the tip circle, s_at = d_a (s_t/d + inv alpha_t -
        inv alpha_at), s_t = m_t (pi/2 + 2 x tan alpha_n) (m)."""
        d, da, db = self.pitch_diameter[gear], self.tip_diameter[gear], self.base_diameter[gear]
        x = self.pair.profile_shift[gear]
        st = self.transverse_module * (math.pi / 2 + 2 * x * math.tan(self.normal_pressure_angle))
        a_at = math.acos(min(1.0, db / da))
        return da * (st / d + involute(self.transverse_pressure_angle) - involute(a_at))

    # ------------------------------------------------------------------ masses
    def blank_mass(self, gear: int) -> float:
        """Mass of a solid blank of diameter (d_a + d_f)/2 minus the bore (kg)."""
        dm = 0.5 * (self.tip_diameter[gear] + self.root_diameter[gear])
        di = self.pair.bore_diameter[gear]
        return self.material.density * math.pi / 4 * (dm**2 - di**2) * self.pair.face_width[gear]

    def blank_polar_inertia(self, gear: int) -> float:
        """J = m (r_m^2 + r_i^2) / 2 (kg m^2)."""
        rm = 0.25 * (self.tip_diameter[gear] + self.root_diameter[gear])
        ri = self.pair.bore_diameter[gear] / 2
        return self.blank_mass(gear) * (rm**2 + ri**2) / 2

    def blank_diametral_inertia(self, gear: int) -> float:
        """I_d = m (3 (r_m^2 + r_i^2) + b^2) / 12 (kg m^2), about a diameter."""
        rm = 0.25 * (self.tip_diameter[gear] + self.root_diameter[gear])
        ri = self.pair.bore_diameter[gear] / 2
        b = self.pair.face_width[gear]
        return self.blank_mass(gear) * (3 * (rm**2 + ri**2) + b**2) / 12

    # ------------------------------------------------------------------ ISO 6336-1
    def iso6336(self) -> Iso6336Stiffness:
        """ISO 6336-1:2019 method B single and mesh stiffness (solid blanks, full load)."""
        z1, z2 = self.pair.teeth
        x1, x2 = self.pair.profile_shift
        bb, beta = self.base_helix_angle, self.pair.helix_angle
        zn1 = z1 / (math.cos(bb) ** 2 * math.cos(beta))
        zn2 = z2 / (math.cos(bb) ** 2 * math.cos(beta))
        C = ISO6336_C
        q = (C[0] + C[1] / zn1 + C[2] / zn2 + C[3] * x1 + C[4] * x1 / zn1 + C[5] * x2 +
             C[6] * x2 / zn2 + C[7] * x1**2 + C[8] * x2**2)
        cth = 1.0 / q
        cm, cr = 0.8, 1.0
        alpha_n_deg = math.degrees(self.pair.normal_pressure_angle)
        cb = (1 + 0.5 * (1.2 - self.rack.dedendum_coefficient)) * \
             (1 - 0.02 * (20.0 - alpha_n_deg))
        c1 = cth * cm * cr * cb * math.cos(beta)
        cga = c1 * (0.75 * self.transverse_contact_ratio + 0.25)
        return Iso6336Stiffness(q, cth, cm, cr, cb, c1, cga, 0.85 * cga, (zn1, zn2))

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Raise ConfigError (naming the key) if the pair cannot mesh properly."""
        x = self.pair.profile_shift
        if self.pair.center_distance is None:
            self.working_pressure_angle
        elif self.pair.center_distance < sum(self.base_radius) * 1.0001:
            raise ConfigError(f"gear_pair.center_distance_mm = "
                              f"{to_mm(self.pair.center_distance):g}: smaller than the sum of "
                              f"the base radii ({to_mm(sum(self.base_radius)):.3f} mm)")
        names = ("pinion", "gear")
        for g in (0, 1):
            if self.tip_diameter[g] <= self.base_diameter[g]:
                raise ConfigError(f"gear_pair.tip_diameter_mm = "
                                  f"{to_mm(self.tip_diameter[g]):.3f} ({names[g]}): not above "
                                  f"the base circle {to_mm(self.base_diameter[g]):.3f} mm")
            if self.root_diameter[g] <= self.pair.bore_diameter[g]:
                raise ConfigError(f"gear_pair.bore_diameter_mm[{g}] = "
                                  f"{to_mm(self.pair.bore_diameter[g]):g}: not below the root "
                                  f"diameter {to_mm(self.root_diameter[g]):.3f} mm")
            if self.form_roll(g) < 0:
                raise ConfigError(f"gear_pair.profile_shift[{g}] = {x[g]:g}: the {names[g]} "
                                  f"is undercut (root form circle below the base circle)")
            if self.tip_thickness(g) < 0.1 * self.pair.normal_module:
                key = (f"gear_pair.tip_diameter_mm[{g}] = {to_mm(self.tip_diameter[g]):g}"
                       if self.pair.tip_diameter is not None
                       else f"gear_pair.profile_shift[{g}] = {x[g]:g}")
                raise ConfigError(f"{key}: the {names[g]} "
                                  f"tooth is pointed (tip thickness "
                                  f"{to_mm(self.tip_thickness(g)):.3f} mm < 0.1 m_n)")
        start, end = self.path_of_contact
        L = self.line_of_action_length
        if start < self.form_roll(0):
            raise ConfigError(f"gear_pair.profile_shift = {list(x)}: interference — the gear "
                              f"tip reaches below the pinion's root form circle (start of "
                              f"contact {to_mm(start):.3f} mm from T1 < form "
                              f"{to_mm(self.form_roll(0)):.3f} mm)")
        if L - end < self.form_roll(1):
            raise ConfigError(f"gear_pair.profile_shift = {list(x)}: interference — the pinion "
                              f"tip reaches below the gear's root form circle")
        clearance = self.center_distance - self.tip_radius[0] - self.root_radius[1]
        if clearance < 0.05 * self.pair.normal_module:
            raise ConfigError(f"gear_pair.tip_diameter_mm = {to_mm(self.tip_diameter[0]):.3f}: "
                              f"no tip clearance to the gear root ({to_mm(clearance):.3f} mm)")
        clearance = self.center_distance - self.tip_radius[1] - self.root_radius[0]
        if clearance < 0.05 * self.pair.normal_module:
            raise ConfigError(f"gear_pair.tip_diameter_mm = {to_mm(self.tip_diameter[1]):.3f}: "
                              f"no tip clearance to the pinion root ({to_mm(clearance):.3f} mm)")
        if self.transverse_contact_ratio <= 0:
            raise ConfigError(f"gear_pair.tip_diameter_mm: no transverse path of contact "
                              f"(eps_alpha = {self.transverse_contact_ratio:.3f})")
        if self.total_contact_ratio < 1.0:
            raise ConfigError(f"gear_pair: total contact ratio "
                              f"{self.total_contact_ratio:.3f} < 1 (eps_alpha "
                              f"{self.transverse_contact_ratio:.3f} + eps_beta "
                              f"{self.overlap_ratio:.3f}); the mesh is not continuous — change "
                              f"teeth, profile_shift, face_width_mm or helix_angle_deg")

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict:
        """The derived quantities in the units of the ``gear-twin geometry`` output."""
        mm = lambda t: [to_mm(v) for v in t]
        iso = self.iso6336()
        return {
            "center_distance_mm": to_mm(self.center_distance),
            "transverse_module_mm": to_mm(self.transverse_module),
            "transverse_pressure_angle_deg": math.degrees(self.transverse_pressure_angle),
            "working_pressure_angle_deg": math.degrees(self.working_pressure_angle),
            "base_helix_angle_deg": math.degrees(self.base_helix_angle),
            "pitch_diameter_mm": mm(self.pitch_diameter),
            "base_diameter_mm": mm(self.base_diameter),
            "tip_diameter_mm": mm(self.tip_diameter),
            "root_diameter_mm": mm(self.root_diameter),
            "form_diameter_mm": [to_mm(self.form_diameter(0)), to_mm(self.form_diameter(1))],
            "working_pitch_diameter_mm": mm(self.working_pitch_diameter),
            "tip_shortening": self.tip_shortening,
            "transverse_base_pitch_mm": to_mm(self.transverse_base_pitch),
            "length_of_path_of_contact_mm": to_mm(self.length_of_path_of_contact),
            "transverse_contact_ratio": self.transverse_contact_ratio,
            "overlap_ratio": self.overlap_ratio,
            "total_contact_ratio": self.total_contact_ratio,
            "gear_ratio": self.gear_ratio,
            "tip_thickness_mm": [to_mm(self.tip_thickness(0)), to_mm(self.tip_thickness(1))],
            "mass_kg": [self.blank_mass(0), self.blank_mass(1)],
            "iso6336": {
                "single_stiffness_theoretical": iso.single_stiffness_theoretical,
                "single_stiffness": iso.single_stiffness,
                "mesh_stiffness_alpha": iso.mesh_stiffness_alpha,
                "mesh_stiffness_beta": iso.mesh_stiffness_beta,
                "C_M": iso.C_M, "C_R": iso.C_R, "C_B": iso.C_B,
                "q_prime_mm_um_per_N": iso.q_prime,
                "virtual_teeth": list(iso.virtual_teeth),
                "unit": "N/(mm um)",
            },
        }
