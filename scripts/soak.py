#!/usr/bin/env python3
"""Soak test of the twin: a long simulated-time sweep with the memory measured over time.

    scripts/in-loopback-netns .venv/bin/python scripts/soak.py --sim-minutes 30

Runs the whole graph in one process (:func:`gear_twin.nodes.rig.run_scenario`, the
``sweep`` scenario: ``--loads`` x one speed x one scheme, recorded) long enough to cover
``--sim-minutes`` of simulated time, and samples the resident set size (RSS) of the process
every ``--every`` wall seconds. Prints one JSON object: the rows, the RSS samples (wall s,
MB, rows done), the growth after the first step (warm-up: TVMS, caches, DDS buffers) and
whether it is flat (growth <= ``--max-growth-mb``), published vs recorded counts, rates.
Exit status 0 if the sweep completed, nothing was lost and memory stayed flat.

It only runs inside a loopback-only network namespace (DDS must not leave the machine:
DESIGN.md section 8); ``scripts/in-loopback-netns`` provides one.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def run(sim_s: float = 1800.0, *, loads=(100, 150, 200, 250, 300, 350, 400),
        speed_rpm: float = 14.0, scheme: str = "scheme4", steps_per_mesh: int = 48,
        every_s: float = 1.0, out: str | None = None, max_growth_mb: float = 20.0,
        timeout_s: float = 3600.0, progress=None) -> dict:
    """The soak run; returns the result dict (see the module docstring)."""
    from gear_twin.nodes.rig import run_scenario

    t_mesh = 60.0 / (speed_rpm * 22)
    settle = 20
    per_step = sim_s / len(loads)
    collect = max(1, int(math.ceil(per_step / t_mesh)) - settle)
    out = out or tempfile.mkdtemp(prefix="gear-twin-soak-") + "/bag"
    samples: list[tuple[float, float, int]] = []
    rows_done = [0]
    stop = threading.Event()
    t0 = time.monotonic()

    def sampler():
        while not stop.is_set():
            samples.append((time.monotonic() - t0, rss_mb(), rows_done[0]))
            stop.wait(every_s)

    def on_row(line: str) -> None:
        # run_scenario's progress also carries status lines (the claimed ROS domain)
        # before the first row: only row lines (``row_line``: "... N m ... rpm") count
        if " N m " not in line:
            if progress:
                progress(f"soak: {line.strip()}")
            return
        rows_done[0] += 1
        if progress:
            progress(f"soak: row {rows_done[0]}/{len(loads)} at "
                     f"{time.monotonic() - t0:.0f} s, RSS {rss_mb():.0f} MB: {line.strip()}")

    th = threading.Thread(target=sampler, daemon=True)
    th.start()
    try:
        res = run_scenario("sweep", out=out, loads=list(loads), speeds_rpm=[speed_rpm],
                           schemes=[scheme], steps_per_mesh=steps_per_mesh,
                           collect_periods=collect, settle_periods=settle,
                           timeout_s=timeout_s, progress=on_row)
    finally:
        stop.set()
        th.join(5)
    samples.append((time.monotonic() - t0, rss_mb(), rows_done[0]))
    after_first = [m for _t, m, r in samples if r >= 1] or [m for _t, m, _r in samples]
    growth = max(after_first) - after_first[0]
    bag = Path(res.bag)
    return {
        "ok": res.ok, "error": res.error, "sim_s": res.sim_s, "wall_s": res.wall_s,
        "real_time_factor": res.real_time_factor, "steps_per_mesh": steps_per_mesh,
        "speed_rpm": speed_rpm, "loads_Nm": list(loads), "collect_periods": collect,
        "rows": [{k: r.get(k) for k in ("torque_Nm", "rms_accel_m_s2", "rms_accel_hb_m_s2",
                                        "rms_rel_diff", "periods_collected", "settled",
                                        "lte_ptp_per_mesh_arcsec", "error")}
                 for r in res.rows],
        "published": res.published, "recorded": res.recorded, "lost": res.lost,
        "recorded_messages_per_s": res.recorded_per_s,
        "bag": str(bag), "bag_mb": sum(f.stat().st_size for f in bag.iterdir()) / 2**20,
        "rss_mb": {"start": samples[0][1], "after_first_step": after_first[0],
                   "max": max(m for _t, m, _r in samples), "end": samples[-1][1],
                   "growth_after_first_step": growth},
        "memory_flat": growth <= max_growth_mb, "max_growth_mb": max_growth_mb,
        "rss_samples": [(round(t, 1), round(m, 1), r) for t, m, r in samples],
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim-minutes", type=float, default=30.0)
    p.add_argument("--speed-rpm", type=float, default=14.0)
    p.add_argument("--steps-per-mesh", type=int, default=48)
    p.add_argument("--every", type=float, default=1.0, help="RSS sample period (wall s)")
    p.add_argument("--max-growth-mb", type=float, default=20.0)
    p.add_argument("--out", default=None, help="bag directory (default: a temp folder)")
    p.add_argument("--json-out", default=None, help="also write the result here")
    a = p.parse_args(argv)
    ifaces = sorted(n for _i, n in socket.if_nameindex())
    if ifaces != ["lo"]:
        sys.stderr.write(f"soak: refusing to start DDS outside a loopback-only network "
                         f"namespace (interfaces: {', '.join(ifaces)}); run it with "
                         f"scripts/in-loopback-netns\n")
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    res = run(a.sim_minutes * 60.0, speed_rpm=a.speed_rpm, steps_per_mesh=a.steps_per_mesh,
              every_s=a.every, out=a.out, max_growth_mb=a.max_growth_mb,
              progress=lambda m: (sys.stderr.write(m + "\n"), sys.stderr.flush()))
    text = json.dumps(res, indent=2, default=str)
    print(text)
    if a.json_out:
        Path(a.json_out).write_text(text)
    return 0 if res["ok"] and not res["lost"] and res["memory_flat"] else 1


if __name__ == "__main__":
    sys.exit(main())
