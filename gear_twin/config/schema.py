"""The configuration's schema: frozen dataclasses, SI units unless a field name says otherwise.

:func:`gear_twin.config.loader.load_config` builds a :class:`Config` from YAML (defaults,
merging, validation); everything else only reads these types. :class:`Scheme` is the one
shape of a named modification (the paper's coefficients a, b; its physical amounts come
from :meth:`gear_twin.core.pair.GearPair.to_physical`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any
from collections.abc import Mapping

from gear_twin.errors import ConfigError, GearTwinError, did_you_mean
from gear_twin.limits import (BEAM_COMPLIANCE_FACTOR, BEAM_COMPLIANCE_FACTOR_MAX,
                              COUPLING_LENGTH_FACTOR, COUPLING_LENGTH_FACTOR_MAX,
                              RIM_COUPLING, RIM_COUPLING_LIMIT, SAINSOT_HF_RANGE,
                              SOLID_BLANK_HF)

if TYPE_CHECKING:   # the shafts section's own module parses it (shafts_section.py)
    from gear_twin.config.shafts_section import ShaftsConfig


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class PairConfig:
    """Macro-geometry of the pair; tuples are (pinion, gear). SI units."""

    teeth: tuple[int, int]
    hand: tuple[str, str]
    normal_module: float                 # m
    normal_pressure_angle: float         # rad
    helix_angle: float                   # rad (reference cylinder)
    face_width: tuple[float, float]      # m
    profile_shift: tuple[float, float]   # x (dimensionless)
    center_distance: float | None        # m, None: from the profile-shift sum
    tip_diameter: tuple[float, float] | None  # m, None: DESIGN.md §5 formula
    bore_diameter: tuple[float, float]   # m


@dataclass(frozen=True)
class MaterialConfig:
    youngs_modulus: float   # Pa
    poisson_ratio: float
    density: float          # kg/m^3


@dataclass(frozen=True)
class RackConfig:
    """Basic rack profile coefficients (multiples of the normal module)."""

    addendum_coefficient: float     # h_aP*
    dedendum_coefficient: float     # h_fP*
    root_radius_coefficient: float  # rho_fP*


@dataclass(frozen=True)
class SupportConfig:
    """Bearing supports, (pinion, gear)."""

    radial: tuple[float, float]   # N/m (x and y)
    axial: tuple[float, float]    # N/m (z)
    tilt: tuple[float, float]     # N·m/rad (theta_x and theta_y)
    damping_ratio: float


@dataclass(frozen=True)
class DynamicsConfig:
    mesh_damping_ratio: float
    helix_projection: str                       # "base" | "reference"
    harmonics: int
    mass: tuple[float, float] | None            # kg
    polar_inertia: tuple[float, float] | None   # kg m^2
    diametral_inertia: tuple[float, float] | None  # kg m^2
    model: str = "lumped"                       # "lumped" | "shafts" (docs/system-model.md)


@dataclass(frozen=True)
class LtcaConfig:
    positions_per_mesh_cycle: int
    points_per_contact_line: int
    fit_loads: tuple[float, float, float]   # N·m (pinion torque)
    stiffness_definition: str               # "secant" | "tangent"


@dataclass(frozen=True)
class ModificationConfig:
    axial_length_unit: str                   # "mm" | "cm" | "m"
    tip_relief_bounds: tuple[float, float]   # m
    crown_bounds: tuple[float, float]        # m


@dataclass(frozen=True)
class OperatingConfig:
    loads: tuple[float, ...]        # N·m pinion torque
    speeds_rpm: tuple[float, ...]   # pinion speed
    weights: tuple[float, ...]      # one per (load, speed), load-major, normalised to sum 1

    @property
    def conditions(self) -> tuple[tuple[float, float, float], ...]:
        """(torque N·m, speed rpm, weight) for every working condition, load-major."""
        out = []
        i = 0
        for load in self.loads:
            for speed in self.speeds_rpm:
                out.append((load, speed, self.weights[i]))
                i += 1
        return tuple(out)


@dataclass(frozen=True)
class LteExperimentConfig:
    torque: float      # N·m
    speed_rpm: float
    scheme: str


@dataclass(frozen=True)
class GratingConfig:
    lines: int
    interpolation: int
    accuracy_arcsec: float
    error_harmonics: tuple[int, ...]
    noise_arcsec: float
    seed: int


@dataclass(frozen=True)
class OptimizerConfig:
    population: int
    generations: int
    seed: int


@dataclass(frozen=True)
class Scheme:
    """A modification in the paper's coefficients (see :mod:`gear_twin.core.flank.modification`)."""

    name: str
    label: str
    a: float
    b: float
    lead_slope: float = 0.0   # m over the face: lead slope correction C_β (issue 12)


