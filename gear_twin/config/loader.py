"""Configuration: load, merge and validate a gear pair / rig description.

The embedded default ``config/bev_input_stage.yaml`` is the paper's pair (Table 2) with the
documented defaults of DESIGN.md §5. A user file may be partial: it is deep-merged over the
default. Every value is checked (type, range, unknown keys) and a bad one raises
:class:`~gear_twin.errors.ConfigError` with a one-line message naming the dotted key and
the value, e.g.::

    gear_pair.helix_angle_deg = 95.0: must be in [0, 45] deg

Config files carry units in their key names (mm, deg, rpm, GPa); the dataclasses below
are SI (m, rad, Pa, N·m, rad/s) except where a field name says otherwise. Whether the
pair is physically consistent and computable is the core's check
(:func:`gear_twin.core.admissible.check`), run before any model is built.

Example
-------
>>> cfg = load_config()
>>> cfg.pair.teeth
(22, 59)
>>> round(cfg.pair.normal_module / MM, 3)
2.0
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any
from collections.abc import Mapping

from gear_twin.config.checks import TEETH_RANGE, Checker
from gear_twin.config.schema import (
    Config,
    DynamicsConfig,
    GratingConfig,
    LtcaConfig,
    LteExperimentConfig,
    MaterialConfig,
    ModificationConfig,
    OperatingConfig,
    OptimizerConfig,
    PairConfig,
    RackConfig,
    Scheme,
    SupportConfig,
)
from gear_twin.config.sections import (parse_drive_line, parse_duty_cycle, parse_fe,
                                       parse_slice_compliance,
                                       parse_misalignment,
                                       parse_objective, parse_tolerance, parse_uncertainty,
                                       parse_verification,
                                       parse_vehicle)
from gear_twin.config.shafts_section import parse_shafts
from gear_twin.config.yaml_safe import read_config_yaml
from gear_twin.errors import did_you_mean
from gear_twin.limits import A_MAX, GENERATIONS_RANGE, POPULATION_RANGE
from gear_twin.runtime.resources import config_path
from gear_twin.units import DEG, GPA, MM, UM


DEFAULT_CONFIG_NAME = "bev_input_stage.yaml"



#: each two of the three fit loads must differ by this fraction of the larger. The fit is
#: robust far below it (`gear-twin tvms --loads 175,325 --fit-loads 100,X,400 --positions 8
#: --points 4`: max fit error 0.067 % for X = 100.0000001 and 100.000000001, i.e. 1e-9 and
#: 1e-11 relative, 0.047 % for X = 250); at X = 100.00000000001 (1e-13) the fit itself
#: refuses the loads as equal. 1e-10 sits just above that, with a margin
FIT_LOAD_MIN_SEPARATION = 1e-10

#: bounds of optimizer.seed (also of --seed); those of population / generations
#: (POPULATION_RANGE, GENERATIONS_RANGE) come from the leaf gear_twin.limits
SEED_RANGE = (0, 2**32 - 1)



#: most working conditions (loads x speeds) of operating (and of --loads x --speeds-rpm)
MAX_CONDITIONS = 10_000



#: bounds of dynamics.mass_kg / *_inertia_kg_m2: below them the 12-DOF model's modes are
#: beyond floating point (5e-324 kg gave a ZeroDivisionError, 1e-300 kg m^2 NaN); the
#: derived blank of a 10-tooth 0.1 mm-module pinion 1 mm wide has 7.1e-6 kg, 1.0e-12 kg m^2
MASS_RANGE_KG = (1e-9, 1e5)



#: narrowest face (mm): 1e-300 mm gave a ZeroDivisionError in the geometry (1e-6 mm still
#: computes); smallest fit load (N m): [1e-300, 1e-200, 1e-100] passed the config, then the
#: fit found their normal forces equal at its 1e-9 N resolution
MIN_FACE_WIDTH_MM = 1e-3



MIN_FIT_LOAD_NM = 1e-3



#: largest pinion torque (N m) and speed (rpm) of the config (and of --torque, --speed-rpm)
MAX_TORQUE_NM = 1e6



MAX_SPEED_RPM = 1e5
#: largest lead slope correction of a scheme (µm over the face; the GA bounds' limit too)
LEAD_SLOPE_MAX_UM = 1000.0



INERTIA_RANGE_KG_M2 = (1e-18, 1e4)



_SECTIONS = ("gear_pair", "material", "basic_rack", "supports", "dynamics", "ltca",
             "modification", "operating", "lte_experiment", "grating", "optimizer",
             "schemes", "paper_reference", "objective", "uncertainty", "vehicle",
             "duty_cycle", "drive_line", "misalignment", "tolerance", "fe_mesh",
             "slice_compliance", "verification", "shafts")



def _parse_pair(c: Checker) -> PairConfig:
    c.no_unknown(("teeth", "hand", "normal_module_mm", "normal_pressure_angle_deg",
                  "helix_angle_deg", "face_width_mm", "profile_shift", "center_distance_mm",
                  "tip_diameter_mm", "bore_diameter_mm"))
    teeth_raw = c.seq("teeth", 2)
    teeth = tuple(c.integer("teeth", *TEETH_RANGE, value=t, key_suffix=f"[{i}]")
                  for i, t in enumerate(teeth_raw))
    hands = c.seq("hand", 2)
    for i, h in enumerate(hands):
        if h not in ("right", "left"):
            c.fail(f"hand[{i}]", h, "must be 'right' or 'left'")
    beta = c.number("helix_angle_deg", 0.0, 45.0, "deg") * DEG
    if beta > 0 and hands[0] == hands[1]:
        c.fail("hand", hands, "an external helical pair needs opposite hands")
    mn = c.number("normal_module_mm", 0.1, 50.0, "mm") * MM
    alpha = c.number("normal_pressure_angle_deg", 10.0, 30.0, "deg") * DEG
    b = c.pair_numbers("face_width_mm", MIN_FACE_WIDTH_MM, 1000.0, "mm", scale=MM)
    x = c.pair_numbers("profile_shift", -1.5, 2.0)
    a = c.get("center_distance_mm")
    center = None if a is None else c.number("center_distance_mm", 0.0, 1e5, "mm",
                                             open_lo=True) * MM
    tip = c.pair_numbers("tip_diameter_mm", 0.0, 1e5, "mm", open_lo=True, scale=MM,
                         allow_none=True)
    bore = c.pair_numbers("bore_diameter_mm", 0.0, 1e5, "mm", scale=MM)
    return PairConfig(teeth=teeth, hand=(hands[0], hands[1]), normal_module=mn,
                      normal_pressure_angle=alpha, helix_angle=beta, face_width=b,
                      profile_shift=x, center_distance=center, tip_diameter=tip,
                      bore_diameter=bore)



def fit_loads_problem(loads) -> str | None:
    """Why three fit loads (N m, > 0, different) cannot carry the Eq. 23 fit, or None:
    each two must differ by :data:`FIT_LOAD_MIN_SEPARATION` of the larger (the config's
    ``ltca.fit_loads_Nm`` and ``tvms --fit-loads`` alike)."""
    close = min((abs(x - y) / max(x, y), x, y) for i, x in enumerate(loads)
                for y in loads[i + 1:])
    if close[0] >= FIT_LOAD_MIN_SEPARATION:
        return None
    return (f"each two loads must differ by at least {FIT_LOAD_MIN_SEPARATION:g} of the "
            f"larger ({close[1]:.17g} and {close[2]:.17g} N m differ by "
            f"{abs(close[1] - close[2]):.3g}: the Eq. 23 fit cannot tell them apart)")



def checked_fit_loads(c: Checker, values) -> tuple[float, ...]:
    """The three ``fit_loads_Nm`` of ``c``'s section (N m, as given) checked: each a number
    in [MIN_FIT_LOAD_NM, 1e6], three different, separated (:func:`fit_loads_problem`);
    the loader and :func:`gear_twin.config.variation.with_section` both check with it."""
    loads = tuple(c.number("fit_loads_Nm", MIN_FIT_LOAD_NM, 1e6, "N m", value=v,
                           key_suffix=f"[{i}]") for i, v in enumerate(values))
    if len(loads) != 3 or len(set(loads)) != 3:
        c.fail("fit_loads_Nm", list(values), "needs three different loads")
    why = fit_loads_problem(loads)
    if why:
        c.fail("fit_loads_Nm", list(values), why)
    return loads


#: supports: (SupportConfig field, key, upper bound, unit) of the stiffnesses (each > 0)
SUPPORT_STIFFNESSES = (("radial", "radial_N_per_m", 1e13, "N/m"),
                       ("axial", "axial_N_per_m", 1e13, "N/m"),
                       ("tilt", "tilt_Nm_per_rad", 1e12, "N m/rad"))
#: bounds of supports.damping_ratio and dynamics.mesh_damping_ratio
DAMPING_RATIO_RANGE = (0.0, 1.0)
#: dynamics.helix_projection
HELIX_PROJECTIONS = ("base", "reference")


def _parse(raw: Mapping[str, Any], source: str) -> Config:
    top = Checker(raw, "")
    top.no_unknown(_SECTIONS)
    pair = _parse_pair(top.sub("gear_pair"))

    c = top.sub("material")
    c.no_unknown(("youngs_modulus_GPa", "poisson_ratio", "density_kg_m3"))
    material = MaterialConfig(c.number("youngs_modulus_GPa", 1.0, 1000.0, "GPa") * GPA,
                              c.number("poisson_ratio", 0.0, 0.5, open_lo=True),
                              c.number("density_kg_m3", 100.0, 30000.0, "kg/m^3"))

    c = top.sub("basic_rack")
    c.no_unknown(("addendum_coefficient", "dedendum_coefficient", "root_radius_coefficient"))
    rack = RackConfig(c.number("addendum_coefficient", 0.5, 1.5),
                      c.number("dedendum_coefficient", 0.8, 1.8),
                      c.number("root_radius_coefficient", 0.0, 0.6))
    if rack.dedendum_coefficient <= rack.addendum_coefficient:
        c.fail("dedendum_coefficient", rack.dedendum_coefficient,
               f"must exceed addendum_coefficient ({rack.addendum_coefficient:g})")

    c = top.sub("supports")
    c.no_unknown(("radial_N_per_m", "axial_N_per_m", "tilt_Nm_per_rad", "damping_ratio"))
    supports = SupportConfig(*(c.pair_numbers(key, 0.0, hi, unit, True)
                               for _field, key, hi, unit in SUPPORT_STIFFNESSES),
                             c.number("damping_ratio", *DAMPING_RATIO_RANGE))

    c = top.sub("dynamics")
    c.no_unknown(("mesh_damping_ratio", "helix_projection", "harmonics", "mass_kg",
                  "polar_inertia_kg_m2", "diametral_inertia_kg_m2", "model"))
    dynamics = DynamicsConfig(
        c.number("mesh_damping_ratio", *DAMPING_RATIO_RANGE),
        c.choice("helix_projection", HELIX_PROJECTIONS),
        c.integer("harmonics", 4, 512),
        c.pair_numbers("mass_kg", *MASS_RANGE_KG, "kg", allow_none=True),
        c.pair_numbers("polar_inertia_kg_m2", *INERTIA_RANGE_KG_M2, "kg m^2",
                       allow_none=True),
        c.pair_numbers("diametral_inertia_kg_m2", *INERTIA_RANGE_KG_M2, "kg m^2",
                       allow_none=True),
        c.choice("model", ("lumped", "shafts")) if "model" in c.data else "lumped")

    c = top.sub("ltca")
    c.no_unknown(("positions_per_mesh_cycle", "points_per_contact_line", "fit_loads_Nm",
                  "stiffness_definition", "compliance"))
    fit_loads = checked_fit_loads(c, c.seq("fit_loads_Nm", 3))
    ltca = LtcaConfig(c.integer("positions_per_mesh_cycle", 8, 512),
                      c.integer("points_per_contact_line", 4, 200),
                      tuple(sorted(fit_loads)),
                      c.choice("stiffness_definition", ("secant", "tangent")))

    c = top.sub("modification")
    c.no_unknown(("axial_length_unit", "bounds"))
    unit = c.choice("axial_length_unit", ("mm", "cm", "m"))
    bc = c.sub("bounds")
    bc.no_unknown(("tip_relief_um", "crown_um"))
    tip_b = bc.pair_numbers("tip_relief_um", 0.0, 1000.0, "um", scale=UM)
    crown_b = bc.pair_numbers("crown_um", 0.0, 1000.0, "um", scale=UM)
    for name, (lo, hi) in (("tip_relief_um", tip_b), ("crown_um", crown_b)):
        if hi <= lo:
            bc.fail(name, [lo / UM, hi / UM], "upper bound must exceed the lower bound")
    modification = ModificationConfig(unit, tip_b, crown_b)

    c = top.sub("operating")
    c.no_unknown(("loads_Nm", "speeds_rpm", "weights"))
    loads = c.numbers("loads_Nm", 0.0, MAX_TORQUE_NM, "N m", True)
    speeds = c.numbers("speeds_rpm", 0.0, MAX_SPEED_RPM, "rpm", True)
    n_cond = len(loads) * len(speeds)
    if n_cond > MAX_CONDITIONS:
        c.fail("loads_Nm", f"{len(loads)} loads x {len(speeds)} speeds",
               f"at most {MAX_CONDITIONS} working conditions")
    w = c.numbers("weights", 0.0, None, allow_none=True)
    if w is None:
        w = (1.0,) * n_cond
    elif len(w) != n_cond:
        c.fail("weights", list(w), f"needs one weight per load x speed ({n_cond})")
    total = sum(w)
    if not math.isfinite(total):
        c.fail("weights", list(w), "their sum overflows to inf: scale them down (only their "
               "ratios matter)")
    if total <= 0:
        c.fail("weights", list(w), "must not all be zero")
    operating = OperatingConfig(loads, speeds, tuple(x / total for x in w))

    schemes_raw = top.get("schemes")
    if not isinstance(schemes_raw, list):
        top.fail("schemes", schemes_raw, "must be a list of {name, label, a, b}")
    schemes = []
    for i, s in enumerate(schemes_raw):
        sc = Checker(s, f"schemes[{i}]")
        sc.no_unknown(("name", "label", "a", "b", "lead_slope_um"))
        name = sc.string("name")
        if name == "unmodified" or name in [x.name for x in schemes]:
            sc.fail("name", name, "must be unique and not 'unmodified'")
        schemes.append(Scheme(name, str(s.get("label", name)),
                              sc.number("a", 0.0, A_MAX, "1/mm"),
                              sc.number("b", 0.0, 1.0),
                              (sc.number("lead_slope_um", -LEAD_SLOPE_MAX_UM,
                                         LEAD_SLOPE_MAX_UM, "um")
                               if s.get("lead_slope_um") is not None else 0.0) * UM))

    c = top.sub("lte_experiment")
    c.no_unknown(("torque_Nm", "speed_rpm", "scheme"))
    lte = LteExperimentConfig(c.number("torque_Nm", 0.0, MAX_TORQUE_NM, "N m", True),
                              c.number("speed_rpm", 0.0, MAX_SPEED_RPM, "rpm", True),
                              c.string("scheme"))
    known = [s.name for s in schemes] + ["unmodified"]
    if lte.scheme not in known:
        c.fail("scheme", lte.scheme, f"is not a defined scheme{did_you_mean(lte.scheme, known)}")

    c = top.sub("grating")
    c.no_unknown(("lines", "interpolation", "accuracy_arcsec", "error_harmonics",
                  "noise_arcsec", "seed"))
    harm = c.seq("error_harmonics", min_len=0)
    grating = GratingConfig(c.integer("lines", 100, 10_000_000),
                            c.integer("interpolation", 1, 1_000_000),
                            c.number("accuracy_arcsec", 0.0, 100.0, "arcsec"),
                            tuple(c.integer("error_harmonics", 1, 1000, value=h,
                                            key_suffix=f"[{i}]") for i, h in enumerate(harm)),
                            c.number("noise_arcsec", 0.0, 100.0, "arcsec"),
                            c.integer("seed", 0, 2**32 - 1))

    c = top.sub("optimizer")
    c.no_unknown(("population", "generations", "seed"))
    optimizer = OptimizerConfig(c.integer("population", *POPULATION_RANGE),
                                c.integer("generations", *GENERATIONS_RANGE),
                                c.integer("seed", *SEED_RANGE))

    ref = raw.get("paper_reference", {}) or {}
    if not isinstance(ref, Mapping):
        top.fail("paper_reference", ref, "must be a mapping")

    extra = {"objective": parse_objective(top, dynamics),
             "uncertainty": parse_uncertainty(top.sub("uncertainty")),
             "vehicle": parse_vehicle(top.sub("vehicle")),
             "duty_cycle": parse_duty_cycle(top.sub("duty_cycle")),
             "drive_line": parse_drive_line(top.sub("drive_line")),
             "misalignment": parse_misalignment(top),
             "tolerance": parse_tolerance(top),
             "slice_compliance": parse_slice_compliance(top.sub("slice_compliance")),
             "verification": parse_verification(top),
             "shafts": parse_shafts(top.sub("shafts"), material) if "shafts" in raw else None}
    cfg = Config(pair, material, rack, supports, dynamics, ltca, modification, operating,
                 lte, grating, optimizer, tuple(schemes), **extra, fe=parse_fe(top),
                 paper_reference=ref, source=source, raw=raw)
    return cfg



# --------------------------------------------------------------------------- loading
def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict:
    """``over`` merged into a copy of ``base`` (mappings merged, everything else replaced)."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out



