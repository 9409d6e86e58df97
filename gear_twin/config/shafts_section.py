"""The ``shafts:`` config section: shafts, bearings and couplings around the mesh.

Each of ``pinion`` and ``gear`` is one shaft along +z (the axial direction of the mesh
projection, Eq. 13), positions measured from its start:

- ``segments``: consecutive pieces (``length_mm``, ``outer_diameter_mm``,
  ``inner_diameter_mm``, optionally ``youngs_modulus_GPa`` / ``poisson_ratio`` /
  ``density_kg_m3``; default: the ``material`` section);
- ``gear_at_mm``: the axial position of the gear blank (mid-face) on the shaft;
- ``bearings``: ``at_mm``, ``radial_N_per_m``, ``axial_N_per_m``, ``tilt_Nm_per_rad``,
  ``radial_damping_Ns_per_m``, ``axial_damping_Ns_per_m``;
- ``coupling_at_mm``: where the drive line's coupling (``drive_line.input_coupling`` to the
  motor for the pinion, ``output_coupling`` to the brake for the gear) attaches; null: none.

Top-level keys: ``element_length_mm`` (longest Timoshenko element), ``retained_modes``
(fixed-interface modes kept per shaft in the Craig–Bampton reduction; null: chosen by the
convergence check), ``frequency_limit_Hz`` and ``convergence_tolerance`` of that check.

Bad input is one line naming the key: a zero-length segment, a bore not smaller than the
outer diameter, a gear or bearing off its shaft, a shaft that its bearings do not hold
(needs axial stiffness and either two radial bearings at different places or one with tilt
stiffness).

>>> from gear_twin.config.loader import load_config
>>> sh = load_config().shafts
>>> round(sh.pinion.length * 1e3, 1), len(sh.gear.bearings)
(200.0, 2)
"""
from __future__ import annotations

from dataclasses import dataclass

from gear_twin.config.checks import Checker
from gear_twin.units import GPA, MM

#: most segments / bearings per shaft (each becomes FE nodes)
MAX_PARTS = 50


@dataclass(frozen=True)
class ShaftSegment:
    """One piece of a shaft (SI): length, outer / inner diameter, E, ν, ρ."""

    length: float
    outer_diameter: float
    inner_diameter: float
    youngs_modulus: float
    poisson_ratio: float
    density: float


@dataclass(frozen=True)
class Bearing:
    """A bearing at ``at`` (m from the shaft start): stiffness N/m, N m/rad; damping N s/m."""

    at: float
    radial: float
    axial: float
    tilt: float
    radial_damping: float
    axial_damping: float


@dataclass(frozen=True)
class ShaftConfig:
    """One shaft: segments, gear position, bearings, coupling position (m or None)."""

    segments: tuple[ShaftSegment, ...]
    gear_at: float
    bearings: tuple[Bearing, ...]
    coupling_at: float | None

    @property
    def length(self) -> float:
        return sum(s.length for s in self.segments)


@dataclass(frozen=True)
class ShaftsConfig:
    """``shafts:``: the two shafts and the discretisation / reduction settings (SI)."""

    pinion: ShaftConfig
    gear: ShaftConfig
    element_length: float
    retained_modes: int | None
    frequency_limit_Hz: float
    convergence_tolerance: float


def parse_shafts(c: Checker, material) -> ShaftsConfig:
    """``shafts:`` → :class:`ShaftsConfig`; ``material`` (the material section) gives the
    segments' defaults."""
    c.no_unknown(("pinion", "gear", "element_length_mm", "retained_modes",
                  "frequency_limit_Hz", "convergence_tolerance"))
    pinion, gear = (_shaft(c.sub(name), material) for name in ("pinion", "gear"))
    rm = c.get("retained_modes")
    return ShaftsConfig(pinion, gear, c.number("element_length_mm", 1.0, 1000.0, "mm") * MM,
                        None if rm is None else c.integer("retained_modes", 0, 200),
                        c.number("frequency_limit_Hz", 10.0, 1e6, "Hz"),
                        c.number("convergence_tolerance", 1e-8, 0.1))


