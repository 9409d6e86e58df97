"""Run-up of the 12-DOF model: X (Eq. 35) and the mesh-order amplitudes against speed.

For one modification and one pinion torque T the mesh stiffness k_m(θ) (TVMS, N/m) does
not depend on the speed, so it is computed ONCE (one three-load fit per modification, one
curve per load), and the structure receptance along g, ``H(nω_m) = Σ_i g_i² / (k_i −
(nω_m)² m_i + i nω_m c_i)`` (m/N), is computed per speed (vectorised over all speeds and
harmonics at once). Each speed is then one (2N+1) harmonic-balance solve
(:func:`~gear_twin.core.dynamics.harmonic_balance.solve_harmonics`, the same function as
``gear-twin dynamics``), giving the harmonics Y_n of the approach y = gᵀx and

    A_n = −(n ω_m)² Y_n                          (acceleration harmonics, m/s²)
    X   = sqrt(2 Σ_{n=1..N} |A_n|²)              (Eq. 35 by Parseval; over 1..N_b if the
                                                  model keeps a band N_b of harmonics)
    a_n = 2 |A_n|                                (peak amplitude of mesh order n, m/s²)

with ω_m = z1 Ω the mesh frequency (rad/s) at pinion speed Ω. Mesh order n is shaft order
n·z1 of the pinion; X² = Σ_n a_n² / 2 over all N orders (the orders 1..8 carry most of it).

The natural frequencies marked on the Campbell chart are those of the undamped reduced
model with the mean mesh stiffness of that load (:mod:`.modes`); a resonance of mesh order
n is at the speed where n f_mesh = f_r, i.e. ``Ω_rpm = 60 f_r / (n z1)``.

Example
-------
>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.dynamics.model import DynamicModel
>>> from gear_twin.core.dynamics.stiffness import synthetic_stiffness
>>> model = DynamicModel(load_config())
>>> k = synthetic_stiffness(48, mean=4.5e8, ripple=0.08)
>>> ru = run_up(model, None, 250.0, [1000.0, 5000.0], tvms=k)
>>> ru.order_amplitudes.shape, bool(ru.rms_accel[1] > 0)
((2, 8), True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Sequence

import numpy as np

from gear_twin.core.dynamics.harmonic_balance import solve_harmonics, tangent_excitation
from gear_twin.core.dynamics.model import DynamicModel, check_positive
from gear_twin.core.dynamics.stiffness import as_stiffness
from gear_twin.errors import GearTwinError
from gear_twin.limits import DEFAULT_SPEED_COUNT, DEFAULT_SPEED_RANGE_RPM
from gear_twin.units import RPM, rpm_to_rad_s

#: the mesh orders of the Campbell chart by default
DEFAULT_ORDERS = tuple(range(1, 9))
#: the default speed range of a run-up (pinion rpm) and the number of speeds
# DEFAULT_SPEED_RANGE_RPM, DEFAULT_SPEED_COUNT: defined in the leaf gear_twin.limits
#: at most this many speeds in one run-up
MAX_SPEEDS = 100_000


@dataclass(frozen=True)
class RunUp:
    """A run-up at one torque and modification (SI; speeds in rpm).

    ``rms_accel[s]`` is X (Eq. 35, m/s²) at ``speeds_rpm[s]``; ``order_amplitudes[s, j]``
    the peak amplitude 2|A_n| (m/s²) of the LOA acceleration at mesh order
    ``orders[j]`` (shaft order ``orders[j]·z1``); ``natural_frequencies_Hz`` those of the
    undamped reduced model with the mean mesh stiffness ``mean_stiffness_N_per_m``.
    """

    speeds_rpm: np.ndarray
    rms_accel: np.ndarray
    order_amplitudes: np.ndarray
    natural_frequencies_Hz: np.ndarray
    orders: tuple[int, ...]
    torque_Nm: float
    teeth_pinion: int
    mean_stiffness_N_per_m: float
    harmonics: int
    modification: dict = field(default_factory=dict)
    dynamic_factor: np.ndarray | None = field(default=None, repr=False)
    #: complex A_n (m/s²) of the reported orders: a(t) = Σ_n 2 Re(A_n e^{i n ω_m t}),
    #: mesh phase 0 = sample 0 of the TVMS curve
    order_harmonics: np.ndarray | None = field(default=None, repr=False)

    @property
    def mesh_frequency_Hz(self) -> np.ndarray:
        """f_mesh = z1 n / 60 (Hz) at each speed."""
        return self.speeds_rpm * RPM * self.teeth_pinion / (2 * math.pi)

    def resonance_speeds_rpm(self, order: int) -> np.ndarray:
        """Pinion speeds (rpm) where mesh order ``order`` meets each natural frequency."""
        return self.natural_frequencies_Hz * 2 * math.pi / (order * self.teeth_pinion * RPM)

    def peak(self) -> dict:
        """The largest X of the run-up, its speed, the mesh order with the largest
        amplitude there, that order's frequency and the natural frequency nearest it."""
        i = int(np.argmax(self.rms_accel))
        j = int(np.argmax(self.order_amplitudes[i]))
        f = float(self.orders[j] * self.mesh_frequency_Hz[i])
        near = float(self.natural_frequencies_Hz[
            int(np.argmin(np.abs(self.natural_frequencies_Hz - f)))]) \
            if self.natural_frequencies_Hz.size else float("nan")
        return {"speed_rpm": float(self.speeds_rpm[i]),
                "rms_accel_m_s2": float(self.rms_accel[i]),
                "mesh_frequency_Hz": float(self.mesh_frequency_Hz[i]),
                "dominant_order": int(self.orders[j]), "order_frequency_Hz": f,
                "nearest_natural_frequency_Hz": near}

    def to_dict(self) -> dict:
        out = {"torque_Nm": self.torque_Nm, "modification": dict(self.modification),
               "teeth_pinion": self.teeth_pinion, "harmonics": self.harmonics,
               "mean_stiffness_N_per_m": self.mean_stiffness_N_per_m,
               "orders": list(self.orders),
               "shaft_orders": [o * self.teeth_pinion for o in self.orders],
               "speeds_rpm": self.speeds_rpm, "mesh_frequency_Hz": self.mesh_frequency_Hz,
               "rms_accel_m_s2": self.rms_accel,
               "order_amplitudes_m_s2": self.order_amplitudes,
               "order_phases_rad": None if self.order_harmonics is None
               else np.angle(self.order_harmonics),
               "natural_frequencies_Hz": self.natural_frequencies_Hz,
               "peak": self.peak()}
        if self.dynamic_factor is not None:
            out["dynamic_factor"] = self.dynamic_factor
        return out


