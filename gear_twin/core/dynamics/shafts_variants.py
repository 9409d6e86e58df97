"""Configs with the system's stiffness or masses scaled: the variants of ``gear-twin
uncertainty`` for the shafts, the bearings and the masses.

``bearing_stiffness_factor`` × every bearing's radial / axial / tilt stiffness
(``dynamics.model: shafts``) or × the lumped supports' radial / axial / tilt stiffness;
``shaft_stiffness_factor`` × the Young's (and so the shear) modulus of every shaft segment
(shafts only: the lumped model has no shaft); ``mass_factor`` × the blanks' masses and
inertias and, with shafts, the shafts' density (the parts the model leaves out — hubs,
bearing rings, nuts — are what makes the masses uncertain).

>>> from gear_twin.config.loader import load_config
>>> cfg = load_config()
>>> scaled_config(cfg, (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), "bearing_stiffness_factor", 2.0).supports.radial == tuple(2 * k for k in cfg.supports.radial)
True
"""
from __future__ import annotations

from dataclasses import replace

from gear_twin.errors import GearTwinError

#: the variant parameters of this module and whether they need dynamics.model: shafts
SYSTEM_FACTORS = {"bearing_stiffness_factor": False, "shaft_stiffness_factor": True,
                  "mass_factor": False}


def applies(parameter: str, cfg) -> bool:
    """Whether ``parameter`` changes the model of ``cfg`` (shaft stiffness needs shafts)."""
    return not SYSTEM_FACTORS[parameter] or cfg.dynamics.model == "shafts"


def scaled_config(cfg, masses, polar, diametral, parameter: str, factor: float):
    """``cfg`` with ``parameter`` applied by ``factor``; ``masses``, ``polar``,
    ``diametral``: the model's resolved blank values (kg, kg m²) for ``mass_factor``."""
    f = float(factor)
    shafts = cfg.dynamics.model == "shafts"
    if parameter == "bearing_stiffness_factor":
        if not shafts:
            s = cfg.supports
            return replace(cfg, supports=replace(
                s, radial=_times(s.radial, f), axial=_times(s.axial, f),
                tilt=_times(s.tilt, f)))
        return _each_shaft(cfg, lambda sh: replace(sh, bearings=tuple(
            replace(b, radial=b.radial * f, axial=b.axial * f, tilt=b.tilt * f)
            for b in sh.bearings)))
    if parameter == "shaft_stiffness_factor":
        if not shafts:
            raise GearTwinError("shaft_stiffness_factor: needs dynamics.model = 'shafts'")
        return _each_shaft(cfg, lambda sh: replace(sh, segments=tuple(
            replace(s, youngs_modulus=s.youngs_modulus * f) for s in sh.segments)))
    if parameter == "mass_factor":
        dyn = replace(cfg.dynamics, mass=_times(masses, f), polar_inertia=_times(polar, f),
                      diametral_inertia=_times(diametral, f))
        out = replace(cfg, dynamics=dyn)
        if shafts:
            out = _each_shaft(out, lambda sh: replace(sh, segments=tuple(
                replace(s, density=s.density * f) for s in sh.segments)))
        return out
    raise GearTwinError(f"parameters = {parameter!r}: not a system factor")


def _times(values, f: float) -> tuple:
    return tuple(v * f for v in values)


def _each_shaft(cfg, change):
    sh = cfg.shafts
    return replace(cfg, shafts=replace(sh, pinion=change(sh.pinion), gear=change(sh.gear)))
