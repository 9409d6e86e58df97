"""Order analysis of the LTE over the pinion angle: FFT order spectrum, least-squares
amplitudes of named orders, and the mesh-synchronous average.

Orders are cycles per revolution of the reference shaft (the pinion: the mesh order is
z1 = 22, the gear's once-per-revolution z1/z2 = 0.373).

* :func:`order_spectrum`: the single-sided amplitude spectrum of δ(θ) over the largest
  whole number of periods P, |X_k|·2/N, with δ resampled uniformly in θ (cubic spline)
  unless it already is; with P = 2π/z1 or 2π the mesh order and its harmonics fall on
  bins.
* :func:`order_amplitudes`: the least-squares fit δ ≈ c0 + c1 θ + Σ A_k cos(o_k θ − φ_k)
  on the original samples, exact for orders that do not fall on an FFT bin.
* :func:`synchronous_average`: the mean of δ over the complete mesh cycles at uniform
  phases, which keeps the mesh order and its harmonics (what an LTCA computes).

Example
-------
>>> import numpy as np
>>> theta = np.linspace(0, 4 * np.pi, 4001)            # two pinion revolutions
>>> x = 3.0 * np.cos(22 * theta) + 0.5 * np.cos(theta)   # arcsec
>>> amp = order_amplitudes(theta, x, [22, 1])[0]
>>> [round(float(a), 6) for a in amp]
[3.0, 0.5]
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from gear_twin.errors import DataError

#: relative tolerance of "equally spaced" and "a whole number of periods"
UNIFORM_REL_TOL = 1e-6


@dataclass(frozen=True)
class OrderSpectrum:
    """Single-sided amplitude spectrum over an angle: ``amplitude[i]`` of ``order[i]``
    (cycles per revolution of the shaft whose angle was given); amplitude 0 is the mean."""

    order: np.ndarray
    amplitude: np.ndarray
    periods: int          # whole periods analysed
    period: float         # rad

    def at(self, order: float) -> float:
        """Amplitude of the bin nearest to ``order`` (NaN when outside the spectrum)."""
        if not self.order.size:
            return math.nan
        i = int(round(order * self.periods * self.period / (2 * math.pi)))
        return float(self.amplitude[i]) if 0 <= i < self.amplitude.size else math.nan


def order_spectrum(angle: Any, signal: Any, *, period: float = 2 * math.pi,
                   points_per_period: int | None = None) -> OrderSpectrum:
    """Amplitude spectrum of ``signal`` sampled at the (monotonic) shaft ``angle`` (rad).

    The largest whole number of ``period`` s from ``angle[0]`` is resampled uniformly
    in angle (cubic spline; ``points_per_period`` default: the sample density rounded up
    to a power of two, at least 16) and Fourier transformed. Orders are per revolution
    (2π), so with ``period = 2π/z1`` the mesh order z1 and its harmonics fall on bins.
    An empty spectrum is returned when less than one period is covered.
    """
    a = np.asarray(angle, dtype=float)
    y = np.asarray(signal, dtype=float)
    empty = OrderSpectrum(np.zeros(0), np.zeros(0), 0, period)
    if a.size != y.size:
        return empty
    ok = np.isfinite(a) & np.isfinite(y)
    if not ok.all():
        a, y = a[ok], y[ok]
    if a.size < 4:
        return empty
    if a[-1] < a[0]:
        a = -a  # a shaft turning the negative way: use the magnitude of the angle
    step = np.diff(a)
    spacing = float(np.median(step))
    # the record stands for span + one spacing of angle (each sample its interval)
    span = a[-1] - a[0] + max(spacing, 0.0)
    n_periods = int(math.floor(span / period + UNIFORM_REL_TOL))
    if n_periods < 1 or spacing <= 0:
        return empty
    per = (n_periods * period) / spacing
    uniform = np.all(np.abs(step - spacing) <= UNIFORM_REL_TOL * spacing) and \
        abs(per - round(per)) < UNIFORM_REL_TOL and round(per) <= a.size
    if uniform:
        # equally spaced samples over whole periods: transform them as they are
        n = int(round(per))
        ys = y[:n]
    else:
        if points_per_period is None:
            density = a.size / (span / period)
            points_per_period = max(16, 1 << int(math.ceil(math.log2(max(density, 1.0)))))
        n = n_periods * int(points_per_period)
        grid = a[0] + np.arange(n) * (n_periods * period / n)
        keep = np.concatenate(([True], step > 0))   # a spline needs increasing angles
        try:
            ys = CubicSpline(a[keep], y[keep])(grid)
        except ValueError:      # too few distinct angles for a spline
            ys = np.interp(grid, a[keep], y[keep])
    spec = np.fft.rfft(ys) / n
    amp = np.abs(spec)
    amp[1:] *= 2.0
    if n % 2 == 0:
        amp[-1] /= 2.0
    order = np.arange(amp.size) * (2 * math.pi) / (n_periods * period)
    return OrderSpectrum(order, amp, n_periods, period)


def synchronous_average(theta: np.ndarray, x: np.ndarray, period: float,
                        points: int = 128) -> np.ndarray:
    """The mean of x over the complete periods of theta, on ``points`` uniform phases.

    x(theta) is interpolated by a cubic spline through the samples (linear if scipy is
    missing or theta is not increasing) at ``points`` phases of every complete period,
    and the periods are averaged — every period weighs the same at every phase, so
    content that is not periodic in ``period`` (once-per-revolution, noise) averages
    down alike everywhere. A spline through 40 samples per period of a smooth curve is
    exact to ~1e-6 relative, so the peak-to-peak of the average is not clipped the way
    a linear interpolation between samples would clip it (≈0.2 % at 48 samples).
    Empty array if no complete period.
    """
    n_full = int(math.floor(theta[-1] / period + 1e-9))
    if n_full < 1:
        return np.zeros(0)
    grid = (np.arange(n_full)[:, None] + np.arange(points)[None, :] / points) * period
    inc = np.concatenate(([True], np.diff(theta) > 0))
    try:
        y = CubicSpline(theta[inc], x[inc])(grid.ravel())
    except ValueError:          # too few distinct angles for a spline
        y = np.interp(grid.ravel(), theta[inc], x[inc])
    return y.reshape(n_full, points).mean(axis=0)


def order_amplitudes(theta: np.ndarray, x: np.ndarray, orders: Sequence[float],
                     trend: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares amplitudes and phases of ``x`` at the given ``orders``.

    Fits x ≈ c0 (+ c1 θ) + Σ A_k cos(o_k θ − φ_k) on the original (possibly
    non-uniform) samples; θ in rad of the reference shaft, orders per revolution of it.
    Returns (A, φ) with A in the unit of x and φ in rad. An order whose period is longer
    than the record gives NaN (it cannot be separated from the mean and the trend).
    """
    theta = np.asarray(theta, float)
    x = np.asarray(x, float)
    orders = [float(o) for o in orders]
    span = theta[-1] - theta[0]
    ok = [o > 0 and 2 * math.pi / o <= span * (1 + 1e-9) for o in orders]
    cols = [np.ones_like(theta)]
    if trend:
        cols.append((theta - theta.mean()) / max(span, 1e-30))
    used = [o for o, good in zip(orders, ok) if good]
    for o in used:
        cols += [np.cos(o * theta), np.sin(o * theta)]
    A = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    base = 2 if trend else 1
    amp = np.full(len(orders), np.nan)
    ph = np.full(len(orders), np.nan)
    j = 0
    for i, good in enumerate(ok):
        if good:
            c, s = coef[base + 2 * j], coef[base + 2 * j + 1]
            amp[i] = math.hypot(c, s)
            ph[i] = math.atan2(s, c)
            j += 1
    return amp, ph


