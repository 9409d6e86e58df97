"""Mesh stiffness curves over one mesh cycle and their trigonometric interpolant.

A TVMS curve is given as samples k(θ_j) (N/m) at the mesh phases θ_j = 2π j/n,
j = 0..n−1 (the TVMS model's positions). It is interpreted everywhere — harmonic balance
(:mod:`.harmonic_balance`), transient reference (:mod:`.transient`), time stepper
(:mod:`.stepper`) — as its trigonometric interpolant

    k(θ) = Σ_{|j|≤n/2} k_j e^{ijθ},      k_j = (1/n) Σ_l k(θ_l) e^{−ijθ_l}

(DFT coefficients; for even n the Nyquist cosine is split half to ±n/2), so k
interpolates the samples, is band-limited to the harmonic n/2, and all three solvers
integrate the same ODE. :func:`synthetic_stiffness` makes test and benchmark curves.

>>> ms = as_stiffness(synthetic_stiffness(48, mean=4.5e8, ripple=0.08))
>>> round(ms.mean / 4.5e8, 12), ms.max_harmonic
(1.0, 24)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gear_twin.errors import GearTwinError


@dataclass(frozen=True)
class MeshStiffness:
    """A mesh stiffness curve over one mesh cycle and its trigonometric interpolant.

    ``samples`` k(θ_j) (N/m) at the mesh phases θ_j = 2π j/n, j = 0..n−1 (the TVMS
    model's positions). ``k(θ) = Σ_{|j|≤n/2} k_j e^{ijθ}`` with k_j the DFT coefficients
    (for even n the Nyquist cosine is split half to ±n/2), so k interpolates the samples
    and has no harmonic above n/2.

    >>> ms = MeshStiffness.from_samples([4e8, 5e8, 4e8, 3e8])
    >>> float(ms.mean), float(ms.at_phase(np.array([0.25]))[0])
    (400000000.0, 500000000.0)
    """

    samples: np.ndarray
    coeffs: np.ndarray = field(repr=False)  # two-sided k_j, j = -J..J, length 2J+1
    #: two-sided coefficients e_j (m) of the transmission-error excitation of the
    #: consistent tangent form F = k (y − e) (None: the secant form F = k y)
    excitation: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_samples(cls, samples, excitation=None) -> MeshStiffness:
        """From samples k(θ_j) (N/m) and, for the tangent form, e(θ_j) (m)."""
        k = np.asarray(samples, dtype=float).ravel()
        if k.size < 2:
            raise GearTwinError(f"tvms curve has {k.size} samples: needs at least 2")
        if not np.all(np.isfinite(k)) or np.any(k <= 0):
            bad = k[~(np.isfinite(k) & (k > 0))][0]
            raise GearTwinError(f"tvms curve value {float(bad):.6g} N/m: mesh stiffness must be "
                                f"positive and finite")
        two = trig_coefficients(k)
        k.setflags(write=False)
        two.setflags(write=False)
        ex = None
        if excitation is not None:
            e = np.asarray(excitation, dtype=float).ravel()
            if e.shape != k.shape or not np.all(np.isfinite(e)):
                raise GearTwinError(f"excitation: {e.size} values, needs {k.size} finite "
                                    f"ones (m, the stiffness's phases)")
            ex = trig_coefficients(e)
            ex.setflags(write=False)
        return cls(k, two, ex)

    @property
    def n(self) -> int:
        return int(self.samples.size)

    @property
    def max_harmonic(self) -> int:
        return (self.coeffs.size - 1) // 2

    @property
    def mean(self) -> float:
        """k̄_m (N/m), the mean over the cycle."""
        return float(self.coeffs[self.max_harmonic].real)

    def two_sided(self, J: int) -> np.ndarray:
        """Coefficients k_j for j = −J..J (zero beyond the curve's own harmonics)."""
        return _pad(self.coeffs, J)

    def excitation_two_sided(self, J: int) -> np.ndarray | None:
        """Coefficients e_j (m) for j = −J..J of the excitation (None: secant form)."""
        return None if self.excitation is None else _pad(self.excitation, J)

    def at_phase(self, frac) -> np.ndarray:
        """k at mesh phase fractions ``frac`` (θ = 2π frac; 1 = one mesh cycle), N/m."""
        f = np.asarray(frac, dtype=float)
        J = self.max_harmonic
        j = np.arange(1, J + 1)
        e = np.exp(2j * np.pi * np.multiply.outer(f, j))
        return self.coeffs[J].real + 2.0 * np.real(e @ self.coeffs[J + 1:])

    def derivative_at_phase(self, frac) -> np.ndarray:
        """dk/dθ at mesh phase fractions (N/m per rad of mesh phase)."""
        f = np.asarray(frac, dtype=float)
        J = self.max_harmonic
        j = np.arange(1, J + 1)
        e = np.exp(2j * np.pi * np.multiply.outer(f, j))
        return 2.0 * np.real(e @ (1j * j * self.coeffs[J + 1:]))


def trig_coefficients(x: np.ndarray) -> np.ndarray:
    """Two-sided coefficients c_j, j = −n/2..n/2, of the trigonometric interpolant of the
    samples x(θ_l), θ_l = 2π l/n (the Nyquist cosine split half to ±n/2 for even n)."""
    n = x.size
    c = np.fft.fft(x) / n
    J = n // 2
    two = np.zeros(2 * J + 1, dtype=complex)
    two[J:] = c[:J + 1]                       # j = 0..J
    two[:J] = c[n - J:]                       # j = -J..-1
    if n % 2 == 0:                            # Nyquist: split the real cosine
        two[0] = two[-1] = 0.5 * c[J].real
    return two


def _pad(coeffs: np.ndarray, J: int) -> np.ndarray:
    own = (coeffs.size - 1) // 2
    out = np.zeros(2 * J + 1, dtype=complex)
    m = min(J, own)
    out[J - m:J + m + 1] = coeffs[own - m:own + m + 1]
    return out


class TangentCurve(np.ndarray):
    """Tangent stiffness samples K_t (N/m, an array) that carry the excitation samples
    ``excitation`` e (m) of the consistent form F = K_t (y − e): code that takes a curve as
    an array keeps working, :func:`as_stiffness` keeps the excitation."""

    def __new__(cls, k, e):
        obj = np.asarray(k, dtype=float).view(cls)
        obj.excitation = np.asarray(e, dtype=float)
        return obj

    def __array_finalize__(self, obj) -> None:
        self.excitation = getattr(obj, "excitation", None)


def as_stiffness(curve) -> MeshStiffness:
    """A :class:`MeshStiffness` from samples (N/m), a :class:`TangentCurve` (with its
    excitation) or a MeshStiffness."""
    if isinstance(curve, MeshStiffness):
        return curve
    if isinstance(curve, TangentCurve) and curve.excitation is not None \
            and curve.excitation.shape == curve.shape:
        return MeshStiffness.from_samples(np.asarray(curve), curve.excitation)
    return MeshStiffness.from_samples(curve)


def synthetic_stiffness(n: int = 48, mean: float = 4.5e8, ripple: float = 0.1,
                        kind: str = "sine", contact_ratio: float = 1.6,
                        phase: float = 0.0) -> np.ndarray:
    """Synthetic mesh stiffness curves for tests and benchmarks (N/m, n samples/cycle).

    ``kind``: ``'constant'`` (k = mean), ``'sine'`` (mean (1 + ripple cos(θ + phase)),
    ``'rectangular'`` (double contact during the fraction ``contact_ratio − 1`` of the
    cycle at mean (1 + ripple·…), single contact otherwise, scaled so that the mean is
    ``mean`` and the peak-to-peak is 2·ripple·mean — ISO-like spur-gear shape),
    ``'smooth'`` (a few decaying harmonics, helical-like).
    """
    th = 2 * np.pi * np.arange(n) / n + phase
    if kind == "constant":
        return np.full(n, float(mean))
    if kind == "sine":
        return mean * (1.0 + ripple * np.cos(th))
    if kind == "rectangular":
        frac = (np.arange(n) / n + phase / (2 * np.pi)) % 1.0
        d = contact_ratio - 1.0
        wave = np.where(frac < d, 1.0, -1.0)
        wave = wave - wave.mean()
        wave = wave / (0.5 * (wave.max() - wave.min()))
        return mean * (1.0 + ripple * wave)
    if kind == "smooth":
        w = (np.cos(th) + 0.35 * np.cos(2 * th + 0.7) + 0.12 * np.cos(3 * th + 1.9)
             + 0.04 * np.cos(5 * th + 0.3))
        return mean * (1.0 + ripple * w / np.abs(w).max())
    raise GearTwinError(f"kind = {kind!r}: must be one of constant, sine, rectangular, "
                        f"smooth")


def require_secant(cfg) -> None:
    """Refuse ``ltca.stiffness_definition: tangent`` for the time stepper (one line).

    The harmonic balance (optimizer, ``gear-twin dynamics``, report) takes the consistent
    tangent form F = K_tan (y − e(t)), e = Z − F/K_tan (:attr:`MeshStiffness.excitation`);
    the twin's time stepper has only F = K(t)·y, which with a tangent K would lose the
    modified pair's excitation (issue 12 item 7), so the plant refuses it.
    """
    d = cfg.ltca.stiffness_definition
    if d != "secant":
        raise GearTwinError(f"ltca.stiffness_definition = {d!r}: the twin's time stepper "
                            f"needs 'secant' (its F = K(t)·y has no excitation term "
                            f"e(t) for the tangent form F = K_tan (y - e(t)))")