def speed_grid(lo_rpm: float = DEFAULT_SPEED_RANGE_RPM[0],
               hi_rpm: float = DEFAULT_SPEED_RANGE_RPM[1],
               count: int = DEFAULT_SPEED_COUNT) -> np.ndarray:
    """``count`` equidistant pinion speeds from ``lo_rpm`` to ``hi_rpm`` (inclusive)."""
    lo = check_positive("speed_min_rpm", lo_rpm)
    hi = check_positive("speed_max_rpm", hi_rpm)
    if hi <= lo:
        raise GearTwinError(f"must exceed speed_min_rpm ({lo_rpm!r})", key="speed_max_rpm",
                            value=hi_rpm)
    n = int(count)
    if n < 2 or n > MAX_SPEEDS:
        raise GearTwinError(f"must be in [2, {MAX_SPEEDS}]", key="speed_count", value=count)
    return np.linspace(lo, hi, n)


def _check_speeds(speeds_rpm) -> np.ndarray:
    s = np.array(speeds_rpm, dtype=float).ravel()      # a copy: it is frozen below
    if s.size == 0:
        raise GearTwinError("needs at least one value", key="speeds_rpm")
    if s.size > MAX_SPEEDS:
        raise GearTwinError(f"{s.size} values, at most {MAX_SPEEDS}", key="speeds_rpm")
    bad = np.flatnonzero(~np.isfinite(s) | (s <= 0))
    if bad.size:
        raise GearTwinError("must be a positive rpm value", key="speeds_rpm",
                            value=float(s[bad[0]]), sep=" value ",
                            shown=f"{float(s[bad[0]])!r} (index {bad[0]})")
    return s


def _check_orders(orders, N: int) -> tuple[int, ...]:
    out = tuple(int(o) for o in orders)
    if not out:
        raise GearTwinError("needs at least one mesh order", key="orders")
    for o in out:
        if o < 1 or o > N:
            raise GearTwinError(f"mesh orders must be in [1, {N}] (dynamics.harmonics)",
                                key="orders", value=o, shown=f"{o}", sep=' value ')
    return out


def receptances(model: DynamicModel, speeds_rpm: np.ndarray, N: int) -> np.ndarray:
    """H(n ω_m) (S, N+1) at every speed (m/N; column 0 unused, NaN), supports only."""
    wm = model.z1 * rpm_to_rad_s(np.asarray(speeds_rpm, dtype=float))
    H = np.full((wm.size, N + 1), np.nan + 0j)
    H[:, 1:] = model.structure_receptance(np.outer(wm, np.arange(1, N + 1)))
    return H


def model_and_provider(source):
    """(DynamicModel, stiffness provider or None, context or None) of a run-up source."""
    if isinstance(source, DynamicModel):
        return source, None, None
    if hasattr(source, "provider") and hasattr(source, "model"):    # an EvaluationContext
        return source.model, source.provider, source
    if hasattr(source, "stiffness_provider"):                        # a GearPair
        return DynamicModel(source.cfg, source.geo), source.stiffness_provider(), None
    raise GearTwinError(f"run-up source {type(source).__name__}: needs an "
                        f"EvaluationContext, a GearPair or a DynamicModel")


