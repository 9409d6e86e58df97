"""Section 16, run-ups (no counterpart in the paper): X (Eq. 35) against the pinion speed
from 500 to 16 000 rpm (300 speeds; 60 in quick mode) at the working loads for the
unmodified pair and the full-range design, and the Campbell chart (mesh orders 1-8
against speed, colour = amplitude, natural frequencies marked) of each at 250 N·m
(:mod:`gear_twin.core.dynamics.runup`). Quick mode draws the Campbell chart of the
full-range design only."""
from __future__ import annotations

import time

from gear_twin.core.dynamics import run_up_map, speed_grid
from gear_twin.report.html import figure_html, html_table
from gear_twin.report.map_figures import campbell_figure, runup_figure
from gear_twin.report.sections.modes import MODES_TORQUE_NM, full_range_design

#: speeds of the run-up: quick mode, full report
QUICK_SPEEDS = 60
FULL_SPEEDS = 300
#: loads of quick mode (N·m)
QUICK_LOADS = (100.0, 250.0, 400.0)


def add_section(b) -> None:
    """Run-up curves per design, Campbell charts, and the peak table."""
    names = ["unmodified", full_range_design(b)]
    loads = list(QUICK_LOADS) if b.quick else sorted(set(b.cfg.operating.loads)
                                                       | {MODES_TORQUE_NM})
    speeds = speed_grid(500.0, 16000.0, QUICK_SPEEDS if b.quick else FULL_SPEEDS)
    t0 = time.perf_counter()
    grid = run_up_map(b.ctx, [b.pair.modification(b.schemes[n]) for n in names], loads,
                      speeds)
    dt = time.perf_counter() - t0
    body, rows, numbers = "", [], {}
    for n, row in zip(names, grid):
        label = b.schemes[n].label
        f = b.save(runup_figure({f"{ru.torque_Nm:g} N·m": ru for ru in row},
                                f"Run-up, {label}"), f"runup_{n}")
        ru = row[loads.index(MODES_TORQUE_NM)] if MODES_TORQUE_NM in loads else row[-1]
        body += figure_html(f, f"{label}: X against pinion speed at each load.")
        if not b.quick or n != "unmodified":
            c = b.save(campbell_figure(ru, f"Campbell chart, {label}, {ru.torque_Nm:g} N·m"),
                       f"campbell_{n}")
            body += figure_html(c, f"{label}: amplitudes of mesh orders 1-8 (colour, log) "
                                   f"on the lines f = k z1 n/60; dashed: natural "
                                   f"frequencies at the mean TVMS of {ru.torque_Nm:g} N·m.")
        for r in row:
            p = r.peak()
            rows.append([label, r.torque_Nm, p["rms_accel_m_s2"], p["speed_rpm"],
                         p["dominant_order"], p["order_frequency_Hz"],
                         p["nearest_natural_frequency_Hz"]])
        numbers[n] = [r.to_dict() for r in row]
    b.numbers["run_up"] = {"elapsed_s": dt, "speeds": len(speeds), "run_ups": numbers}
    b.add("runup", "16. Run-ups and Campbell charts",
          f"<p>{len(names)} designs × {len(loads)} loads × {len(speeds)} speeds in "
          f"{dt:.2f} s (TVMS once per load, receptance once per speed).</p>" + body +
          html_table(["design", "torque (N·m)", "peak X (m/s²)", "at (rpm)",
                      "largest mesh order there", "its frequency (Hz)",
                      "nearest natural frequency (Hz)"], rows, 4))