def _shaft(c: Checker, material) -> ShaftConfig:
    c.no_unknown(("segments", "gear_at_mm", "bearings", "coupling_at_mm"))
    segs = c.seq("segments")
    if len(segs) > MAX_PARTS:
        c.fail("segments", f"{len(segs)} segments", f"at most {MAX_PARTS}")
    segments = tuple(_segment(Checker(s, f"{c.key('segments')}[{i}]"), material)
                     for i, s in enumerate(segs))
    length = sum(s.length for s in segments)
    span = f"outside the shaft [0, {length / MM:g}] mm"

    def position(cc: Checker, name: str) -> float:
        v = cc.number(name, unit="mm")
        if not 0.0 <= v * MM <= length * (1 + 1e-12):
            cc.fail(name, v, span)
        return v * MM

    gear_at = position(c, "gear_at_mm")
    brg = c.seq("bearings", min_len=0)
    if len(brg) > MAX_PARTS:
        c.fail("bearings", f"{len(brg)} bearings", f"at most {MAX_PARTS}")
    bearings = []
    for i, b in enumerate(brg):
        bc = Checker(b, f"{c.key('bearings')}[{i}]")
        bc.no_unknown(("at_mm", "radial_N_per_m", "axial_N_per_m", "tilt_Nm_per_rad",
                       "radial_damping_Ns_per_m", "axial_damping_Ns_per_m"))
        bearings.append(Bearing(position(bc, "at_mm"),
                                bc.number("radial_N_per_m", 0.0, 1e13, "N/m"),
                                bc.number("axial_N_per_m", 0.0, 1e13, "N/m"),
                                bc.number("tilt_Nm_per_rad", 0.0, 1e12, "N m/rad"),
                                bc.number("radial_damping_Ns_per_m", 0.0, 1e9, "N s/m"),
                                bc.number("axial_damping_Ns_per_m", 0.0, 1e9, "N s/m")))
    why = unsupported(bearings)
    if why:
        c.fail("bearings", f"{len(bearings)} bearings", f"the shaft is not supported: {why}")
    coupling = None if c.get("coupling_at_mm") is None else position(c, "coupling_at_mm")
    return ShaftConfig(segments, gear_at, tuple(bearings), coupling)


def _segment(c: Checker, material) -> ShaftSegment:
    c.no_unknown(("length_mm", "outer_diameter_mm", "inner_diameter_mm",
                  "youngs_modulus_GPa", "poisson_ratio", "density_kg_m3"))
    length = c.number("length_mm", 0.0, 1e4, "mm", open_lo=True) * MM
    d_out = c.number("outer_diameter_mm", 0.0, 1e4, "mm", open_lo=True) * MM
    d_in = c.number("inner_diameter_mm", 0.0, 1e4, "mm") * MM
    if d_in >= d_out:
        c.fail("inner_diameter_mm", d_in / MM,
               f"must be smaller than outer_diameter_mm ({d_out / MM:g})")

    def mat(key: str, default: float, lo: float, hi: float, unit: str, scale=1.0) -> float:
        if c.data.get(key) is None:
            return default
        return c.number(key, lo, hi, unit, open_lo=True) * scale

    return ShaftSegment(length, d_out, d_in,
                        mat("youngs_modulus_GPa", material.youngs_modulus, 0.0, 1e7, "GPa",
                            GPA),
                        mat("poisson_ratio", material.poisson_ratio, 0.0, 0.5, ""),
                        mat("density_kg_m3", material.density, 0.0, 1e5, "kg/m^3"))


def unsupported(bearings) -> str | None:
    """Why the bearings leave a rigid-body motion other than the free rotation, or None."""
    if not any(b.axial > 0 for b in bearings):
        return "no bearing has axial stiffness"
    radial = {b.at for b in bearings if b.radial > 0}
    if len(radial) >= 2 or (radial and any(b.radial > 0 and b.tilt > 0 for b in bearings)):
        return None
    return "needs two radial bearings at different places or one with tilt stiffness"