def model_and_curve(source, mod, torque: float, tvms):
    """(DynamicModel, MeshStiffness, modification dict) from a context, pair or model:
    ``tvms`` if given, else the provider's curve of ``mod`` at ``torque`` (N·m)."""
    model, provider, ctx = model_and_provider(source)
    info: dict = {}
    if tvms is None:
        if provider is None:
            raise GearTwinError("tvms: a DynamicModel source needs the mesh stiffness curve")
        m = ctx.modification(mod) if ctx is not None else provider.pair.modification(mod)
        tvms = provider.curves(m, [torque])[0]
        info = {"a": float(m.a), "b": float(m.b)}
    return model, as_stiffness(tvms), info


def run_up(source, mod, torque_Nm: float, speeds_rpm: Sequence[float],
           orders: Sequence[int] = DEFAULT_ORDERS, *, tvms=None,
           dynamic_factor: bool = False, receptance_table=None) -> RunUp:
    """X and mesh-order amplitudes at every speed for one modification and torque.

    Parameters
    ----------
    source : an :class:`~gear_twin.core.optimize.objective.EvaluationContext` (its model
        and stiffness provider), a :class:`~gear_twin.core.pair.GearPair` (LTCA TVMS) or a
        :class:`DynamicModel` (then ``tvms`` is required).
    mod : Modification, PhysicalModification or (a, b); ignored when ``tvms`` is given.
    torque_Nm : pinion torque (N·m, > 0).
    speeds_rpm : pinion speeds (rpm, > 0), any order.
    orders : mesh orders reported in ``order_amplitudes`` (1..N).
    tvms : a mesh stiffness curve (N/m) to use instead of the provider's.
    dynamic_factor : also the dynamic factor max F / F̄ per speed (4N-point synthesis).
    receptance_table : :func:`receptances` of these speeds, to share between run-ups.
    """
    torque = check_positive("torque_Nm", torque_Nm)
    speeds = _check_speeds(speeds_rpm)
    model, ks, info = model_and_curve(source, mod, torque, tvms)
    N = model.harmonics
    ords = _check_orders(orders, N)
    H = receptances(model, speeds, N) if receptance_table is None else receptance_table
    if H.shape != (speeds.size, N + 1):
        raise GearTwinError(f"receptance_table shape {H.shape}: needs ({speeds.size}, {N + 1})")
    Fbar, cm = model.static_force(torque), model.mesh_damping(ks.mean)
    kk = ks.two_sided(2 * N)
    ke = tangent_excitation(ks, kk, N)      # None for the secant definition
    n = np.arange(1, N + 1)
    wm_all = model.z1 * rpm_to_rad_s(speeds)
    A = np.empty((speeds.size, N), dtype=complex)
    dyn = np.empty(speeds.size) if dynamic_factor else None
    if dynamic_factor:
        M = 4 * N
        kgrid = ks.at_phase(np.arange(M) / M)
        e = np.exp(2j * np.pi * np.outer(np.arange(M), np.arange(N + 1)) / M)
    for s, wm in enumerate(wm_all):
        Y = solve_harmonics(kk, H[s], wm, cm, Fbar, N, ke)      # n = −N..N
        A[s] = -(n * wm) ** 2 * Y[N + 1:]
        if dynamic_factor:
            Yp = Y[N:]
            y = (2.0 * (e @ Yp).real - Yp[0].real)
            v = (2.0 * (e @ (1j * np.arange(N + 1) * wm * Yp)).real)
            dyn[s] = float(np.max(kgrid * y + cm * v) / Fbar)
    # X over the mesh harmonics the objective keeps (objective.mesh_harmonics, where the
    # model has that setting; None: all N, Eq. 35) - the same X as rms_accel
    band = getattr(model, "objective_harmonics", None)
    nb = N if band is None else max(1, min(int(band), N))
    rms = np.sqrt(2.0 * np.sum(np.abs(A[:, :nb]) ** 2, axis=1))
    Ao = A[:, [o - 1 for o in ords]]
    amps = 2.0 * np.abs(Ao)
    fn = model.natural_frequencies(ks.mean)
    fn = fn[fn > 0]
    for arr in (speeds, rms, amps, fn, Ao):
        arr.setflags(write=False)
    return RunUp(speeds, rms, amps, fn, ords, torque, int(model.z1), ks.mean, N, info, dyn,
                 Ao)


def run_up_map(source, mods: Sequence, torques_Nm: Sequence[float],
               speeds_rpm: Sequence[float], orders: Sequence[int] = DEFAULT_ORDERS,
               progress=None) -> list[list[RunUp]]:
    """Run-ups ``[modification][torque]``; one TVMS fit per modification (the provider's
    cache), one curve per load, the receptance of each speed shared by all of them.
    ``progress(done, total)`` is called after each run-up."""
    total, done, out = len(mods) * len(torques_Nm), 0, []
    speeds = _check_speeds(speeds_rpm)
    model = model_and_provider(source)[0]
    H = receptances(model, speeds, model.harmonics)
    for mod in mods:
        row = []
        for T in torques_Nm:
            row.append(run_up(source, mod, T, speeds, orders, receptance_table=H))
            done += 1
            if progress is not None:
                progress(done, total)
        out.append(row)
    return out
