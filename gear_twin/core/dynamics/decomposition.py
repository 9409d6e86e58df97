"""Harmonic decomposition of the RMS acceleration X (Eq. 35) per mesh harmonic.

The harmonic balance (:mod:`.harmonic_balance`) gives the one-sided harmonics Y_n of the
approach y along the line of action at n ω_m (n = 0..N). Its acceleration harmonics are
A_n = −(nω_m)² Y_n and, by Parseval,

    X² = Σ_{n=1}^{N} X_n²,   X_n² = 2 |A_n|²,   share_n = X_n² / X²  (Σ share_n = 1)

so each mesh harmonic's part of X² is exact (no windowing). The **amplification** of
harmonic n compares the dynamic response with the quasi-static transmission error of the
same harmonic: with e(θ) = F̄ / k_m(θ) the static approach (m) and e_n its harmonics
(FFT of the M curve samples of :class:`~.harmonic_balance.SteadyState`, M > 2N),

    amplification_n = |Y_n| / |e_n|

which tends to 1 for every harmonic as the speed goes to 0 (the mesh force is then the
constant F̄: the free rotation carries no mean force and inertia vanishes) and peaks where
n f_m meets a natural frequency of the mesh-coupled structure. ``band_share(N_b)`` is the
share of X² in the harmonics 1..N_b (the band-limited objective, ``objective.mesh_harmonics``).

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.dynamics.model import DynamicModel
>>> from gear_twin.core.dynamics.stiffness import synthetic_stiffness
>>> model = DynamicModel.from_config(load_config())
>>> ss = model.steady_state(synthetic_stiffness(48, 4.5e8, 0.08), 250.0, 5000.0)
>>> d = decompose(ss)
>>> bool(abs(d.share.sum() - 1) < 1e-12)
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_twin.core.dynamics.harmonic_balance import SteadyState
from gear_twin.errors import GearTwinError

#: a static harmonic below this fraction of the mean static approach has no amplification
STATIC_FLOOR_REL = 1e-12


@dataclass(frozen=True)
class HarmonicDecomposition:
    """Per mesh harmonic n = 1..N (SI): frequency (Hz), X_n (m/s², the RMS of harmonic n),
    share of X², the dynamic amplitude 2|Y_n| and static amplitude 2|e_n| of the approach
    (m) and their ratio (NaN where e_n vanishes)."""

    torque_Nm: float
    speed_rpm: float
    mesh_frequency_Hz: float
    rms_accel_m_s2: float          # X over all N harmonics
    order: np.ndarray              # n = 1..N
    frequency_Hz: np.ndarray
    rms_part_m_s2: np.ndarray      # X_n, X² = Σ X_n²
    share: np.ndarray              # X_n² / X²
    dynamic_amplitude_m: np.ndarray
    static_amplitude_m: np.ndarray
    amplification: np.ndarray

    def band_share(self, band: int) -> float:
        """Share of X² in the mesh harmonics 1..``band``."""
        if band < 1:
            raise GearTwinError(f"mesh_harmonics = {band}: must be >= 1")
        return float(self.share[:band].sum())

    def dominant(self, count: int = 3) -> list[int]:
        """The ``count`` harmonics with the largest share of X², largest first."""
        return [int(self.order[i]) for i in np.argsort(-self.share)[:count]]

    def to_dict(self) -> dict:
        """The JSON form (``decomposition`` of ``gear-twin dynamics --json``)."""
        amp = [None if not math.isfinite(v) else float(v) for v in self.amplification]
        return {"torque_Nm": self.torque_Nm, "speed_rpm": self.speed_rpm,
                "mesh_frequency_Hz": self.mesh_frequency_Hz,
                "rms_accel_m_s2": self.rms_accel_m_s2,
                "dominant_harmonics": self.dominant(),
                "harmonics": [{"n": int(n), "frequency_Hz": float(f), "rms_m_s2": float(x),
                               "share": float(s), "dynamic_amplitude_m": float(yd),
                               "static_amplitude_m": float(ys), "amplification": a}
                              for n, f, x, s, yd, ys, a in zip(
                                  self.order, self.frequency_Hz, self.rms_part_m_s2,
                                  self.share, self.dynamic_amplitude_m,
                                  self.static_amplitude_m, amp)]}


def static_harmonics(ss: SteadyState, count: int) -> np.ndarray:
    """One-sided harmonics e_n, n = 0..count, of the static approach F̄/k_m(θ) (m) from
    the M curve samples (needs M > 2·count: no aliasing of the kept harmonics' indices)."""
    e = np.asarray(ss.static_deflection_m, float)
    M = e.size
    if 2 * count >= M:
        raise GearTwinError(f"points = {M}: the decomposition needs more than "
                            f"2 x {count} samples per mesh period")
    return np.fft.rfft(e)[:count + 1] / M


def decompose(ss: SteadyState) -> HarmonicDecomposition:
    """The :class:`HarmonicDecomposition` of a steady state (all its N harmonics)."""
    Y = np.asarray(ss.harmonics_Y)
    N = Y.size - 1
    wm = 2 * math.pi * ss.mesh_frequency_Hz
    n = np.arange(1, N + 1)
    A = (n * wm) ** 2 * np.abs(Y[1:])
    parts2 = 2.0 * A ** 2
    total2 = float(parts2.sum())
    share = parts2 / total2 if total2 > 0 else np.zeros_like(parts2)
    e = static_harmonics(ss, N)
    es = np.abs(e[1:])
    floor = STATIC_FLOOR_REL * abs(float(e[0].real))
    with np.errstate(divide="ignore", invalid="ignore"):
        amp = np.where(es > floor, np.abs(Y[1:]) / np.where(es > floor, es, 1.0), np.nan)
    return HarmonicDecomposition(
        torque_Nm=ss.torque_Nm, speed_rpm=ss.speed_rpm,
        mesh_frequency_Hz=ss.mesh_frequency_Hz, rms_accel_m_s2=math.sqrt(total2),
        order=n, frequency_Hz=n * ss.mesh_frequency_Hz, rms_part_m_s2=np.sqrt(parts2),
        share=share, dynamic_amplitude_m=2.0 * np.abs(Y[1:]), static_amplitude_m=2.0 * es,
        amplification=amp)
