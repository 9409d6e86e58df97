"""Loaded transmission error from the two grating angles (paper Eq. 36): the one place the
equation is written.

    δ = Δφ2 − Δφ2' = Δφ2 − Δφ1 / i12                                    (Eq. 36)

Δφ1, Δφ2 are the pinion and gear rotations since a reference sample, i12 = z2 / z1. δ is an
angle of the gear (rad); under load the gear lags, so δ is negative. :func:`lte_from_angles`
is the bare equation (scalars or arrays: the streaming estimator calls it per sample);
:func:`lte_from_gratings` is the equation applied to a logged record, with the sign and
plausibility checks a measured log needs.

>>> round(lte_from_angles(1.0, 22 / 59 - 2e-6, 59 / 22, (0.0, 0.0)) / 2e-6, 9)
-1.0
"""
from __future__ import annotations

import math
from typing import Any
from collections.abc import Sequence

import numpy as np

from gear_twin.errors import DataError

#: largest relative deviation of the measured gear/pinion rotation ratio from z1/z2
RATIO_TOL = 0.02


def lte_from_angles(phi1: Any, phi2: Any, gear_ratio: float,
                    reference: tuple[float, float] | None = None) -> Any:
    """δ = (φ2 − φ2₀) − (φ1 − φ1₀) / i12 (rad of the gear), Eq. 36.

    ``phi1``, ``phi2``: pinion and gear angles (rad; floats or arrays — a float pair gives
    a float), ``gear_ratio`` i12 = z2 / z1, ``reference`` = (φ1₀, φ2₀); default: the
    first sample.
    """
    if isinstance(phi1, float) and isinstance(phi2, float):
        ref = reference if reference is not None else (phi1, phi2)
        return (phi2 - ref[1]) - (phi1 - ref[0]) / gear_ratio
    p1 = np.asarray(phi1, dtype=float)
    p2 = np.asarray(phi2, dtype=float)
    if reference is None:
        reference = (float(p1.flat[0]), float(p2.flat[0])) if p1.size else (0.0, 0.0)
    return (p2 - reference[1]) - (p1 - reference[0]) / gear_ratio


def lte_from_gratings(pinion: np.ndarray, gear: np.ndarray,
                      teeth: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 36 on a grating record: δ = Δφ2 − Δφ1 / i12 with i12 = z2 / z1.

    Returns ``(theta, delta)``: the pinion rotation since the first sample (rad, ≥ 0 in
    its direction of rotation) and δ (rad of the gear). Each angle is taken positive in
    its own direction of rotation, so the logger's sign convention does not matter.

    Raises
    ------
    DataError : the pinion did not turn, or the measured rotation ratio contradicts
        z1/z2 by more than 2 % (wrong teeth, or the angles in the wrong unit).
    """
    z1, z2 = int(teeth[0]), int(teeth[1])
    d1 = pinion - pinion[0]
    d2 = gear - gear[0]
    s1 = 1.0 if d1[-1] >= 0 else -1.0
    s2 = 1.0 if d2[-1] >= 0 else -1.0
    theta = s1 * d1
    if theta[-1] < 2 * math.pi / z1:
        raise DataError(f"the pinion turned only {math.degrees(theta[-1]):.4g} deg; the "
                        f"LTE needs at least one mesh cycle ({360 / z1:.4g} deg)")
    ratio = s2 * d2[-1] / theta[-1]
    if abs(ratio * z2 / z1 - 1.0) > RATIO_TOL:
        raise DataError(f"gear/pinion rotation ratio {ratio:.5g} from the gratings "
                        f"contradicts z1/z2 = {z1}/{z2} = {z1 / z2:.5g} (wrong teeth, or "
                        f"an angle column in the wrong unit?)")
    return theta, lte_from_angles(theta, s2 * d2, z2 / z1, reference=(0.0, 0.0))
