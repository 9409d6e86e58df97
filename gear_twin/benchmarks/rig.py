"""Benchmarks of the ROS 2 twin (needs rclpy and a loopback-only network namespace).

* ``lte_real_time_factor`` — simulated seconds per wall second of the LTE experiment
  scenario (100 N·m, 14 rpm, scheme 1, one gear revolution, gratings on, everything
  recorded), median over ``repeats`` runs; start-up (imports, LTCA of the scheme, DDS
  discovery) excluded and reported separately.
* ``sweep_recorded_msgs_per_s`` — messages recorded per wall second during the sweep
  scenario (7 loads × 4 schemes + unmodified at 5000 rpm, with the physical transient and
  the optimizer waiting for the periodic state), with ``sweep_lost`` the number of
  published messages missing from the bag (must be 0) and ``sweep_grating_samples_per_s``
  the simulation steps (one grating sample each) recorded per second; the ``sustained``
  figures leave out the wall time gear_dynamics spends rebuilding the TVMS and the
  transition matrices at each of the 35 operating points (``sweep_model_building_s``).

* ``bridge_*`` — ``grating_bridge`` alone at 10, 20 and 50 kHz, block path and per-sample
  path, ``bridge_duration_s`` each (60 s by default; ``gear-twin bench --only rig
  --rig-duration-s 10`` for a shorter run): lines sent / parsed / published, CPU per line
  and the per-sample / block CPU ratio (:mod:`gear_twin.benchmarks.rig_bridge`).

Run (the network rule: discovery on loopback only)::

    scripts/in-loopback-netns .venv/bin/python -m gear_twin.benchmarks.rig [--repeats 3]
    scripts/in-loopback-netns .venv/bin/python -m gear_twin.benchmarks.rig --bridge-only \
        --bridge-duration-s 10

Numbers on a shared 2-core machine vary with its load; the command prints the load
average next to them.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from gear_twin.benchmarks import rig_bridge
from gear_twin.core.rig import check_network_env
from gear_twin.io import topics as T


def run(repeats: int = 3, duration_s: float = 60.0, bridge_only: bool = False) -> dict:
    from gear_twin.nodes import run_scenario

    out: dict = {'load_average_before': os.getloadavg()[0]}
    out.update(rig_bridge.run(duration_s))
    if bridge_only:
        out['load_average_after'] = os.getloadavg()[0]
        return out
    tmp = Path(tempfile.mkdtemp(prefix='gear_twin_bench_'))
    rtf, startup, wall = [], [], []
    for i in range(max(1, int(repeats))):
        res = run_scenario('lte-experiment', out=tmp / f'lte{i}', lte_revolutions=1.0,
                           timeout_s=300)
        if not res.ok:
            raise RuntimeError(f'LTE scenario failed: {res.error}')
        rtf.append(res.real_time_factor)
        startup.append(res.timings['startup_s'])
        wall.append(res.timings['run_s'])
        out['lte_sim_s'] = res.sim_s
        out['lte_ptp_per_mesh_arcsec'] = res.lte['lte_ptp_per_mesh_arcsec']
        out['ltca_ptp_arcsec'] = res.lte['ltca_ptp_arcsec']
        out['lte_lost'] = sum(res.lost.values())
    out['lte_real_time_factor'] = statistics.median(rtf)
    out['lte_real_time_factor_min'] = min(rtf)
    out['lte_run_wall_s'] = statistics.median(wall)
    out['lte_startup_s'] = statistics.median(startup)

    t0 = time.monotonic()
    res = run_scenario('sweep', out=tmp / 'sweep', timeout_s=1800)
    if not res.ok:
        raise RuntimeError(f'sweep scenario failed: {res.error}')
    run_s = res.timings['run_s']
    out['sweep_wall_s'] = time.monotonic() - t0
    out['sweep_run_s'] = run_s
    out['sweep_rows'] = len(res.rows)
    out['sweep_recorded_msgs'] = sum(res.recorded.values())
    out['sweep_recorded_msgs_per_s'] = res.recorded_per_s
    out['sweep_grating_samples_per_s'] = res.recorded.get(T.GRATINGS, 0) / run_s
    build = res.timings.get('model_building_s', 0.0)
    out['sweep_model_building_s'] = build
    out['sweep_sustained_msgs_per_s'] = res.sustained_per_s
    out['sweep_sustained_grating_samples_per_s'] = \
        res.recorded.get(T.GRATINGS, 0) / (run_s - build)
    out['sweep_lost'] = sum(abs(v) for v in res.lost.values())
    out['sweep_worst_rms_rel_diff'] = max(abs(r['rms_rel_diff']) for r in res.rows)
    out['sweep_sim_s'] = res.sim_s
    out['load_average_after'] = os.getloadavg()[0]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m gear_twin.benchmarks.rig',
                                description=__doc__.splitlines()[0])
    p.add_argument('--repeats', type=int, default=3, help='LTE runs (median)')
    p.add_argument('--bridge-duration-s', type=float, default=60.0,
                   help='seconds of stream per bridge case (1..3600)')
    p.add_argument('--bridge-only', action='store_true', help='only the bridge figures')
    args = p.parse_args(argv)
    if not 1.0 <= args.bridge_duration_s <= 3600.0:
        p.error(f'--bridge-duration-s {args.bridge_duration_s}: must be in [1, 3600]')
    check_network_env()
    res = run(args.repeats, args.bridge_duration_s, args.bridge_only)
    json.dump(res, sys.stdout, indent=2)
    sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
