"""Figures of the working map: modes, run-up, Campbell chart, duty-cycle heat maps.

Every function takes core results (:class:`~gear_twin.core.dynamics.modes.Modes`,
:class:`~gear_twin.core.dynamics.runup.RunUp`,
:class:`~gear_twin.core.duty.histogram.DutyMap`,
:class:`~gear_twin.core.optimize.duty_cycle.XMap`) and returns a matplotlib figure
(Agg backend, :func:`gear_twin.report.figures.pyplot`); the report sections and the
``--plot`` option of ``gear-twin modes / run-up / duty-cycle`` save them.

Campbell chart: x the pinion speed n (rpm), y the frequency f (Hz); each mesh order k is
the line f = k z1 n / 60, coloured by its amplitude a_k(n) (m/s², log colour scale); the
natural frequencies f_r are horizontal lines; a resonance is where a line crosses one.
"""
from __future__ import annotations

import numpy as np

from gear_twin.core.dynamics import DOF_NAMES
from gear_twin.report.figures import legend_below, pyplot

#: colour map of the amplitudes (Campbell, heat maps)
CMAP = "viridis"
#: amplitudes below this fraction of the largest are floored on the log colour scale
LOG_FLOOR = 1e-4
#: fixed margins (figure fractions) instead of tight_layout, which draws the figure a
#: second time: with a legend below / without one
MARGINS = {"left": 0.09, "right": 0.97, "top": 0.93, "bottom": 0.24}
MARGINS_NO_LEGEND = {"left": 0.09, "right": 0.97, "top": 0.91, "bottom": 0.12}


def modes_figure(m, title: str = "", share: float = 0.1):
    """Left: natural frequencies (x) with the mesh strain-energy share (bar height).
    Right: the shapes of the modes with more than ``share`` of it in the mesh, as the
    share of the modal kinetic energy per DOF (φ_i² m_i, sums to 1 per mode)."""
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.4),
                                  gridspec_kw={"width_ratios": [1.25, 1]})
    f, e = m.frequencies_Hz, m.mesh_energy_share
    ax.bar(f, e, width=0.012 * f.max(), color="C0")
    for r, (fi, ei, dof) in enumerate(zip(f, e, m.dominant_dof())):
        ax.annotate(f"{r + 1}: {dof}", (fi, ei), textcoords="offset points",
                    xytext=(0, 3), ha="center", fontsize=7, rotation=90)
    ax.set_xlabel("natural frequency (Hz)")
    ax.set_ylabel("mesh share of the modal strain energy")
    ax.set_ylim(0, 1.15)
    ax.set_title(title or f"Modes at k̄_m = {m.mesh_stiffness_N_per_m:.3e} N/m",
                 fontsize=10)
    kin = m.shapes ** 2 * m.mass_diagonal[None, :]
    kin = kin / kin.sum(axis=1, keepdims=True)
    sel = m.mesh_modes(share)
    x = np.arange(kin.shape[1])
    w = 0.8 / max(1, sel.size)
    for j, r in enumerate(sel):
        ax2.bar(x + (j - (sel.size - 1) / 2) * w, kin[r], width=w,
                label=f"mode {r + 1}, {f[r]:.0f} Hz (mesh {e[r]:.0%})")
    ax2.set_xticks(x, [n.replace("th", "θ") for n in DOF_NAMES], fontsize=7)
    ax2.set_ylabel("share of the modal kinetic energy")
    ax2.set_title("Shapes of the mesh modes", fontsize=10)
    ax2.legend(fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.91, bottom=0.12, wspace=0.22)
    return fig