def default_config_path() -> Path:
    """Path of the embedded default ``bev_input_stage.yaml``."""
    return Path(config_path(DEFAULT_CONFIG_NAME))



def _read_yaml(path: Path) -> Mapping[str, Any]:
    """The top-level mapping of a config file (:func:`~gear_twin.config.yaml_safe.read_config_yaml`:
    bounded size, duplicate keys and alias bombs refused)."""
    return read_config_yaml(path)



def load_config(path: str | Path | None = None,
                overrides: Mapping[str, Any] | None = None) -> Config:
    """Load and validate a config.

    Parameters
    ----------
    path : file to merge over the embedded default (None: the default alone).
    overrides : nested mapping merged last (same keys and units as the YAML).

    Raises
    ------
    ConfigError : one line naming the bad key and value.
    """
    default = _read_yaml(default_config_path())
    raw: Mapping[str, Any] = default
    source = "<embedded default>"
    if path is not None:
        user = _read_yaml(path)
        raw = deep_merge(raw, user)
        source = str(path)
    if overrides:
        raw = deep_merge(raw, overrides)
    return _parse(raw, source)



def config_with(cfg: Config, overrides: Mapping[str, Any]) -> Config:
    """A new validated config: ``cfg``'s raw values with ``overrides`` merged in (for the
    front ends, which hold the file's mapping; the core varies a Config with
    :func:`gear_twin.config.variation.with_section`, whose changes are not in ``raw``)."""
    return _parse(deep_merge(cfg.raw, overrides), cfg.source)