def pinion_order_spectrum(theta: np.ndarray, x: np.ndarray,
                          teeth: Sequence[int]) -> OrderSpectrum:
    """FFT order spectrum of ``x(theta)`` over orders of the pinion rotation.

    :func:`order_spectrum` (cubic-spline resampling on a uniform angle grid, whole
    periods, no window) over whole pinion revolutions, or whole mesh cycles when the
    record is shorter than one revolution. Integer pinion orders (the mesh order z1 and
    its harmonics) fall on bins; for the gear's orders use :func:`order_amplitudes`.
    """

    z1 = int(teeth[0])
    span = float(theta[-1] - theta[0])
    period = 2 * math.pi if span >= 2 * math.pi * (1 - 1e-9) else 2 * math.pi / z1
    sp = order_spectrum(theta, x, period=period)
    if not sp.order.size:
        raise DataError("the record is shorter than one mesh cycle")
    return sp


def named_orders(teeth: Sequence[int], mesh_harmonics: int = 5) -> list[tuple[str, float]]:
    """The orders reported by name, in orders of the pinion rotation."""
    z1, z2 = int(teeth[0]), int(teeth[1])
    out = [(f"mesh x{k}", float(k * z1)) for k in range(1, mesh_harmonics + 1)]
    out += [("pinion 1/rev", 1.0), ("pinion 2/rev", 2.0),
            ("gear 1/rev", z1 / z2), ("gear 2/rev", 2 * z1 / z2)]
    return out
