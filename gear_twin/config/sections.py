"""Parsers of the config sections beyond the paper's pair and method (issues 12–14).

``objective:`` (band limit of Eq. 35), ``uncertainty:`` (the unpublished parameters'
variants), ``vehicle:`` and ``duty_cycle:`` (the working map), ``drive_line:`` (the rig's
drive line), ``misalignment:`` and ``tolerance:`` (the robust objective), ``fe_mesh:`` with
``ltca.compliance`` (the FE tooth compliance). Each takes the
:class:`~gear_twin.config.checks.Checker` of its section (or of the top level) and returns
its frozen dataclass of :mod:`gear_twin.config.schema`; :func:`gear_twin.config.loader.load_config`
calls them.
"""
from __future__ import annotations


from gear_twin.config.checks import Checker
from gear_twin.config.schema import (
    COMPLIANCE_OPTION_RANGES,
    ComplianceOptions,
    compliance_option_problem,
    FeConfig,
    DriveLineConfig,
    DutyCycleConfig,
    DynamicsConfig,
    ObjectiveConfig,
    UncertaintyConfig,
    MisalignmentConfig,
    VehicleConfig,
    ToleranceConfig,
    VerificationConfig,
)
from gear_twin.units import KW, MM, UM


def parse_objective(top: Checker, dynamics: DynamicsConfig) -> ObjectiveConfig:
    """``objective:`` (mesh harmonics 1..N_b kept in Eq. 35; null: all, <= dynamics.harmonics)."""
    c = top.sub("objective")
    c.no_unknown(("mesh_harmonics",))
    if c.get("mesh_harmonics") is None:
        return ObjectiveConfig(None)
    n = c.integer("mesh_harmonics", 1, dynamics.harmonics)
    return ObjectiveConfig(n)


def _compliance_option(c: Checker, key: str, value, suffix: str = ""):
    """One compliance option of the config: a number (or a slice direction) checked by
    the one rule of :class:`ComplianceOptions` (:func:`compliance_option_problem`)."""
    if key != "section":
        value = c.number(key, value=value, key_suffix=suffix)
    why = compliance_option_problem(key, value)
    if why:
        c.fail(key + suffix, value, why)
    return value


def parse_uncertainty(c: Checker) -> UncertaintyConfig:
    """``uncertainty:`` the variants of ``gear-twin uncertainty`` (each list may be empty)."""
    keys = ("solid_blank_hf", "coupling_length_factor", "rim_coupling",
            "beam_compliance_factor", "section", "support_damping_ratio", "tilt_factor",
            "mesh_damping_ratio", "torsion_projection", "bearing_stiffness_factor",
            "shaft_stiffness_factor", "mass_factor")
    c.no_unknown(keys)
    out = {}
    for key in ("section", *COMPLIANCE_OPTION_RANGES):   # the compliance options' own rule
        out[key] = tuple(_compliance_option(c, key, v, f"[{i}]")
                         for i, v in enumerate(c.seq(key, min_len=0)))
    ranges = {"support_damping_ratio": (0.0, 1.0, False), "tilt_factor": (0.0, 1e3, True),
              "mesh_damping_ratio": (0.0, 1.0, False),
              **dict.fromkeys(("bearing_stiffness_factor", "shaft_stiffness_factor", "mass_factor"), (0.0, 1000.0, True))}
    for key, (lo, hi, open_lo) in ranges.items():
        vals = c.seq(key, min_len=0)
        out[key] = tuple(c.number(key, lo, hi, "", open_lo, value=v, key_suffix=f"[{i}]")
                         for i, v in enumerate(vals))
    vals = c.seq("torsion_projection", min_len=0)
    for i, v in enumerate(vals):
        if v not in ("consistent", "printed"):
            c.fail(f"torsion_projection[{i}]", v, "must be one of consistent, printed")
    out["torsion_projection"] = tuple(str(v) for v in vals)
    return UncertaintyConfig(**out)


