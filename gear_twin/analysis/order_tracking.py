"""Order tracking of a run-up: order amplitudes against speed from a shaft angle and a signal.

A run-up record gives at sample times t_i the pinion angle θ_i (rad, the grating reading,
unwrapped) and a signal x_i (the LOA acceleration ÿ, m/s², or the LTE of Eq. 36, rad).
The record is cut into windows of ``revolutions`` whole pinion revolutions (angle
θ_a … θ_a + 2πW); in each the complex amplitude of shaft order o is the angle-domain
Fourier coefficient, by the trapezoidal rule on the measured (non-uniform) angle steps,

    C_o = (1 / πW) ∫ x(θ) w(θ) e^{−i o θ} dθ,   a_o = |C_o|     (peak amplitude),

with the Hann window w = 1 − cos((θ − θ_a)/W) (mean 1). A component a cos(pθ + φ) of an
integer order p gives a_o = a δ_po exactly at a constant speed for W ≥ 2 (w has orders
0, ±1/W only, so integer orders stay orthogonal), and the window keeps the leakage of the
many orders beyond the sampled ones (the trapezoid of a non-periodic sample grid) small;
no resampling, no interpolation filter. The record is tracked
from its last angle reversal on (the jitter of a standstill). The window's speed is
its mean, n = 60 ΔΘ / (2π Δt) rpm (the speed from the grating stream). Mesh order m is
shaft order m·z1 of the pinion.

:func:`reference_orders` gives the same amplitudes from the core's periodic steady state
at each window speed (the harmonic balance: a_m = 2 |(m ω_m)² Y_m|, what the run-up of
:mod:`gear_twin.core.dynamics.runup` reports); :func:`compare_orders` the relative
difference. A window whose speed is below ``min_speed_rpm`` is skipped.

>>> t = np.arange(0, 2.0, 1e-4)
>>> th = 2 * np.pi * (5 * t + 2 * t ** 2)                 # 5 -> 13 rev/s
>>> x = 3.0 * np.cos(22 * th) + 0.5 * np.sin(44 * th)
>>> ot = track_orders(t, th, x, [22, 44], revolutions=2)
>>> bool(np.allclose(ot.amplitudes, [3.0, 0.5], rtol=2e-3))
True
"""
from __future__ import annotations

import json
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence

import numpy as np

from gear_twin.config import load_config
from gear_twin.core import GearPair
from gear_twin.core.dynamics import DriveLineModel, DynamicModel
from gear_twin.core.flank import Modification
from gear_twin.core.lte import lte_from_angles
from gear_twin.errors import DataError
from gear_twin.io import RUNUP
from gear_twin.io.bag import bag_info, read_bag, recover as recovery, unfinished_state
from gear_twin.units import RPM, to_arcsec

#: speeds per window at which the core reference is evaluated (Hann-weighted)
PROFILE_POINTS = 5


@dataclass(frozen=True)
class OrderTrack:
    """Per window: ``speed_rpm`` (mean pinion speed), ``time_s`` (mid time), and
    ``amplitudes[w, j]`` the peak amplitude of shaft order ``orders[j]`` (unit of the
    signal); ``phases`` (rad, cosine phase)."""

    orders: tuple[float, ...]
    speed_rpm: np.ndarray
    time_s: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    revolutions: int
    signal: str = ""
    #: per window, the speed (rpm) at PROFILE_POINTS angles and the Hann weights there
    profile_speed_rpm: np.ndarray | None = None
    profile_weights: np.ndarray | None = None
    start_s: np.ndarray | None = None
    end_s: np.ndarray | None = None

    def window_means(self, time_s, values) -> np.ndarray:
        """Mean of ``values`` (sampled at ``time_s``) over each window's time span."""
        t, v = np.asarray(time_s, float), np.asarray(values, float)
        out = np.empty(len(self.speed_rpm))
        for w, (a, b) in enumerate(zip(self.start_s, self.end_s)):
            m = (t >= a) & (t <= b)
            out[w] = float(v[m].mean()) if m.any() else math.nan
        return out

    def to_dict(self) -> dict:
        return {"signal": self.signal, "orders": list(self.orders),
                "revolutions_per_window": self.revolutions,
                "speed_rpm": self.speed_rpm.tolist(), "time_s": self.time_s.tolist(),
                "amplitudes": self.amplitudes.tolist()}