@dataclass(frozen=True)
class Config:
    pair: PairConfig
    material: MaterialConfig
    rack: RackConfig
    supports: SupportConfig
    dynamics: DynamicsConfig
    ltca: LtcaConfig
    modification: ModificationConfig
    operating: OperatingConfig
    lte_experiment: LteExperimentConfig
    grating: GratingConfig
    optimizer: OptimizerConfig
    schemes: tuple[Scheme, ...]
    objective: ObjectiveConfig = field(default_factory=lambda: ObjectiveConfig())
    uncertainty: UncertaintyConfig = field(default_factory=lambda: UncertaintyConfig())
    vehicle: VehicleConfig | None = field(default=None)
    duty_cycle: DutyCycleConfig | None = field(default=None)
    drive_line: DriveLineConfig | None = field(default=None)
    misalignment: MisalignmentConfig = field(default_factory=lambda: MisalignmentConfig())
    tolerance: ToleranceConfig = field(default_factory=lambda: ToleranceConfig())
    fe: FeConfig = field(default_factory=lambda: FeConfig())
    slice_compliance: ComplianceOptions = field(default_factory=lambda: ComplianceOptions())
    verification: VerificationConfig = field(default_factory=lambda: VerificationConfig())
    shafts: ShaftsConfig | None = field(default=None)
    paper_reference: Mapping[str, Any] = field(default_factory=dict)
    source: str = "<embedded default>"
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def scheme(self, name: str) -> Scheme:
        """The scheme called ``name`` (``unmodified`` gives a = b = 0)."""
        if name == "unmodified":
            return Scheme("unmodified", "Unmodified", 0.0, 0.0)
        for s in self.schemes:
            if s.name == name:
                return s
        names = [s.name for s in self.schemes] + ["unmodified"]
        raise ConfigError(f"scheme {name!r} is not defined{did_you_mean(name, names)}; "
                          f"known: {', '.join(names)}")


@dataclass(frozen=True)
class ObjectiveConfig:
    """Options of the objective (Eq. 35): ``mesh_harmonics`` N_b keeps the mesh harmonics
    1..N_b in X (None: all, the paper's)."""

    mesh_harmonics: int | None = None


@dataclass(frozen=True)
class UncertaintyConfig:
    """Plausible ranges of the parameters the paper does not publish (``gear-twin
    uncertainty``): each value is one variant, the others at their config value.

    ``solid_blank_hf``: Sainsot h_f of a solid blank; ``coupling_length_factor``: face
    coupling λ / whole depth; ``rim_coupling``: κ of Eq. 5 (adjacent teeth's shared
    foundation); ``beam_compliance_factor``: × the slice beam compliance of Eq. 2 — these
    four default to the FE calibration (1.4, 0.84, 0.37, 0.82) ± about 1–2 standard errors
    of the fit, widened to the FE's ≈4 % uncertainty; ``section``: slice directions
    ('normal', 'transverse');
    ``support_damping_ratio``: ζ of the supports; ``tilt_factor``: multiplier of the tilt
    stiffnesses; ``mesh_damping_ratio``: ξ of Eq. 17; ``torsion_projection``: Eq. 13's
    torsion term ('consistent' R θ cos β, 'printed' R θ cos φ cos β).
    """

    solid_blank_hf: tuple[float, ...] = (2.0, 3.0)
    coupling_length_factor: tuple[float, ...] = (0.6, 1.0)
    rim_coupling: tuple[float, ...] = (0.21, 0.47)
    beam_compliance_factor: tuple[float, ...] = (0.6, 1.05)
    section: tuple[str, ...] = ("transverse",)
    support_damping_ratio: tuple[float, ...] = (0.01, 0.05)
    tilt_factor: tuple[float, ...] = (0.25, 4.0)
    mesh_damping_ratio: tuple[float, ...] = (0.05, 0.15)
    torsion_projection: tuple[str, ...] = ("printed",)
    bearing_stiffness_factor: tuple[float, ...] = (0.5, 2.0)    # docs/system-model.md
    shaft_stiffness_factor: tuple[float, ...] = (0.8, 1.25)
    mass_factor: tuple[float, ...] = (0.8, 1.25)


