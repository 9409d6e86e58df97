"""Names, defaults and numeric limits shared by the CLI, the config reader and the core.

A leaf module: it imports only :mod:`gear_twin.units` (itself only :mod:`math`), so the
command-line front door (``gear-twin --help``, ``gear-twin <command> --help``) defines
its options from the same values the core uses without loading numpy or scipy. Each
value is defined here once; the module that owns the concept imports it from here
(``gear_twin.config.loader``, ``gear_twin.core.rig.scenario``,
``gear_twin.core.optimize.pareto`` / ``uncertainty``, ``gear_twin.core.dynamics.runup``,
``gear_twin.io.measured_bag`` / ``csv_import``, the config parsers and the models'
admissible ranges of ``gear_twin.core.flank`` / ``gear_twin.core.contact``).

>>> SCENARIOS[0], POPULATION_RANGE
('lte-experiment', (2, 100000))
>>> ANGLE_UNITS["arcsec"] == ARCSEC
True
"""
from __future__ import annotations

from gear_twin.units import ARCMIN, ARCSEC, DEG, REV, RPM

# ------------------------------------------- the models' admissible inputs (config + core)
#: upper bound of a (1/mm); a geometry may allow less (:func:`gear_twin.core.flank.deviation.a_limit`)
A_MAX = 0.1
#: the range of h_f = r_f / r_int over which Sainsot's formula was fitted
SAINSOT_HF_RANGE = (1.4, 7.0)
#: |κ| <= 1/2 keeps the tridiagonal pair matrix of Eq. (5) PSD for any number of pairs
RIM_COUPLING_LIMIT = 0.5
#: largest multiplier of the slice beam compliance (bending + shear + axial of Eq. 2)
BEAM_COMPLIANCE_FACTOR_MAX = 2.0
#: largest face-coupling length λ / whole depth of Eq. (4)
COUPLING_LENGTH_FACTOR_MAX = 100.0

# ------------------------------------------- the slice compliance's defaults (config + core)
# The four free parameters below are calibrated to the FE tooth compliance of
# gear_twin.core.contact.fe (docs/fe-compliance.md, "Calibration of the slice model":
# least squares on the TVMS mean and |h1..h8| (each harmonic weighed by its amplitude) of
# the unmodified default pair at 100 / 250 / 400 N·m against the FE clamped 8 m_n below
# the root; ``gear_twin.core.slice_calibration.calibrate``). Before any calibration they
# were h_f 2.0, λ/h 1.0, κ 0, beam factor 1; the first fit (log residual, clamp 4 m_n)
# gave 1.4, 0.79, 0.26, 0.62.
#: h_f used for a solid blank (bore 0); the fit ends on the lower edge of Sainsot's range
SOLID_BLANK_HF = 1.4
#: face-coupling length λ / whole depth of Eq. (4)
COUPLING_LENGTH_FACTOR = 0.84
#: κ of Eq. (5): foundation compliance shared by adjacent teeth (0 = uncoupled pairs)
RIM_COUPLING = 0.37
#: multiplier of the slice beam compliance (bending + shear + axial of Eq. 2)
BEAM_COMPLIANCE_FACTOR = 0.82

# ------------------------------------------------------------------ the GA (config + rig)
#: ``optimizer.population`` bounds (inclusive)
POPULATION_RANGE = (2, 100_000)
#: ``optimizer.generations`` bounds (inclusive)
GENERATIONS_RANGE = (1, 100_000)
#: objectives of the multi-objective search (``optimize --objectives``), in their order
#: (:data:`gear_twin.core.optimize.pareto.OBJECTIVES` maps each to its function)
OBJECTIVE_NAMES = ("rms", "pressure", "lte", "khb")

# ------------------------------------------------------------------------------ the rig
#: the rig's scenarios (``gear-twin rig --scenario``)
SCENARIOS = ("lte-experiment", "sweep", "optimize", "run-up")

# --------------------------------------------------------------------------- the run-up
#: default speed range (rpm) and number of speeds of a run-up
DEFAULT_SPEED_RANGE_RPM = (500.0, 16000.0)
DEFAULT_SPEED_COUNT = 300

# ------------------------------------------------------------------ the uncertainty study
#: parameters ``gear-twin uncertainty`` varies: name -> (label, group)
UNCERTAINTY_PARAMETERS: dict[str, tuple[str, str]] = {
    "solid_blank_hf": ("Sainsot foundation h_f", "compliance"),
    "coupling_length_factor": ("face coupling λ / whole depth", "compliance"),
    "rim_coupling": ("rim coupling κ", "compliance"),
    "beam_compliance_factor": ("beam compliance ×", "compliance"),
    "section": ("slice direction", "compliance"),
    "support_damping_ratio": ("support damping ζ", "dynamics"),
    "tilt_factor": ("tilt stiffness ×", "dynamics"),
    "mesh_damping_ratio": ("mesh damping ξ", "dynamics"),
    "torsion_projection": ("Eq. 13 torsion projection", "dynamics"),
    "bearing_stiffness_factor": ("bearing stiffness ×", "dynamics"),   # docs/system-model.md
    "shaft_stiffness_factor": ("shaft stiffness ×", "dynamics"),       # (shafts model only)
    "mass_factor": ("masses and inertias ×", "dynamics"),
}
#: the recommended design (the product's answer) among the uncertainty study's designs
RECOMMENDED_VARIANT = "ours_full"

# ----------------------------------------------------------------- measured data import
#: drive messages per second of an imported log (``import-csv --drive-rate``)
DEFAULT_DRIVE_RATE_HZ = 200.0
#: unit name -> SI factor of the measured-CSV columns
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
ANGLE_UNITS = {"rad": 1.0, "mrad": 1e-3, "urad": 1e-6, "µrad": 1e-6,
               "deg": DEG, "arcmin": ARCMIN, "arcsec": ARCSEC, "rev": REV}
TORQUE_UNITS = {"N*m": 1.0, "N.m": 1.0, "N·m": 1.0, "Nm": 1.0, "N m": 1.0,
                "kN*m": 1e3, "kNm": 1e3, "kN.m": 1e3}
SPEED_UNITS = {"rpm": RPM, "r/min": RPM, "rad/s": 1.0, "deg/s": DEG, "Hz": REV,
               "rev/s": REV}
