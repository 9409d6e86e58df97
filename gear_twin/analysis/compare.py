"""Measured vs. simulated LTE: angle-domain alignment, differences, overlay plot.

The paper's check (Section 3.1, Figs. 12–13) is the LTE amplitude of the modified pair
at 100 N·m and 14 r/min: 6.9″ simulated against 6.8″ measured, a 1.5 % difference.
:func:`compare_bags` does the same for two bags (a measured log imported with
``gear-twin import-csv`` and a twin recording, or any two runs):

1. the LTE of each (Eq. 36, :mod:`gear_twin.analysis.analyze`) over the chosen segment, as a
   function of the pinion rotation θ — time and speed drop out;
2. the mesh-synchronous average of each over one mesh cycle (2π/z1 of pinion rotation);
   the simulated one is shifted in mesh phase to the circular cross-correlation maximum
   with the measured one (the two runs start at arbitrary mesh phases);
3. both LTEs resampled on one common pinion-angle grid (the simulated with the shift), so
   they can be plotted over each other and subtracted sample by sample;
4. differences of the peak-to-peak values (per mesh cycle, of the synchronous average,
   of the whole window) and of the mesh-order amplitudes, absolute and relative to the
   measured value: ``rel = (simulated − measured) / measured`` (the paper's
   (6.9 − 6.8) / 6.8 = +1.5 %).

Example
-------
>>> import numpy as np
>>> a = np.cos(np.linspace(0, 2 * np.pi, 64, endpoint=False))
>>> round(mesh_phase_shift(a, np.roll(a, 5))[0], 6)   # samples the second lags by
5.0
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np

from gear_twin.analysis.analyze import analyze_bag
from gear_twin.analysis.segments import segment_slice
from gear_twin.core.lte import lte_from_gratings, pinion_order_spectrum, synchronous_average
from gear_twin.io.bag import BagData, read_bag_data
from gear_twin.units import ARCSEC_PER_RAD
from gear_twin.errors import DataError, GearTwinError

SYNC_POINTS = 128


def mesh_phase_shift(reference: np.ndarray, other: np.ndarray) -> tuple[float, float]:
    """Circular shift (in samples, fractional) that best aligns ``other`` to ``reference``.

    ``np.roll(other, -shift) ≈ reference``; returns (shift, normalised correlation at the
    maximum). Parabolic interpolation around the discrete maximum.
    """
    a = np.asarray(reference, float) - np.mean(reference)
    b = np.asarray(other, float) - np.mean(other)
    n = a.size
    c = np.fft.irfft(np.conj(np.fft.rfft(a)) * np.fft.rfft(b), n)
    k = int(np.argmax(c))
    y0, y1, y2 = c[(k - 1) % n], c[k], c[(k + 1) % n]
    den = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    norm = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    shift = (k + frac) % n
    return float(shift if shift <= n / 2 else shift - n), float(y1 / norm) if norm else 0.0


def _choose_segment(result: dict, index: int | None, label: str) -> dict:
    segs = [s for s in result["segments"] if s.get("lte")]
    if not segs:
        raise DataError(f"{label} bag {result['bag']!r}: no segment with an LTE "
                        f"(no /rig/gratings, or shorter than one mesh cycle)")
    if index is None:
        return max(segs, key=lambda s: s["lte"]["mesh_cycles"])
    for s in result["segments"]:
        if s["index"] == index:
            if not s.get("lte"):
                raise DataError(f"{label} bag {result['bag']!r}: segment {index} has no LTE")
            return s
    raise GearTwinError(f"{label} segment {index}: the bag has segments "
                        f"{[s['index'] for s in result['segments']]}")


def lte_curve(data: BagData, seg: dict, teeth: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """(θ pinion rotation rad, δ arcsec, mean removed) of one analysed segment."""
    g = data.gratings
    sl = segment_slice(g.t, seg)
    theta, delta = lte_from_gratings(g.pinion[sl], g.gear[sl], teeth)
    x = delta * ARCSEC_PER_RAD
    return theta, x - x.mean()


def _rel(sim: float | None, meas: float | None) -> float | None:
    if sim is None or meas is None or meas == 0:
        return None
    return (sim - meas) / abs(meas)


def _figures(seg: Mapping[str, Any]) -> dict:
    lte = seg["lte"]
    return {"segment": seg["index"], "torque_Nm": seg["torque_Nm"],
            "speed_rpm": seg["speed_rpm"], "scheme": seg["scheme"],
            "mesh_cycles": lte["mesh_cycles"],
            "ptp_arcsec": lte["ptp_arcsec"],
            "ptp_sync_average_arcsec": lte["ptp_sync_average_arcsec"],
            "ptp_total_arcsec": lte["ptp_total_arcsec"],
            "ptp_um": lte.get("ptp_um"),
            "orders": {o["name"]: o["amplitude_arcsec"] for o in lte["orders"]}}


def _compare_curves(tm, xm, fm: dict, ts_, xs, fs: dict, z: tuple[int, int]) -> dict:
    """Align two LTE curves (θ pinion rad, x arcsec) and difference their figures."""
    mesh = 2 * math.pi / z[0]
    am = synchronous_average(tm, xm, mesh, SYNC_POINTS)
    as_ = synchronous_average(ts_, xs, mesh, SYNC_POINTS)
    am, as_ = am - am.mean(), as_ - as_.mean()
    shift_samples, corr = mesh_phase_shift(am, as_)
    shift = shift_samples / SYNC_POINTS * mesh            # rad of pinion rotation
    phase = np.arange(SYNC_POINTS) / SYNC_POINTS * mesh
    as_aligned = np.interp(phase + shift, phase, as_, period=mesh)
    # common pinion-angle grid: measured from its start, simulated shifted by `shift`
    # (modulo whole mesh cycles, so that the shifted grid stays inside its record)
    offset = shift % mesh
    length = min(tm[-1], ts_[-1] - offset)
    if length < mesh:
        raise DataError("the two LTE records overlap by less than one mesh cycle")
    grid = np.arange(0.0, length, mesh / SYNC_POINTS)
    ym = np.interp(grid, tm, xm)
    ysim = np.interp(grid + offset, ts_, xs)
    ym, ysim = ym - ym.mean(), ysim - ysim.mean()
    keys = ("ptp_arcsec", "ptp_sync_average_arcsec", "ptp_total_arcsec")
    diff = {k: (fs[k] - fm[k]) if fs[k] is not None and fm[k] is not None else None
            for k in keys}
    rel = {k: _rel(fs[k], fm[k]) for k in keys}
    names = [n for n in fm["orders"] if n.startswith("mesh")] + \
        [n for n in fm["orders"] if not n.startswith("mesh")]
    order_rows = []
    for n in names:
        a, b = fm["orders"].get(n), fs["orders"].get(n)
        order_rows.append({"name": n, "measured_arcsec": a, "simulated_arcsec": b,
                           "difference_arcsec": (b - a) if a is not None and b is not None
                           else None, "relative": _rel(b, a)})
    return {
        "teeth": list(z), "measured": fm, "simulated": fs,
        "difference": diff, "relative": rel, "orders": order_rows,
        "alignment": {"shift_deg_pinion": math.degrees(shift),
                      "shift_fraction_of_mesh_cycle": shift / mesh,
                      "correlation": corr,
                      "common_grid_mesh_cycles": length / mesh,
                      "rms_difference_sync_average_arcsec":
                          float(np.sqrt(np.mean((as_aligned - am) ** 2))),
                      "rms_difference_common_grid_arcsec":
                          float(np.sqrt(np.mean((ysim - ym) ** 2)))},
        "curves": {"grid_rad": grid, "measured": ym, "simulated": ysim,
                   "phase_rad": phase, "sync_measured": am, "sync_simulated": as_aligned},
    }


def compare_bags(measured: str | Path, simulated: str | Path, *,
                 segment_measured: int | None = None, segment_simulated: int | None = None,
                 settle: float = 0.1, teeth: Sequence[int] | None = None,
                 recover: bool = False) -> dict:
    """Compare the LTE of two bags (see the module docstring); ``recover``: an
    unfinished bag's complete chunks are read (as ``analyze --recover``).

    Segments default to the longest segment with an LTE in each bag. Returns a dict with
    ``measured`` / ``simulated`` figures, ``difference`` (absolute, arcsec) and
    ``relative`` ((sim − meas)/meas), the mesh-phase ``shift_deg`` (of pinion rotation),
    and ``curves`` (arrays for plotting: not JSON-sized; drop before printing).
    """
    dm = read_bag_data(measured, recover=recover)
    ds = read_bag_data(simulated, recover=recover)
    rm = analyze_bag(dm, teeth=teeth, settle=settle, recover=recover)
    rs = analyze_bag(ds, teeth=teeth, settle=settle, recover=recover)
    if rm["teeth"] != rs["teeth"]:
        raise DataError(f"the bags are of different pairs: teeth {rm['teeth']} "
                        f"(measured) vs {rs['teeth']} (simulated)")
    z = tuple(rm["teeth"])
    sm = _choose_segment(rm, segment_measured, "measured")
    ss = _choose_segment(rs, segment_simulated, "simulated")
    tm, xm = lte_curve(dm, sm, z)
    ts_, xs = lte_curve(ds, ss, z)
    out = _compare_curves(tm, xm, _figures(sm), ts_, xs, _figures(ss), z)
    return {"measured_bag": str(measured), "simulated_bag": str(simulated), **out}


def compare_with_curve(measured: str | Path, phases: Sequence[float],
                       te_arcsec: Sequence[float], *, segment_measured: int | None = None,
                       settle: float = 0.1, teeth: Sequence[int] | None = None,
                       label: str = "LTCA") -> dict:
    """Compare a measured bag with a computed LTE over one mesh cycle (e.g. the core
    LTCA ``lte_arcsec`` at the experiment's load, sampled at ``phases`` in [0, 1)).

    The LTCA reports the gear's lag (TE > 0), Eq. 36 gives δ = −TE: the curve is negated,
    repeated over as many mesh cycles as the measured window, and compared like a
    simulated bag (orders other than the mesh harmonics are not in such a curve: None).
    """
    dm = read_bag_data(measured)
    rm = analyze_bag(dm, teeth=teeth, settle=settle)
    z = tuple(rm["teeth"])
    sm = _choose_segment(rm, segment_measured, "measured")
    tm, xm = lte_curve(dm, sm, z)
    ph = np.asarray(phases, float) % 1.0
    order = np.argsort(ph)
    ph, curve = ph[order], -np.asarray(te_arcsec, float)[order]
    mesh = 2 * math.pi / z[0]
    ts_ = np.linspace(0.0, tm[-1], max(tm.size, 64))
    xs = np.interp((ts_ / mesh) % 1.0, ph, curve, period=1.0)
    xs = xs - xs.mean()
    n = ph.size
    spec = np.fft.rfft(np.interp(np.arange(n) / n, ph, curve, period=1.0)) / n
    fm = _figures(sm)
    orders = {}
    for name in fm["orders"]:
        if name.startswith("mesh x"):
            h = int(name.split("x")[1])
            orders[name] = float(2 * abs(spec[h])) if h < spec.size else None
        else:
            orders[name] = None
    fs = {"segment": None, "torque_Nm": None, "speed_rpm": None, "scheme": label,
          "mesh_cycles": tm[-1] / mesh, "ptp_arcsec": float(np.ptp(curve)),
          "ptp_sync_average_arcsec": float(np.ptp(curve)),
          "ptp_total_arcsec": float(np.ptp(curve)), "ptp_um": None, "orders": orders}
    out = _compare_curves(tm, xm, fm, ts_, xs, fs, z)
    return {"measured_bag": str(measured), "simulated_bag": None,
            "simulated_source": label, **out}


def without_curves(result: dict) -> dict:
    """The result of :func:`compare_bags` without the plotting arrays (for JSON)."""
    return {k: v for k, v in result.items() if k != "curves"}


# --------------------------------------------------------------------------- plots
def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out: str | Path) -> str:
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise DataError(f"cannot write the plot {str(out)!r}: {exc.strerror}") from None
    finally:
        _mpl().close(fig)
    return str(out)


def plot_compare(result: dict, out: str | Path, *, labels=("measured", "simulated"),
                 cycles: int = 6) -> str:
    """Overlay plot of :func:`compare_bags`: LTE over a few mesh cycles on the common
    pinion-angle grid, the mesh-synchronous averages and their difference, and the order
    amplitudes side by side. Returns the file written."""
    plt = _mpl()
    c = result["curves"]
    z1 = result["teeth"][0]
    mesh_deg = 360.0 / z1
    fig = plt.figure(figsize=(11, 8.2))
    gs = fig.add_gridspec(2, 2, height_ratios=[1, 1])
    ax = fig.add_subplot(gs[0, :])
    n = min(c["grid_rad"].size, cycles * SYNC_POINTS)
    deg = np.degrees(c["grid_rad"][:n])
    ax.plot(deg, c["measured"][:n], color="C0", lw=1.4, label=labels[0])
    ax.plot(deg, c["simulated"][:n], color="C3", lw=1.2, ls="--", label=labels[1])
    for k in range(cycles + 1):
        ax.axvline(k * mesh_deg, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("pinion rotation from the start of the window (deg); grey lines: mesh "
                  f"cycles of {mesh_deg:.3f} deg")
    ax.set_ylabel("LTE, mean removed (arcsec of the gear)")
    m, s = result["measured"], result["simulated"]
    rel = result["relative"]["ptp_arcsec"]
    ax.set_title(f"LTE on a common pinion-angle grid — ptp per mesh cycle: {labels[0]} "
                 f"{m['ptp_arcsec']:.2f}″, {labels[1]} {s['ptp_arcsec']:.2f}″ "
                 f"({100 * rel:+.1f} %)" if rel is not None else "LTE")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(gs[1, 0])
    ph = np.degrees(c["phase_rad"])
    ax.plot(ph, c["sync_measured"], color="C0", lw=1.6, label=labels[0])
    ax.plot(ph, c["sync_simulated"], color="C3", lw=1.4, ls="--",
            label=f"{labels[1]} (shifted "
                  f"{result['alignment']['shift_deg_pinion']:+.2f} deg)")
    ax.plot(ph, c["sync_simulated"] - c["sync_measured"], color="0.4", lw=1.0,
            label="difference")
    ax.set_xlim(0, mesh_deg)
    ax.set_xlabel("mesh phase (deg of pinion rotation)")
    ax.set_ylabel("synchronous average (arcsec)")
    ax.set_title(f"mesh-synchronous average — ptp {m['ptp_sync_average_arcsec']:.2f}″ vs "
                 f"{s['ptp_sync_average_arcsec']:.2f}″", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(gs[1, 1])
    rows = [r for r in result["orders"]
            if r["measured_arcsec"] is not None or r["simulated_arcsec"] is not None]
    rows = [r for r in rows if max(r["measured_arcsec"] or 0, r["simulated_arcsec"] or 0)
            >= 0.01]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["measured_arcsec"] or 0 for r in rows], 0.4, color="C0",
           label=labels[0])
    ax.bar(x + 0.2, [r["simulated_arcsec"] or 0 for r in rows], 0.4, color="C3",
           label=labels[1])
    ax.set_xticks(x, [r["name"] for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("amplitude (arcsec)")
    ax.set_title("order amplitudes (least squares; orders ≥ 0.01″)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return _save(fig, out)


def plot_analysis(bag: str | Path | BagData, result: dict, out: str | Path, *,
                  settle: float = 0.1, teeth: Sequence[int] | None = None,
                  segment: int | None = None) -> str:
    """LTE of one segment (whole window and a zoom on a few mesh cycles) and its order
    spectrum, for ``gear-twin analyze --plot``."""

    plt = _mpl()
    data = bag if isinstance(bag, BagData) else read_bag_data(bag)
    z = tuple(teeth) if teeth else tuple(result["teeth"])
    seg = _choose_segment(result, segment, "the")
    theta, x = lte_curve(data, seg, z)
    sp = pinion_order_spectrum(theta, x, z)
    revs = sp.periods * sp.period / (2 * math.pi)
    fig, axes = plt.subplots(3, 1, figsize=(10, 9))
    ax = axes[0]
    ax.plot(theta / (2 * math.pi), x, lw=0.6)
    ax.set_xlabel("pinion revolutions from the start of the window")
    ax.set_ylabel("LTE (arcsec of the gear)")
    tq = seg["torque_Nm"]
    ax.set_title(f"{Path(result['bag']).name}, segment {seg['index']}"
                 + (f", {tq:.0f} N·m" if tq is not None else "")
                 + (f", {seg['speed_rpm']:.1f} rpm" if seg['speed_rpm'] else "")
                 + (f", {seg['scheme']}" if seg['scheme'] else "")
                 + f" — ptp per mesh cycle {seg['lte']['ptp_arcsec']:.2f}″")
    ax.grid(alpha=0.3)
    ax = axes[1]
    mesh = 2 * math.pi / z[0]
    keep = theta <= 5 * mesh
    ax.plot(np.degrees(theta[keep]), x[keep], ".-", ms=2.5, lw=0.8)
    for k in range(6):
        ax.axvline(math.degrees(k * mesh), color="0.8", lw=0.8, zorder=0)
    ax.set_xlabel(f"pinion rotation (deg); grey lines: mesh cycles of "
                  f"{360 / z[0]:.3f} deg")
    ax.set_ylabel("LTE (arcsec)")
    ax.grid(alpha=0.3)
    ax = axes[2]
    lim = 4 * z[0] + 2
    k = sp.order <= lim
    ax.vlines(sp.order[k], 0, sp.amplitude[k], lw=1.0)
    for h in range(1, 5):
        ax.axvline(h * z[0], color="C3", lw=0.6, ls=":", zorder=0)
    ax.set_xlim(0, lim)
    ax.set_xlabel(f"order of the pinion rotation (mesh order {z[0]} and harmonics dotted; "
                  f"gear 1/rev = {z[0] / z[1]:.3f})")
    ax.set_ylabel("amplitude (arcsec)")
    ax.set_title(f"order spectrum over {revs:.4g} pinion revolutions (FFT)",
                 fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, out)