@dataclass(frozen=True)
class VehicleConfig:
    """The BEV that drives the pinion (duty cycle, :mod:`gear_twin.core.duty.vehicle`), SI.

    The motor drives the pinion directly: pinion torque = motor torque, pinion speed =
    motor speed; ``overall_ratio`` is motor speed / wheel speed.
    """

    mass: float                    # kg, test mass
    rotating_mass_factor: float    # equivalent mass of the rotating parts / mass (>= 1)
    wheel_radius: float            # m, dynamic rolling radius
    overall_ratio: float           # motor / wheel speed
    driveline_efficiency: float    # motor -> wheel (0, 1]
    drag_area: float               # m^2, C_d A
    air_density: float             # kg/m^3
    rolling_resistance: float      # coefficient c_rr
    motor_max_torque: float        # N m
    motor_max_power: float         # W
    motor_max_speed_rpm: float     # rpm


@dataclass(frozen=True)
class DutyCycleConfig:
    """The speed trace and the torque x speed bins of the duty-cycle map."""

    trace: str                     # 'wltp_class3b' (shipped) or a CSV file path
    torque_bin_Nm: float           # width of a torque bin (pinion, N m)
    speed_bin_rpm: float           # width of a speed bin (pinion, rpm)
    min_weight: float              # bins with a smaller share of the drive time are dropped
    fit_loads_Nm: tuple[float, ...] | None = None   # Eq. 23 fit loads of the duty objective


@dataclass(frozen=True)
class DriveLineConfig:
    """The rig's drive line (``drive_line:``; assumed values, docs/drive-line.md), SI.

    Motor rotor inertia J_m and brake inertia J_b (kg m²), torsional coupling stiffnesses
    motor → pinion and gear → brake (N m/rad), their damping ratio, the PI speed
    controller of the drive (kp N m s/rad, ki N m/rad), the motor torque ripple (orders per
    motor revolution, amplitudes N m), and the twin's run-up (end speed rpm, duration s,
    pinion torque N m, sample rate Hz, samples per ROS block message).
    """

    motor_inertia: float
    brake_inertia: float
    input_coupling: float
    output_coupling: float
    coupling_damping_ratio: float
    speed_kp: float
    speed_ki: float
    ripple_orders: tuple[float, ...]
    ripple_amplitudes: tuple[float, ...]
    runup_speed_rpm: float
    runup_duration_s: float
    runup_torque: float
    sample_rate_Hz: float
    block_samples: int


# --------------------------------------------------------------------------- misalignment
@dataclass(frozen=True)
class MisalignmentConfig:
    """Nominal lead slope deviations of the mesh, m over the face along the line of action
    (sign: > 0 opens the gap towards z = +b/2, see gear_twin.core.contact.misalignment),
    the shafts' static tilt switch and the GA bounds of the lead slope correction (m;
    equal bounds = no third design variable)."""

    f_ma: float = 0.0
    f_hb: float = 0.0
    shaft_deflection: bool = False
    lead_slope_bounds: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class ToleranceConfig:
    """The robust objective's distribution (gear_twin.core.optimize.robust): mesh
    misalignment f_ma uniform in ``f_ma_range`` (m), and the modification amounts (tip
    relief, crown, lead slope) uniform within +- the ISO 1328-1 tolerances of ``grade``
    (f_Hα, f_fβ, f_Hβ), scaled by ``scale``; ``points`` nodes of the quadrature."""

    f_ma_range: tuple[float, float] = (-10e-6, 10e-6)
    iso1328_grade: int = 6
    scale: float = 1.0
    points: int = 5


@dataclass(frozen=True)
class VerificationConfig:
    """Section ``verification``: the GA's best ``candidates`` distinct designs re-ranked on
    a finer grid (``fine_positions_per_mesh_cycle`` x ``fine_points_per_contact_line``;
    None: the ltca grid's positions and twice its points), with the FE compliance when
    ``fe`` is ``auto`` and its cache exists; ``tie_tolerance_um`` (> 0; None: the ISO
    1328-1 profile / helix tolerances of ``tolerance.iso1328_grade``) below which two
    designs' amounts are equivalent (:mod:`gear_twin.core.optimize.verification`)."""

    candidates: int = 20
    fine_positions_per_mesh_cycle: int | None = None
    fine_points_per_contact_line: int | None = None
    fe: str = "auto"
    tie_tolerance_um: float | None = None