def parse_vehicle(c: Checker) -> VehicleConfig:
    """``vehicle:``: the BEV of the duty cycle (SI in the dataclass)."""
    c.no_unknown(("mass_kg", "rotating_mass_factor", "wheel_radius_mm", "overall_ratio",
                  "driveline_efficiency", "drag_area_m2", "air_density_kg_m3",
                  "rolling_resistance", "motor_max_torque_Nm", "motor_max_power_kW",
                  "motor_max_speed_rpm"))
    return VehicleConfig(c.number("mass_kg", 0.0, 1e5, "kg", True),
                         c.number("rotating_mass_factor", 1.0, 2.0),
                         c.number("wheel_radius_mm", 50.0, 2000.0, "mm") * MM,
                         c.number("overall_ratio", 0.0, 100.0, open_lo=True),
                         c.number("driveline_efficiency", 0.0, 1.0, open_lo=True),
                         c.number("drag_area_m2", 0.0, 100.0, "m^2"),
                         c.number("air_density_kg_m3", 0.0, 10.0, "kg/m^3"),
                         c.number("rolling_resistance", 0.0, 0.5),
                         c.number("motor_max_torque_Nm", 0.0, 1e5, "N m", True),
                         c.number("motor_max_power_kW", 0.0, 1e5, "kW", True) * KW,
                         c.number("motor_max_speed_rpm", 0.0, 1e6, "rpm", True))


def parse_duty_cycle(c: Checker) -> DutyCycleConfig:
    """``duty_cycle:``: the speed trace and the bins of the torque x speed map."""
    c.no_unknown(("trace", "torque_bin_Nm", "speed_bin_rpm", "min_weight", "fit_loads_Nm"))
    raw_fit = c.seq("fit_loads_Nm", 3, allow_none=True)
    fit = None
    if raw_fit is not None:
        fit = tuple(sorted(c.number("fit_loads_Nm", 0.0, 1e6, "N m", True, value=v,
                                    key_suffix=f"[{i}]") for i, v in enumerate(raw_fit)))
        if len(set(fit)) != 3:
            c.fail("fit_loads_Nm", list(fit), "needs three different loads")
    return DutyCycleConfig(c.string("trace"),
                           c.number("torque_bin_Nm", 0.0, 1e5, "N m", True),
                           c.number("speed_bin_rpm", 0.0, 1e6, "rpm", True),
                           c.number("min_weight", 0.0, 0.5), fit)


def parse_drive_line(c: Checker) -> DriveLineConfig:
    """``drive_line:`` (docs/drive-line.md): rig drive line, PI, ripple, the twin's run-up."""
    c.no_unknown(("motor_inertia_kg_m2", "brake_inertia_kg_m2", "input_coupling_Nm_per_rad",
                  "output_coupling_Nm_per_rad", "coupling_damping_ratio",
                  "speed_kp_Nm_s_per_rad", "speed_ki_Nm_per_rad", "ripple_orders",
                  "ripple_amplitudes_Nm", "runup_speed_rpm", "runup_duration_s",
                  "runup_torque_Nm", "sample_rate_Hz", "block_samples"))
    orders = c.numbers("ripple_orders", 0.0, 1000.0, open_lo=True, min_len=0)
    amps = c.numbers("ripple_amplitudes_Nm", 0.0, 1e5, "N m", min_len=0)
    if len(orders) != len(amps):
        c.fail("ripple_amplitudes_Nm", list(amps),
               f"needs one amplitude per ripple order ({len(orders)})")
    return DriveLineConfig(
        c.number("motor_inertia_kg_m2", 0.0, 1e3, "kg m^2", True),
        c.number("brake_inertia_kg_m2", 0.0, 1e3, "kg m^2", True),
        c.number("input_coupling_Nm_per_rad", 0.0, 1e15, "N m/rad", True),
        c.number("output_coupling_Nm_per_rad", 0.0, 1e15, "N m/rad", True),
        c.number("coupling_damping_ratio", 0.0, 1.0),
        c.number("speed_kp_Nm_s_per_rad", 0.0, 1e6, "N m s/rad"),
        c.number("speed_ki_Nm_per_rad", 0.0, 1e8, "N m/rad"),
        orders, amps,
        c.number("runup_speed_rpm", 0.0, 20000.0, "rpm", True),
        c.number("runup_duration_s", 0.0, 1e4, "s", True),
        c.number("runup_torque_Nm", 0.0, 1e4, "N m", True),
        c.number("sample_rate_Hz", 1000.0, 1e7, "Hz"),
        c.integer("block_samples", 1, 1_000_000))


