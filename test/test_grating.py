"""The RPN 886 grating model (gear_twin.core.rig.grating): resolution, systematic error, noise,
seeding, switches. Core only (no rclpy)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_twin.config.loader import load_config
from gear_twin.errors import ConfigError
from gear_twin.core.rig.grating import CircularGrating, GratingPair, GratingSpec
from gear_twin.units import ARCSEC


def test_resolution_of_rpn886() -> None:
    """90 000 lines, 4096-fold interpolation: 14.4" per signal period, 0.003515625" per
    step (exact arithmetic; tolerance 1e-12 relative for float rounding)."""
    spec = GratingSpec()
    assert spec.signal_period / ARCSEC == pytest.approx(14.4, rel=1e-12)
    assert spec.resolution_arcsec == pytest.approx(14.4 / 4096, rel=1e-12)


def test_from_config_takes_the_config_values() -> None:
    cfg = load_config()
    spec = GratingSpec.from_config(cfg)
    g = cfg.grating
    assert (spec.lines, spec.interpolation, spec.accuracy_arcsec, spec.noise_arcsec,
            spec.seed) == (g.lines, g.interpolation, g.accuracy_arcsec, g.noise_arcsec, g.seed)
    assert spec.error_harmonics == tuple(g.error_harmonics)
    assert GratingSpec.from_config(cfg, noise=False).noise is False


def test_ideal_grating_only_quantises() -> None:
    """With error and noise off the reading is the true angle rounded to the step:
    |error| <= half a step, and every reading is an integer number of steps."""
    g = CircularGrating(GratingSpec().ideal())
    theta = np.linspace(0.0, 40 * math.pi, 200_001) + 0.123
    m = g.measure(theta)
    step = g.spec.resolution
    assert np.max(np.abs(m - theta)) <= 0.5 * step * (1 + 1e-9)
    k = m / step
    assert np.max(np.abs(k - np.round(k))) < 1e-6


def test_systematic_error_peaks_at_the_accuracy_and_has_only_its_orders() -> None:
    """max |e_sys| over a revolution = accuracy (to 1e-4 relative: the scale factor is
    found on a 65 536-point grid); the spectrum over one revolution holds only the
    orders 1, 2, 3 (others below 1e-12 of the peak); amplitudes fall as 1/k."""
    spec = GratingSpec(noise=False, quantise=False)
    g = CircularGrating(spec)
    th = np.linspace(0, 2 * math.pi, 1 << 14, endpoint=False)
    e = g.systematic_error(th)
    assert np.max(np.abs(e)) / ARCSEC == pytest.approx(1.0, rel=1e-4)
    amp = 2 * np.abs(np.fft.rfft(e)) / e.size
    assert np.all(amp[[1, 2, 3]] > 0.1 * ARCSEC)
    others = np.delete(amp, [1, 2, 3])
    assert np.max(others) < 1e-12 * np.max(amp)
    assert amp[1] / amp[2] == pytest.approx(2.0, rel=1e-9)
    assert amp[1] / amp[3] == pytest.approx(3.0, rel=1e-9)
    # periodic in the shaft angle: the same error one revolution later
    assert np.allclose(g.systematic_error(th + 2 * math.pi), e, atol=1e-15)


@pytest.mark.parametrize('accuracy', [0.5, 1.0, 3.0])
def test_error_bound_holds_for_every_reading(accuracy: float) -> None:
    """Without noise, |measured - true| <= accuracy + half a step (the data sheet's ±)."""
    spec = GratingSpec(accuracy_arcsec=accuracy, noise=False)
    g = CircularGrating(spec, stream=3)
    th = np.linspace(0, 6 * math.pi, 300_001)
    assert np.max(np.abs(g.measure(th) - th)) <= spec.error_bound * (1 + 1e-9)


def test_noise_has_the_configured_sigma_and_is_seeded() -> None:
    """Noise alone: sample std within 3 % of noise_arcsec (N = 40 000: the standard error
    of a std is 0.35 %); the same seed gives the same readings, another seed others."""
    spec = GratingSpec(systematic=False, quantise=False, noise_arcsec=0.2, seed=5)
    th = np.zeros(40_000)
    a = CircularGrating(spec).measure(th)
    assert np.std(a) / ARCSEC == pytest.approx(0.2, rel=0.03)
    assert np.array_equal(a, CircularGrating(spec).measure(th))
    other = CircularGrating(GratingSpec(systematic=False, quantise=False,
                                        noise_arcsec=0.2, seed=6)).measure(th)
    assert not np.array_equal(a, other)


def test_chunked_measurement_equals_one_call() -> None:
    """Streaming: measuring in chunks of any size gives exactly the same readings."""
    th = np.linspace(0, 10.0, 10_001)
    whole = CircularGrating(GratingSpec()).measure(th)
    g = CircularGrating(GratingSpec())
    parts = [g.measure(th[i:j]) for i, j in ((0, 1), (1, 777), (777, 5000), (5000, 10_001))]
    assert np.array_equal(np.concatenate(parts), whole)
    g.reset()
    assert np.array_equal(g.measure(th), whole)


def test_pair_has_independent_gratings() -> None:
    pair = GratingPair(GratingSpec(noise=False))
    th = np.linspace(0, 2 * math.pi, 1000)
    e1 = pair.pinion.systematic_error(th)
    e2 = pair.gear.systematic_error(th)
    assert not np.allclose(e1, e2)
    m1, m2 = pair.measure(th, th)
    assert np.allclose(m1 - th, e1, atol=pair.spec.resolution)
    assert np.allclose(m2 - th, e2, atol=pair.spec.resolution)
    assert pair.lte_error_bound(59 / 22) == pytest.approx(
        2 * pair.spec.error_bound * (1 + 22 / 59))


def test_switches_turn_parts_off() -> None:
    th = np.linspace(0, 1.0, 101)
    assert np.array_equal(CircularGrating(GratingSpec(systematic=False, noise=False,
                                                      quantise=False)).measure(th), th)
    g = CircularGrating(GratingSpec(systematic=True, noise=False, quantise=False))
    assert np.allclose(g.measure(th), th + g.systematic_error(th), atol=0)


@pytest.mark.parametrize('kw, word', [({'lines': 0}, 'lines'),
                                      ({'interpolation': 1.5}, 'interpolation'),
                                      ({'accuracy_arcsec': -1.0}, 'accuracy_arcsec'),
                                      ({'noise_arcsec': float('nan')}, 'noise_arcsec'),
                                      ({'error_harmonics': (0,)}, 'error_harmonics')])
def test_bad_spec_names_the_key(kw, word) -> None:
    with pytest.raises(ConfigError, match=word):
        GratingSpec(**kw)
