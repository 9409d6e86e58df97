"""gear_twin.units: the unit constants against independent definitions, the conversions,
and the module's doctests.

The independent definitions are written differently from units.py (1″ = π/648000 rad
rather than (π/180)/3600, 1 rpm = π/30 rad/s rather than 2π/60, 1 µm = 1e-3 mm ...), so a
wrong factor there (a 60 for a 3600, a 1e-3 for a 1e-6) fails here. Tolerance: 1e-15
relative — the two ways of writing a constant differ by at most an ulp or two (2.2e-16
each), any real error is many orders larger.
"""
import doctest
import math

import numpy as np
import pytest

from gear_twin import units

REL = 1e-15


@pytest.mark.parametrize("name,expected", [
    ("MM", 1.0 / 1000.0),
    ("CM", 10.0 / 1000.0),
    ("UM", 1.0 / 1000.0 / 1000.0),
    ("DEG", math.tau / 360.0),
    ("ARCMIN", math.pi / 10800.0),
    ("ARCSEC", math.pi / 648000.0),
    ("ARCSEC_PER_RAD", 648000.0 / math.pi),
    ("REV", math.tau),
    ("RPM", math.pi / 30.0),
    ("MPA", 1000.0 * 1000.0),
    ("GPA", 1000.0 * 1000.0 * 1000.0),
])
def test_constant_against_an_independent_definition(name, expected):
    assert getattr(units, name) == pytest.approx(expected, rel=REL)


def test_constants_relate_to_each_other():
    """60″ = 1′, 60′ = 1°, 360° = 1 rev; 1000 µm = 1 mm, 10 mm = 1 cm; 1000 MPa = 1 GPa;
    1 rpm = 1 rev per 60 s; ARCSEC_PER_RAD is 1/ARCSEC; 1 rad is 206264.806…″."""
    assert pytest.approx(units.ARCMIN, rel=REL) == 60 * units.ARCSEC
    assert pytest.approx(units.DEG, rel=REL) == 60 * units.ARCMIN
    assert pytest.approx(units.REV, rel=REL) == 360 * units.DEG
    assert pytest.approx(units.MM, rel=REL) == 1000 * units.UM
    assert pytest.approx(units.CM, rel=REL) == 10 * units.MM
    assert pytest.approx(units.GPA, rel=REL) == 1000 * units.MPA
    assert pytest.approx(units.RPM, rel=REL) == units.REV / 60.0
    assert pytest.approx(1.0, rel=REL) == units.ARCSEC_PER_RAD * units.ARCSEC
    assert pytest.approx(206264.80624709636, rel=REL) == units.ARCSEC_PER_RAD


def test_conversions():
    """rpm <-> rad/s (1 rpm = π/30 rad/s, 60 rpm = 2π rad/s), m <-> µm / mm, rad -> ″;
    the µm and arcsecond conversions work elementwise on arrays and invert each other."""
    assert units.rpm_to_rad_s(60.0) == pytest.approx(2 * math.pi, rel=REL)
    assert units.rpm_to_rad_s(1.0) == pytest.approx(math.pi / 30, rel=REL)
    assert units.rad_s_to_rpm(math.pi) == pytest.approx(30.0, rel=REL)
    assert isinstance(units.rpm_to_rad_s(3000), float)
    assert units.to_mm(0.0315) == pytest.approx(31.5, rel=REL)
    assert units.to_um(2.5e-6) == pytest.approx(2.5, rel=REL)
    assert units.from_um(2.5) == pytest.approx(2.5e-6, rel=REL)
    assert units.to_arcsec(math.pi / 648000.0) == pytest.approx(1.0, rel=REL)
    x = np.array([0.0, 1e-6, -3.25e-5])
    np.testing.assert_allclose(units.to_um(x), [0.0, 1.0, -32.5], rtol=REL)
    np.testing.assert_allclose(units.from_um(units.to_um(x)), x, rtol=REL)
    np.testing.assert_allclose(units.to_arcsec(x) * (math.pi / 648000.0), x, rtol=REL)


def test_doctests_of_the_units_module():
    """The examples in the module docstring run (and so stay true)."""
    result = doctest.testmod(units, verbose=False)
    assert result.attempted >= 4
    assert result.failed == 0