def track_orders(time_s, angle_rad, signal, orders: Sequence[float], revolutions: int = 4,
                 min_speed_rpm: float = 0.0, signal_name: str = "") -> OrderTrack:
    """Order amplitudes of ``signal`` per window of ``revolutions`` pinion revolutions
    (module docstring). ``angle_rad`` must increase (a run-up); DataError otherwise."""
    t = np.asarray(time_s, dtype=float)
    th = np.asarray(angle_rad, dtype=float)
    x = np.asarray(signal, dtype=float)
    if not (t.shape == th.shape == x.shape) or t.ndim != 1:
        raise DataError(f"order tracking: time, angle and signal must be 1-D arrays of one "
                        f"length (got {t.shape}, {th.shape}, {x.shape})")
    W = int(revolutions)
    if W < 2:
        raise DataError(f"revolutions = {revolutions!r}: must be >= 2")
    if t.size < 4 or not np.all(np.isfinite(th)) or not np.all(np.isfinite(x)):
        raise DataError("order tracking: needs >= 4 finite samples")
    bad = np.flatnonzero(np.diff(th) < 0)
    if bad.size:                      # standstill jitter: track after the last reversal
        k = int(bad[-1]) + 1
        t, th, x = t[k:], th[k:], x[k:]
        if th.size < 4 or th[-1] - th[0] < 2 * math.pi * W:
            raise DataError(f"order tracking: the angle decreases at sample {k} "
                            f"(t = {t[0] if t.size else math.nan:.6g} s) and less than "
                            f"{W} revolutions follow: not a run-up")
    o = np.asarray([float(v) for v in orders])
    span = 2 * math.pi * W
    edges = np.arange(th[0], th[-1] + 1e-12, span)
    starts = np.searchsorted(th, edges)
    speeds, times, amps, phs, prof, t0s, t1s = [], [], [], [], [], [], []
    u = (np.arange(PROFILE_POINTS) + 0.5) / PROFILE_POINTS
    pw = 1.0 - np.cos(2 * math.pi * u)
    for w in range(len(edges) - 1):
        i0, i1 = int(starts[w]), int(starts[w + 1])
        if i1 - i0 < 4:
            continue
        sl = slice(max(i0 - 1, 0), min(i1 + 1, th.size))
        tw, thw, xw = t[sl], th[sl], x[sl]
        # clip the window to exactly [θa, θa + span] (linear interpolation at the ends)
        a, b = edges[w], edges[w] + span
        tw, thw, xw = _clip(tw, thw, xw, a, b)
        dur = tw[-1] - tw[0]
        rpm = (thw[-1] - thw[0]) / dur / RPM if dur > 0 else math.nan
        if not rpm >= min_speed_rpm:
            continue
        hann = 1.0 - np.cos((thw - a) / W)                     # Hann window in angle, mean 1
        f = (xw * hann)[:, None] * np.exp(-1j * o[None, :] * thw[:, None])
        C = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(thw)[:, None], axis=0) / (math.pi * W)
        speeds.append(rpm)
        times.append(0.5 * (tw[0] + tw[-1]))
        t0s.append(tw[0])
        t1s.append(tw[-1])
        # speed profile: dθ/dt at PROFILE_POINTS angles (finite differences over ±1/2P)
        half = 0.5 * span / PROFILE_POINTS
        ta = np.interp(a + u * span - half, thw, tw)
        tb = np.interp(a + u * span + half, thw, tw)
        prof.append(2 * half / np.maximum(tb - ta, 1e-300) / RPM)
        amps.append(np.abs(C))
        phs.append(np.angle(C))
    if not speeds:
        raise DataError(f"order tracking: the record has no window of {W} revolutions "
                        f"above {min_speed_rpm:g} rpm")
    return OrderTrack(tuple(o.tolist()), np.array(speeds), np.array(times), np.array(amps),
                      np.array(phs), W, signal_name, np.array(prof), pw, np.array(t0s),
                      np.array(t1s))


def _clip(t, th, x, a, b):
    """Samples with a ≤ θ ≤ b plus the interpolated end points at θ = a and θ = b."""
    inside = (th > a) & (th < b)
    ta, xa = np.interp(a, th, t), np.interp(a, th, x)
    tb, xb = np.interp(b, th, t), np.interp(b, th, x)
    return (np.concatenate([[ta], t[inside], [tb]]), np.concatenate([[a], th[inside], [b]]),
            np.concatenate([[xa], x[inside], [xb]]))


