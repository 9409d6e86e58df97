"""Hertzian line contact (gear_twin.core.contact.hertz) against independent numerical solutions.

The closed forms are checked against numbers computed here by quadrature of the
elementary 2-D half-space solutions (Flamant line load), not against the same formulas.
"""
import math

import numpy as np
import pytest
from scipy import integrate

from gear_twin.core.contact import hertz
from gear_twin.config.loader import load_config
from gear_twin.core.geometry import GearGeometry

E, NU = 210e9, 0.3


@pytest.mark.parametrize("q", [2e4, 1e5, 4e5])
def test_half_width_and_pressure_satisfy_the_contact_condition(q):
    """a and p0 of Hertz for two cylinders: the pressure p0 sqrt(1 - x²/a²) must (i) carry
    the load q and (ii) produce, by the Flamant half-space solution, surface slopes that
    close the gap of the two parabolae exactly inside the contact:
    u1'(x) + u2'(x) = -x/R with u'(x) = -(2(1-ν²)/(πE)) PV∫ p(ξ)/(x - ξ) dξ.
    The principal value is integrated numerically (QUADPACK Cauchy weight), independent
    of the closed form. Tolerance 1e-7 relative: quadrature accuracy."""
    R1, R2 = 8e-3, 20e-3
    R = float(hertz.effective_radius(R1, R2))
    Es = hertz.contact_modulus(E, NU, E, NU)
    a = float(hertz.half_width(q, R, Es))
    p0 = float(hertz.max_pressure(q, R, Es))
    load, _ = integrate.quad(lambda x: p0 * math.sqrt(max(0.0, 1 - (x / a) ** 2)), -a, a)
    assert load == pytest.approx(q, rel=1e-7)
    for frac in (0.13, 0.5, 0.87):
        x = frac * a
        pv, _ = integrate.quad(lambda xi: p0 * math.sqrt(max(0.0, 1 - (xi / a) ** 2)),
                               -a, a, weight="cauchy", wvar=x, epsabs=0, epsrel=1e-11)
        # PV∫ p/(ξ - x) from quad; the Flamant slope uses ∫ p/(x - ξ) = -pv, two bodies
        slope = -2 * (1 - NU ** 2) / (math.pi * E) * (-pv) * 2
        assert slope == pytest.approx(-x / R, rel=1e-7)


@pytest.mark.parametrize("q,d", [(3e4, 1.2e-3), (1e5, 1.5e-3), (4e5, 0.8e-3)])
def test_approach_against_integrated_flamant_stresses(q, d):
    """Approach of the datum at depth d under the Hertz pressure: the plane-strain strain
    ε_z = [(1-ν²)σ_z − ν(1+ν)σ_x]/E on the load axis integrated from 0 to d, with σ_z, σ_x
    obtained by integrating the Flamant line-load solution (σ_z = −2p z³/(π r⁴),
    σ_x = −2p x² z/(π r⁴)) over the pressure numerically (nested quadrature).
    Tolerance 1e-6 relative: nested quadrature accuracy."""
    R = 6e-3
    Es = hertz.contact_modulus(E, NU, E, NU)
    a = float(hertz.half_width(q, R, Es))
    p0 = float(hertz.max_pressure(q, R, Es))

    def stresses(z):
        def sz(xi):
            r2 = xi * xi + z * z
            return -2 / math.pi * p0 * math.sqrt(1 - (xi / a) ** 2) * z ** 3 / r2 ** 2

        def sx(xi):
            r2 = xi * xi + z * z
            return -2 / math.pi * p0 * math.sqrt(1 - (xi / a) ** 2) * xi * xi * z / r2 ** 2
        o = dict(epsabs=0, epsrel=1e-11, limit=200)
        return integrate.quad(sz, -a, a, **o)[0], integrate.quad(sx, -a, a, **o)[0]

    def strain(z):
        if z == 0.0:
            return -(1 - NU ** 2) * p0 / E + NU * (1 + NU) * p0 / E
        s_z, s_x = stresses(z)
        return ((1 - NU ** 2) * s_z - NU * (1 + NU) * s_x) / E

    one_body, _ = integrate.quad(lambda z: -strain(z), 0.0, d, epsabs=0, epsrel=1e-9,
                                 limit=200, points=[a])
    closed = float(hertz.approach(q, R, E, NU, E, NU, d, d))
    assert closed == pytest.approx(2 * one_body, rel=1e-6)


def test_approach_tends_to_weber_formula_for_deep_datum():
    """For d >> a the exact axis approach tends to Weber's classical
    δ = 2q(1-ν²)/(πE) [ln(2d/a) − ν/(2(1−ν))] per body; at d/a = 200 the neglected terms
    are O((a/d)²): tolerance 1e-4 relative."""
    q, R = 1e5, 5e-3
    Es = hertz.contact_modulus(E, NU, E, NU)
    a = float(hertz.half_width(q, R, Es))
    d = 200 * a
    weber = 2 * (2 * q * (1 - NU ** 2) / (math.pi * E)) * (math.log(2 * d / a)
                                                           - NU / (2 * (1 - NU)))
    assert float(hertz.approach(q, R, E, NU, E, NU, d, d)) == pytest.approx(weber, rel=1e-4)


def test_approach_is_nonlinear_and_slope_is_its_derivative():
    """δ(q) is not proportional to q (secant compliance falls with load, log term), and
    the returned slope equals a central finite difference (rel. step 1e-5, tolerance 1e-7:
    truncation error ~1e-10)."""
    q = np.array([1e3, 1e4, 1e5, 5e5])
    R, d1, d2 = 4e-3, 1.1e-3, 1.6e-3
    delta, slope = hertz.approach_and_slope(q, R, E, NU, E, NU, d1, d2)
    secant = delta / q
    assert np.all(np.diff(secant) < 0)
    h = 1e-5 * q
    fd = (hertz.approach(q + h, R, E, NU, E, NU, d1, d2)
          - hertz.approach(q - h, R, E, NU, E, NU, d1, d2)) / (2 * h)
    np.testing.assert_allclose(slope, fd, rtol=1e-7)
    assert np.all(slope < secant)          # concave: tangent below secant
    assert float(hertz.approach(0.0, R, E, NU, E, NU, d1, d2)) == 0.0


def test_normal_radii_of_involute_flanks():
    """ρ_n = ρ_t / cos β_b with ρ_t1 = s, ρ_t2 = T1T2 − s: at the pitch point
    ρ_t1 = r_w1 sin α_wt and ρ_t1 + ρ_t2 = T1T2 (independent: from the working pitch
    radius of the geometry). Tolerance 1e-12 relative (round-off)."""
    geo = GearGeometry.from_config(load_config())
    s = geo.pitch_point_roll
    r1, r2 = hertz.normal_curvature_radii(geo, s)
    cb = math.cos(geo.base_helix_angle)
    rw1 = geo.working_pitch_diameter[0] / 2
    assert float(r1) * cb == pytest.approx(rw1 * math.sin(geo.working_pressure_angle),
                                           rel=1e-12)
    assert float(r1 + r2) * cb == pytest.approx(geo.line_of_action_length, rel=1e-12)
