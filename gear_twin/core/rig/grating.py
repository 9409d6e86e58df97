"""Model of an incremental circular grating (angle encoder) such as the HEIDENHAIN RPN 886.

The paper's rig (Section 3.1, Fig. 10) measures the pinion and gear angles with two RPN 886
gratings: 90 000 lines, system accuracy ±1″. A reading is modelled as

    φ_measured = Q( φ_true + e_sys(φ_true) + n ),                       (1)

* ``Q`` — quantisation to the interpolation step: one signal period is 360°/lines
  (14.4″ for 90 000 lines), electronically interpolated ``interpolation`` times
  (4096: 0.00352″ per step); the reading is the nearest step.
* ``e_sys`` — the systematic error of the graduation and its mounting (eccentricity),
  periodic in the shaft angle: a sum of harmonics ``k`` in ``error_harmonics``
  (1 = once per revolution) with amplitudes ∝ 1/k and seeded random phases, scaled so
  that ``max |e_sys| = accuracy_arcsec`` over a revolution (the ±accuracy of the data sheet).
* ``n`` — white Gaussian position noise, ``noise_arcsec`` (1 σ), from a seeded generator.

Each part can be switched off (:meth:`GratingSpec.ideal`, or the ``systematic``,
``noise``, ``quantise`` flags). The noise is drawn sequentially, so a stream measured in
chunks equals the same stream measured at once; two gratings of one rig get independent
errors through their ``stream`` number (0 pinion, 1 gear).

Angles are in rad, unwrapped and accumulating (a reading of 4π is two revolutions).

Example
-------
>>> g = CircularGrating(GratingSpec(noise=False, systematic=False))
>>> round(g.spec.resolution_arcsec, 5)
0.00352
>>> bool(abs(g.measure([1.0])[0] - 1.0) <= g.spec.resolution / 2)
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gear_twin.errors import ConfigError
from gear_twin.units import ARCSEC



@dataclass(frozen=True)
class GratingSpec:
    """Parameters of one circular grating (defaults: HEIDENHAIN RPN 886 as in the paper)."""

    lines: int = 90_000               # graduation lines per revolution
    interpolation: int = 4096         # interpolation steps per signal period
    accuracy_arcsec: float = 1.0      # ± system accuracy (peak of the systematic error)
    error_harmonics: tuple[int, ...] = (1, 2, 3)   # orders per revolution of e_sys
    noise_arcsec: float = 0.05        # 1-sigma position noise
    seed: int = 886
    systematic: bool = True           # add the systematic error
    noise: bool = True                # add the noise
    quantise: bool = True             # round to the interpolation step

    def __post_init__(self) -> None:
        if isinstance(self.lines, bool) or int(self.lines) != self.lines or self.lines < 1:
            raise ConfigError('must be an integer >= 1', key='grating.lines', value=self.lines)
        if isinstance(self.interpolation, bool) or int(self.interpolation) != \
                self.interpolation or self.interpolation < 1:
            raise ConfigError('must be an integer >= 1', key='grating.interpolation',
                              value=self.interpolation)
        for name in ('accuracy_arcsec', 'noise_arcsec'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError('must be a finite number >= 0', key=f'grating.{name}', value=v)
        if any(isinstance(k, bool) or int(k) != k or k < 1 for k in self.error_harmonics):
            raise ConfigError(f'grating.error_harmonics = {list(self.error_harmonics)!r}: '
                              f'orders must be integers >= 1')
        object.__setattr__(self, 'error_harmonics', tuple(int(k) for k in
                                                          self.error_harmonics))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, cfg: Any, **changes: Any) -> GratingSpec:
        """The spec of ``cfg.grating`` (a :class:`gear_twin.config.loader.Config`), with changes."""
        g = cfg.grating
        spec = cls(lines=g.lines, interpolation=g.interpolation,
                   accuracy_arcsec=g.accuracy_arcsec,
                   error_harmonics=tuple(g.error_harmonics),
                   noise_arcsec=g.noise_arcsec, seed=g.seed)
        return replace(spec, **changes) if changes else spec

    def ideal(self) -> GratingSpec:
        """The same grating without systematic error and noise (quantisation kept)."""
        return replace(self, systematic=False, noise=False)

    # ------------------------------------------------------------------ derived
    @property
    def signal_period(self) -> float:
        """Angle of one grating period 2π/lines (rad)."""
        return 2.0 * math.pi / self.lines

    @property
    def resolution(self) -> float:
        """Measuring step: signal period / interpolation (rad)."""
        return self.signal_period / self.interpolation

    @property
    def resolution_arcsec(self) -> float:
        return self.resolution / ARCSEC

    @property
    def error_bound(self) -> float:
        """Largest possible |measured − true| (rad) apart from the noise: accuracy (if the
        systematic error is on) + half a quantisation step (if quantising)."""
        acc = self.accuracy_arcsec * ARCSEC if self.systematic else 0.0
        return acc + (0.5 * self.resolution if self.quantise else 0.0)


class CircularGrating:
    """One grating on one shaft: :meth:`measure` turns true angles into readings.

    Parameters
    ----------
    spec : the grating parameters.
    stream : independent error realisation for a second grating of the same seed
        (0: pinion, 1: gear).
    """

    def __init__(self, spec: GratingSpec | None = None, *, stream: int = 0) -> None:
        self.spec = spec or GratingSpec()
        self.stream = int(stream)
        orders = np.asarray(self.spec.error_harmonics, dtype=float)
        rng = np.random.default_rng([self.spec.seed, self.stream, 0])
        self._orders = orders
        self._phases = rng.uniform(0.0, 2.0 * math.pi, orders.size)
        weights = 1.0 / orders if orders.size else orders
        if orders.size:
            grid = np.linspace(0.0, 2.0 * math.pi, 1 << 16, endpoint=False)
            peak = float(np.max(np.abs(self._series(grid, weights))))
            scale = self.spec.accuracy_arcsec * ARCSEC / peak if peak > 0 else 0.0
        else:
            scale = 0.0
        self._amplitudes = weights * scale
        self.reset()

    def _series(self, theta: np.ndarray, amplitudes: np.ndarray) -> np.ndarray:
        out = np.zeros_like(theta, dtype=float)
        for k, a, p in zip(self._orders, amplitudes, self._phases):
            out += a * np.sin(k * theta + p)
        return out

    @property
    def amplitudes(self) -> np.ndarray:
        """Amplitudes (rad) of the systematic-error harmonics, in ``error_harmonics`` order."""
        return self._amplitudes.copy()

    @property
    def phases(self) -> np.ndarray:
        return self._phases.copy()

    def reset(self) -> None:
        """Restart the noise sequence (the same seed gives the same readings again)."""
        self._noise_rng = np.random.default_rng([self.spec.seed, self.stream, 1])
        self.count = 0

    def systematic_error(self, theta: Any) -> np.ndarray:
        """e_sys(θ) in rad at the true angles ``theta`` (rad); zeros if switched off."""
        th = np.asarray(theta, dtype=float)
        if not self.spec.systematic or not self._orders.size:
            return np.zeros_like(th)
        return self._series(th, self._amplitudes)

    def measure(self, theta: Any) -> np.ndarray:
        """Readings (rad) for the true angles ``theta`` (rad, array or scalar), Eq. (1)."""
        th = np.atleast_1d(np.asarray(theta, dtype=float))
        out = th + self.systematic_error(th) if self.spec.systematic else th.copy()
        if self.spec.noise and self.spec.noise_arcsec > 0:
            out += self._noise_rng.standard_normal(th.shape) * \
                (self.spec.noise_arcsec * ARCSEC)
        if self.spec.quantise:
            step = self.spec.resolution
            out = np.floor(out / step + 0.5) * step
        self.count += th.size
        return out


class GratingPair:
    """The rig's two gratings: pinion (stream 0) and gear (stream 1)."""

    def __init__(self, spec: GratingSpec | None = None) -> None:
        self.spec = spec or GratingSpec()
        self.pinion = CircularGrating(self.spec, stream=0)
        self.gear = CircularGrating(self.spec, stream=1)

    def measure(self, pinion: Any, gear: Any) -> tuple[np.ndarray, np.ndarray]:
        """Readings (rad) of both gratings for the true angles (rad)."""
        return self.pinion.measure(pinion), self.gear.measure(gear)

    def reset(self) -> None:
        self.pinion.reset()
        self.gear.reset()

    def lte_error_bound(self, gear_ratio: float) -> float:
        """Worst-case peak-to-peak error (rad of the gear) the two gratings add to the
        Eq. 36 LTE δ = Δφ2 − Δφ1/i12, without the noise: 2 (e_gear + e_pinion / i12)."""
        return 2.0 * self.spec.error_bound * (1.0 + 1.0 / gear_ratio)