@dataclass(frozen=True)
class FeConfig:
    """``ltca.compliance`` (slice | fe) and the FE tooth model's mesh (section ``fe_mesh``).

    Sizes are in normal modules m_n: ``flank_size`` triangles on the loaded tooth,
    ``body_size`` at the rim, ``layer_size`` layer thickness along the face, ``rim_depth``
    rim below the root circle; ``grid_roll`` x ``grid_face`` load points on the flank;
    ``rim_coupling``: couple adjacent tooth pairs through the rim (FE response of the
    neighbour teeth); ``segment_teeth``: teeth of the FE segment (odd, >= 3).
    """

    compliance: str = "slice"
    flank_size: float = 0.5
    body_size: float = 2.0
    layer_size: float = 1.5
    rim_depth: float = 8.0
    grid_roll: int = 8
    grid_face: int = 12
    rim_coupling: bool = True
    segment_teeth: int = 7


#: the slice compliance's numeric options: (lo, hi, open at lo); |κ| <= 1/2 keeps the
#: tooth compliance C positive semi-definite, h_f is Sainsot's fitted range
COMPLIANCE_OPTION_RANGES = {
    "coupling_length_factor": (0.0, COUPLING_LENGTH_FACTOR_MAX, True),
    "solid_blank_hf": (*SAINSOT_HF_RANGE, False),
    "rim_coupling": (-RIM_COUPLING_LIMIT, RIM_COUPLING_LIMIT, False),
    "beam_compliance_factor": (0.0, BEAM_COMPLIANCE_FACTOR_MAX, True)}
#: the slice directions of the compliance model
SECTIONS = ("normal", "transverse")


def compliance_option_problem(name: str, value: Any) -> str | None:
    """Why ``value`` is not admissible for the compliance option ``name`` (None: it is):
    the one rule of :class:`ComplianceOptions`, of the ``slice_compliance:`` section and
    of its ``uncertainty:`` variants."""
    if name == "section":
        return None if value in SECTIONS else "must be 'normal' or 'transverse'"
    lo, hi, open_lo = COMPLIANCE_OPTION_RANGES[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "must be a number"
    if name == "coupling_length_factor":   # a length: > 0; its upper bound a sanity limit
        return "must be > 0" if not value > lo else \
            (f"must be <= {hi:g}" if value > hi else None)
    inside = (lo < value if open_lo else lo <= value) and value <= hi
    return None if inside else f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}]"


@dataclass(frozen=True)
class ComplianceOptions:
    """Section ``slice_compliance``: the options of the analytic slice tooth compliance
    (:mod:`gear_twin.core.contact.compliance`; part of its cache key).

    ``section``: ``normal`` (default) — slices of the helical tooth *plate* (sections
    normal to the local helix, the flank load resolved on the plate, per unit axial
    width); ``transverse`` — plain transverse spur slices loaded by the transverse
    component cos β_b of the normal force (the common "slice method"; identical for
    β = 0). ``coupling_length_factor``: λ / tooth whole depth of Eq. (4).
    ``solid_blank_hf``: Sainsot's h_f = r_f / r_int used when the bore is 0.
    ``rim_coupling``: κ of Eq. (5), the share of the foundation (body) compliance that
    adjacent teeth have in common; in [−RIM_COUPLING_LIMIT, RIM_COUPLING_LIMIT], where
    C stays PSD for any number of tooth pairs (0: tooth pairs uncoupled).
    ``beam_compliance_factor``: multiplier of the slice beam part of Eq. (2) (bending,
    shear, axial; the foundation and Hertz terms are not scaled).
    The defaults are the FE calibration (:mod:`gear_twin.limits`), the embedded config's
    values; ``gear-twin fe-compliance --calibrate`` fits them for the config's own pair.
    A bad value raises GearTwinError naming the option (:func:`compliance_option_problem`).
    """

    section: str = "normal"
    coupling_length_factor: float = COUPLING_LENGTH_FACTOR
    solid_blank_hf: float = SOLID_BLANK_HF
    rim_coupling: float = RIM_COUPLING
    beam_compliance_factor: float = BEAM_COMPLIANCE_FACTOR

    def __post_init__(self):
        for name in ("section", *COMPLIANCE_OPTION_RANGES):
            value = getattr(self, name)
            why = compliance_option_problem(name, value)
            if why:
                raise GearTwinError(f"{name} = {value!r}: {why}")