def core_order(model, tvms, torque_Nm: float, speed_rpm: float, mesh_orders) -> np.ndarray:
    """Complex peak amplitudes A_m = −2 (m ω_m)² Y_m (m/s²) of mesh orders ``mesh_orders``
    of ÿ in the core's periodic steady state of ``model`` (anything with
    ``steady_state(tvms, torque, speed)``: DynamicModel, DriveLineModel) — what the core
    run-up (:func:`gear_twin.core.dynamics.runup.run_up`) reports as |A_m| per speed."""
    ss = model.steady_state(tvms, torque_Nm, float(speed_rpm), points=8)
    wm = 2 * math.pi * ss.mesh_frequency_Hz
    mo = np.asarray(mesh_orders, dtype=int)
    return -2.0 * (mo * wm) ** 2 * ss.harmonics_Y[mo]


def core_lte_order(model, tvms, torque_Nm: float, speed_rpm: float, mesh_orders) -> np.ndarray:
    """Complex peak amplitudes 2 δ_m (arcsec of the gear) of mesh orders ``mesh_orders`` of
    the LTE (Eq. 36 on the true shaft angles) in the core's periodic steady state of a
    DriveLineModel (:meth:`~gear_twin.core.dynamics.driveline.DriveLineModel.rotation_error_harmonics`)."""
    ss = model.steady_state(tvms, torque_Nm, float(speed_rpm), points=8)
    return 2.0 * to_arcsec(model.rotation_error_harmonics(ss, mesh_orders))


def reference_orders(model, tvms, track: OrderTrack, torques_Nm, mesh_orders,
                     of=core_order) -> np.ndarray:
    """The core's amplitudes of ``mesh_orders`` as the tracker sees them, per window of
    ``track``: |Σ_k w_k A_m(n_k, T)| / Σ_k w_k over the window's speed profile n_k (Hann
    weights w_k), at the window's mean mesh torque T (``torques_Nm``, one per window:
    a run-up transmits i12 T1 + the brake side's inertia torque). The periodic state per
    speed is ``of`` (:func:`core_order` for ÿ, :func:`core_lte_order` for the LTE)."""
    T = np.broadcast_to(np.asarray(torques_Nm, dtype=float), (len(track.speed_rpm),))
    w = track.profile_weights
    out = np.empty((len(track.speed_rpm), len(mesh_orders)))
    for i, prof in enumerate(track.profile_speed_rpm):
        A = np.array([of(model, tvms, T[i], n, mesh_orders) for n in prof])
        out[i] = np.abs(w @ A) / w.sum()
    return out


def compare_orders(track: OrderTrack, reference: np.ndarray) -> np.ndarray:
    """Relative difference a_twin / a_core − 1 per window and order."""
    return track.amplitudes / np.asarray(reference) - 1.0


# --------------------------------------------------------------------------- a run-up bag
#: mesh orders tracked by default (the Campbell chart's)
MESH_ORDERS = tuple(range(1, 9))
#: relative agreement asked of the twin's order amplitudes against the core (issue 14)
AGREEMENT = 0.02
#: orders below this fraction of the window's largest are reported but not judged
SMALL_ORDER = 0.1


@dataclass(frozen=True)
class RunUpAnalysis:
    """Order tracking of a recorded run-up: ÿ (m/s²) and LTE (arcsec) mesh orders against
    speed, the core's amplitudes at the same windows and the relative differences."""

    run: dict
    acceleration: OrderTrack
    lte: OrderTrack
    mesh_orders: tuple[int, ...]
    torque_Nm: np.ndarray
    reference: np.ndarray | None
    min_speed_rpm: float
    lte_reference: np.ndarray | None = None

    @property
    def rel_diff(self) -> np.ndarray | None:
        return None if self.reference is None else compare_orders(self.acceleration,
                                                                   self.reference)

    def agreement(self, lte: bool = False) -> dict:
        """Fractions of the judged (window, order) pairs within AGREEMENT: all orders, and
        the orders ≥ SMALL_ORDER of the window's largest; worst differences (of ÿ, or of
        the LTE from the gratings with ``lte``)."""
        ref = self.lte_reference if lte else self.reference
        if ref is None:
            return {}
        amp = (self.lte if lte else self.acceleration).amplitudes
        d = amp / ref - 1.0
        big = ref >= SMALL_ORDER * ref.max(axis=1, keepdims=True)
        norm = np.abs(amp - ref) / ref.max(axis=1, keepdims=True)
        return {"windows": int(d.shape[0]), "tolerance": AGREEMENT,
                "within_all": float(np.mean(np.abs(d) < AGREEMENT)),
                "within_large_orders": float(np.mean(np.abs(d[big]) < AGREEMENT)),
                "max_rel_diff_large_orders": float(np.max(np.abs(d[big]))),
                   "median_rel_diff": float(np.median(np.abs(d))),
                "max_diff_of_largest_order": float(norm.max()),
                "within_per_order": [float(v) for v in np.mean(np.abs(d) < AGREEMENT, 0)]}

    def to_dict(self) -> dict:
        out = {"run": self.run, "mesh_orders": list(self.mesh_orders),
               "min_speed_rpm": self.min_speed_rpm,
               "acceleration_m_s2": self.acceleration.to_dict(),
               "lte_arcsec": self.lte.to_dict(), "torque_Nm": self.torque_Nm.tolist()}
        if self.reference is not None:
            out["core_acceleration_m_s2"] = self.reference.tolist()
            out["rel_diff"] = self.rel_diff.tolist()
            out["agreement"] = self.agreement()
        if self.lte_reference is not None:
            out["core_lte_arcsec"] = self.lte_reference.tolist()
            out["lte_agreement"] = self.agreement(lte=True)
        return out