def runup_figure(runups: dict, title: str = ""):
    """X (Eq. 35) against pinion speed, one curve per label (load / modification)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 5.4))
    for label, ru in runups.items():
        ax.plot(ru.speeds_rpm, ru.rms_accel, lw=1.2, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("RMS acceleration along the LOA X (m/s²)")
    ax.set_title(title or "Run-up", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    legend_below(ax, ncol=4, fontsize=7)
    fig.subplots_adjust(**MARGINS)
    return fig


def campbell_figure(ru, title: str = "", max_frequency_Hz: float | None = None):
    """Campbell / waterfall chart of one run-up (module docstring)."""
    plt = pyplot()
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm
    fig, ax = plt.subplots(figsize=(9.5, 6.0))
    amps = np.asarray(ru.order_amplitudes)
    top = float(amps.max()) if amps.size and amps.max() > 0 else 1.0
    norm = LogNorm(vmin=top * LOG_FLOOR, vmax=top)
    n = ru.speeds_rpm
    fmesh = ru.mesh_frequency_Hz
    for j, k in enumerate(ru.orders):
        pts = np.column_stack([n, k * fmesh])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        a = np.clip(0.5 * (amps[:-1, j] + amps[1:, j]), top * LOG_FLOOR, None)
        lc = LineCollection(segs, cmap=CMAP, norm=norm, linewidths=3.0)
        lc.set_array(a)
        ax.add_collection(lc)
        ax.annotate(f"{k}×mesh", (n[-1], k * fmesh[-1]), fontsize=7,
                    xytext=(2, 0), textcoords="offset points", va="center")
    fmax = max_frequency_Hz or float(max(ru.orders) * fmesh.max())
    for fr in ru.natural_frequencies_Hz:
        if fr <= fmax:
            ax.axhline(fr, color="red", lw=0.7, ls="--", alpha=0.8)
    ax.plot([], [], color="red", lw=0.7, ls="--", label="natural frequencies (k̄_m)")
    ax.set_xlim(n.min(), n.max() * 1.06)
    ax.set_ylim(0, fmax)
    cb = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=CMAP), ax=ax)
    cb.set_label("order amplitude 2|A_k| (m/s²)")
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(title or f"Campbell chart at {ru.torque_Nm:g} N m", fontsize=10)
    legend_below(ax, fontsize=7)
    fig.subplots_adjust(**MARGINS)
    return fig


def duty_histogram_figure(dmap, title: str = ""):
    """The drive-time share per torque x speed bin."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.5, 5.0))
    h = np.where(dmap.histogram > 0, dmap.histogram, np.nan)
    pcm = ax.pcolormesh(dmap.speed_edges_rpm, dmap.torque_edges_Nm, h, cmap=CMAP)
    fig.colorbar(pcm, ax=ax).set_label("share of the drive time")
    T = [c[0] for c in dmap.conditions]
    s = [c[1] for c in dmap.conditions]
    ax.plot(s, T, "o", ms=3, color="white", mec="black", mew=0.4,
            label=f"working conditions of Eq. 34 ({len(T)}, {dmap.kept_share:.1%} of "
                  f"the drive time)")
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("pinion torque (N m)")
    ax.set_title(title or "Duty-cycle histogram", fontsize=10)
    legend_below(ax, fontsize=7)
    fig.subplots_adjust(**MARGINS)
    return fig


def x_heatmap_figure(xmap, dmap=None, title: str = ""):
    """X of one design over the torque x speed plane (log colour); the duty cycle's
    kept conditions on top, marker area proportional to their weight."""
    plt = pyplot()
    from matplotlib.colors import LogNorm
    fig, ax = plt.subplots(figsize=(8.5, 5.0))
    X = np.asarray(xmap.rms)
    top = float(np.nanmax(X))
    norm = LogNorm(vmin=max(float(np.nanmin(X)), top * LOG_FLOOR), vmax=top)
    pcm = ax.pcolormesh(xmap.speeds_rpm, xmap.torques_Nm, X, cmap=CMAP, norm=norm,
                        shading="nearest")
    fig.colorbar(pcm, ax=ax).set_label("RMS acceleration X (m/s²)")
    if dmap is not None:
        w = np.array([c[2] for c in dmap.conditions])
        ax.scatter([c[1] for c in dmap.conditions], [c[0] for c in dmap.conditions],
                   s=400 * w / w.max(), facecolor="none", edgecolor="white", lw=0.8,
                   label="duty-cycle conditions (area ∝ weight)")
        legend_below(ax, fontsize=7)
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("pinion torque (N m)")
    ax.set_title(title or "X over the torque × speed plane", fontsize=10)
    fig.subplots_adjust(**(MARGINS if dmap is not None else MARGINS_NO_LEGEND))
    return fig
