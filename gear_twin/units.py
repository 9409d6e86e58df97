"""Unit constants and conversions: the one place each is defined.

The code works in SI (m, rad, N, N·m, s, Pa) and converts only at its edges: config keys
carry their unit in the name (``_mm``, ``_deg``, ``_rpm``, ``_um``), user-facing numbers are
reported in µm, arcseconds and rpm. Every such conversion goes through this module, so a
factor is written once.

A multiplicative constant ``X`` turns a value *in X* into SI: ``5 * UM`` is 5 µm in metres,
``angle_rad / ARCSEC`` is the angle in arcseconds.

>>> round(1.0 / ARCSEC)                     # arcseconds in one radian
206265
>>> round(rpm_to_rad_s(3000.0), 6)          # 3000 rpm = 100 pi rad/s
314.159265
>>> rad_s_to_rpm(rpm_to_rad_s(1234.5))
1234.5
>>> round(to_um(2.5e-6), 12)              # 2.5e-6 / 1e-6 is 2.5000000000000004
2.5
"""
from __future__ import annotations

import math

#: one millimetre in metres
MM = 1e-3
#: one micrometre in metres
UM = 1e-6
#: one centimetre in metres (an axial length unit of the crown coefficient b)
CM = 1e-2
#: one megapascal in pascals (contact pressures are reported in MPa)
MPA = 1e6
#: one gigapascal in pascals (the config's Young's modulus is in GPa)
GPA = 1e9
#: one millisecond in seconds
MS = 1e-3
#: one degree in radians
DEG = math.pi / 180.0
#: one arcminute in radians
ARCMIN = DEG / 60.0
#: one arcsecond in radians
ARCSEC = DEG / 3600.0
#: arcseconds per radian (``angle_rad * ARCSEC_PER_RAD`` is the angle in ″)
ARCSEC_PER_RAD = 1.0 / ARCSEC
#: one revolution in radians
REV = 2.0 * math.pi
#: one revolution per minute in rad/s
RPM = 2.0 * math.pi / 60.0


def rpm_to_rad_s(rpm):
    """Angular speed: rev/min -> rad/s (ω = 2π·n/60; floats and numpy arrays)."""
    return rpm * RPM


def rad_s_to_rpm(omega):
    """Angular speed: rad/s -> rev/min (n = 60·ω/2π; floats and numpy arrays)."""
    return omega / RPM


def to_mm(length_m):
    """Length in metres -> mm (works on floats and numpy arrays)."""
    return length_m / MM


def to_um(length_m):
    """Length in metres -> µm (works on floats and numpy arrays)."""
    return length_m / UM


def from_um(length_um):
    """Length in µm -> metres (works on floats and numpy arrays)."""
    return length_um * UM


def to_deg(angle_rad):
    """Angle in radians -> degrees (works on floats and numpy arrays)."""
    return angle_rad / DEG


def to_arcsec(angle_rad):
    """Angle in radians -> arcseconds (works on floats and numpy arrays)."""
    return angle_rad * ARCSEC_PER_RAD

# --- working map (duty cycle) -------------------------------------------------------------
#: kilowatt in W
KW = 1e3
#: kilometre in m
KM = 1e3
#: km/h in m/s
KMH = 1e3 / 3600.0
#: kilowatt hour in J
KWH = 3.6e6

#: microsecond (s): benchmark figures per message
US = 1e-6