def read_runup(path, recover: bool = False) -> tuple[dict, dict]:
    """The ``/rig/runup`` blocks of a bag as {channel: array} and the run's row (the bag's
    ``gear_twin.rows`` custom data; {} if absent). DataError if the bag has no blocks.
    ``recover``: an unfinished bag's complete chunks are read (as ``analyze --recover``)."""
    state = unfinished_state(path) if recover else ""
    if state and "--recover" not in state:
        raise DataError(state)
    if state:
        tmp = Path(tempfile.mkdtemp(prefix="gear_twin_recover_"))
        try:
            recovery.recover(path, tmp / "bag")
            ch, run = read_runup(tmp / "bag")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return ch, run
    data = read_bag(path, [RUNUP]).get(RUNUP)
    if data is None or len(data) == 0:
        raise DataError(f"bag {str(path)!r} has no {RUNUP} blocks: not a run-up recording")
    names = data.field("names")
    pos = data.field("position")
    rows = pos[np.isfinite(pos)].reshape(-1, len(names))
    ch = {n: rows[:, i] for i, n in enumerate(names)}
    try:
        custom = bag_info(path)["custom_data"]
        run = (json.loads(custom.get("gear_twin.rows", "[]")) or [{}])[0]
    except (ValueError, TypeError, IndexError):
        run = {}
    return ch, run


def analyze_runup(path, *, cfg=None, revolutions: int = 8, mesh_orders=MESH_ORDERS,
                  min_speed_rpm: float = 1000.0, compare: bool = True,
                  recover: bool = False) -> RunUpAnalysis:
    """Order tracking of a run-up bag (module docstring): the mesh orders of ÿ and of the
    LTE (Eq. 36 on the gratings, arcsec of the gear) per window of ``revolutions`` pinion
    revolutions, speed from the pinion grating; with ``compare`` the core's amplitudes of
    the same drive-line model at each window's speed profile and mean mesh torque
    (:func:`reference_orders`; the TVMS of the recorded scheme at the recorded torque);
    ``recover``: an unfinished bag's complete chunks (:func:`read_runup`)."""
    ch, run = read_runup(path, recover)
    cfg = cfg if cfg is not None else load_config()
    z1, z2 = cfg.pair.teeth
    shaft = [m * z1 for m in mesh_orders]
    t, th = ch["time_s"], ch["pinion_grating_rad"]
    acc = track_orders(t, th, ch["loa_accel_m_s2"], shaft, revolutions, min_speed_rpm,
                       "loa_accel_m_s2")
    lte = to_arcsec(lte_from_angles(th, ch["gear_grating_rad"], z2 / z1))
    lt = track_orders(t, th, lte - np.mean(lte), shaft, revolutions, min_speed_rpm,
                      "lte_arcsec")
    pair = GearPair(cfg)
    dlm = DriveLineModel(DynamicModel(cfg, pair.geo), cfg.drive_line)
    torque = acc.window_means(t, ch["mesh_force_N"]) / dlm.model.static_force(1.0)
    ref = lref = None
    if compare:
        mod = Modification(float(run.get("modification_a", 0.0)),
                           float(run.get("modification_b", 0.0))) if run else \
            Modification(cfg.scheme("scheme4").a, cfg.scheme("scheme4").b)
        T0 = float(run.get("torque_Nm", cfg.drive_line.runup_torque))
        curve = pair.tvms(mod).stiffness(T0)
        ref = reference_orders(dlm, curve, acc, torque, mesh_orders)
        lref = reference_orders(dlm, curve, lt, torque, mesh_orders, of=core_lte_order)
    return RunUpAnalysis(run, acc, lt, tuple(int(m) for m in mesh_orders), torque, ref,
                         float(min_speed_rpm), lref if compare else None)