def parse_misalignment(top: Checker) -> MisalignmentConfig:
    """``misalignment``: f_ma_um, f_hb_um (µm over the face), shaft_deflection (bool),
    lead_slope_bounds_um [lo, hi] (µm; lo = hi: no lead slope design variable)."""
    if "misalignment" not in top.data:
        return MisalignmentConfig()
    c = top.sub("misalignment")
    c.no_unknown(("f_ma_um", "f_hb_um", "shaft_deflection", "lead_slope_bounds_um"))
    sd = c.get("shaft_deflection")
    if not isinstance(sd, bool):
        c.fail("shaft_deflection", sd, "must be true or false")
    lo, hi = c.pair_numbers("lead_slope_bounds_um", -1000.0, 1000.0, "um", scale=UM)
    if hi < lo:
        c.fail("lead_slope_bounds_um", [lo / UM, hi / UM], "needs lower <= upper")
    return MisalignmentConfig(c.number("f_ma_um", -1000.0, 1000.0, "um") * UM,
                              c.number("f_hb_um", -1000.0, 1000.0, "um") * UM, sd, (lo, hi))


def parse_tolerance(top: Checker) -> ToleranceConfig:
    """``tolerance``: f_ma_range_um [lo, hi], iso1328_grade (1..11), scale (>= 0) on the
    ISO 1328 amounts, points (>= 1) of the robust quadrature."""
    if "tolerance" not in top.data:
        return ToleranceConfig()
    c = top.sub("tolerance")
    c.no_unknown(("f_ma_range_um", "iso1328_grade", "scale", "points"))
    lo, hi = c.pair_numbers("f_ma_range_um", -1000.0, 1000.0, "um", scale=UM)
    if hi < lo:
        c.fail("f_ma_range_um", [lo / UM, hi / UM], "needs lower <= upper")
    return ToleranceConfig((lo, hi), c.integer("iso1328_grade", 1, 11),
                           c.number("scale", 0.0, 100.0), c.integer("points", 1, 1000))


def parse_verification(top: Checker) -> VerificationConfig:
    """``verification``: candidates (1..200), fine_positions_per_mesh_cycle /
    fine_points_per_contact_line (null: the ltca grid's positions, twice its points),
    fe (auto | off), tie_tolerance_um (> 0; null: the ISO 1328 tolerances)."""
    if "verification" not in top.data:
        return VerificationConfig()
    c = top.sub("verification")
    c.no_unknown(("candidates", "fine_positions_per_mesh_cycle",
                  "fine_points_per_contact_line", "fe", "tie_tolerance_um"))
    grid = [None if c.get(k) is None else c.integer(k, 4, 4096)
            for k in ("fine_positions_per_mesh_cycle", "fine_points_per_contact_line")]
    tie = None if c.get("tie_tolerance_um") is None else \
        c.number("tie_tolerance_um", 0.0, 1000.0, "um", open_lo=True)
    return VerificationConfig(c.integer("candidates", 1, 200), grid[0], grid[1],
                              c.choice("fe", ("auto", "off")), tie)


def parse_fe(top: Checker) -> FeConfig:
    """``ltca.compliance`` and the FE mesh settings (section ``fe_mesh``)."""
    compliance = top.sub("ltca").choice("compliance", ("slice", "fe"))
    c = top.sub("fe_mesh")
    c.no_unknown(("flank_size_modules", "body_size_modules", "layer_size_modules",
                  "rim_depth_modules", "grid_roll", "grid_face", "rim_coupling",
                  "segment_teeth"))
    coupling = c.get("rim_coupling")
    if not isinstance(coupling, bool):
        c.fail("rim_coupling", coupling, "must be true or false")
    return FeConfig(compliance,
                    c.number("flank_size_modules", 0.05, 5.0),
                    c.number("body_size_modules", 0.1, 20.0),
                    c.number("layer_size_modules", 0.1, 20.0),
                    c.number("rim_depth_modules", 0.5, 50.0),
                    c.integer("grid_roll", 2, 64),
                    c.integer("grid_face", 2, 128),
                    coupling,
                    c.integer("segment_teeth", 3, 15))


def parse_slice_compliance(c: Checker) -> ComplianceOptions:
    """``slice_compliance:`` the slice model's options (:class:`ComplianceOptions`, whose
    one rule checks them: Sainsot's h_f fit 1.4–7; |κ| <= 1/2 keeps C positive
    semi-definite; docs/fe-compliance.md)."""
    keys = ("section", *COMPLIANCE_OPTION_RANGES)
    c.no_unknown(keys)
    return ComplianceOptions(**{k: _compliance_option(c, k, c.get(k)) for k in keys})
