"""Example: a custom sweep on the ROS 2 twin from a Python script, read back from the bag.

Starts the twin graph (:func:`gear_twin.nodes.rig.run_scenario`: motor, dynamics,
estimator, optimizer and recorder in this process, real DDS on loopback), sweeps
loads × speeds × modifications, then opens the recorded rosbag2/MCAP bag with
:func:`gear_twin.io.bag.reader.read_bag` and

* takes the rows the optimizer published on ``/optimizer/status``, and
* recomputes every row's RMS acceleration from the recorded ``/rig/loa_accel`` stream over
  the row's window (the samples the twin really produced), next to the core's
  harmonic-balance value.

Run it with the project's venv (``make setup`` builds ``.venv``; another interpreter
lacks the dependencies and gets one line saying so) and inside the loopback-only network
namespace (the network rule: discovery on loopback only)::

    make setup
    scripts/in-loopback-netns .venv/bin/python -m gear_twin.examples.custom_sweep \\
        --out bags/custom --loads 150,300 --speeds-rpm 3000,5000 \\
        --modification 0.00745,0.00254 --modification 0.0,0.0 --steady

``--steady`` starts every operating point at its periodic state (no transient to wait
for); without it the twin integrates the transient after each change and the optimizer
waits for the periodic state.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any
from collections.abc import Sequence

from gear_twin.examples.venv_hint import exit_missing

try:
    import numpy as np

    from gear_twin.io.bag import read_bag
except ModuleNotFoundError as _missing:   # another interpreter than the project's venv
    if __name__ != "__main__" or (_missing.name or "").startswith("gear_twin"):
        raise
    exit_missing(_missing, "custom_sweep")


def custom_sweep(out: str | Path, loads: Sequence[float], speeds_rpm: Sequence[float],
                 modifications: Sequence[tuple[float, float]], *, steady: bool = True,
                 collect_periods: int = 5, config: str | None = None,
                 overwrite: bool = False, progress=None) -> list[dict[str, Any]]:
    """Run the sweep, read the bag, return one dict per row (SI units):
    ``a``, ``b``, ``torque_Nm``, ``speed_rpm``, ``rms_bag_m_s2`` (recomputed from the
    recorded acceleration), ``rms_row_m_s2`` (the optimizer's row), ``rms_core_m_s2``
    (harmonic balance), ``samples``, ``lte_ptp_per_mesh_arcsec``."""

    from gear_twin.nodes import run_scenario

    res = run_scenario('sweep', out=out, config=config, overwrite=overwrite,
                       loads=list(loads), speeds_rpm=list(speeds_rpm), schemes=[],
                       modifications=list(modifications), collect_periods=collect_periods,
                       settle_periods=1 if steady else None,
                       params={'gear_dynamics': {'transient': not steady}},
                       progress=progress)
    if not res.ok:
        raise RuntimeError(f'the sweep failed: {res.error or res.rows}')

    data = read_bag(res.bag, topics=['/optimizer/status', '/rig/loa_accel'])
    rows = data['/optimizer/status'].statuses('optimizer: row')
    acc = data['/rig/loa_accel']
    t = acc.stamp
    a = acc.field('linear')[:, 0]
    out_rows = []
    for r in rows:
        v = r['values']
        start, end = float(v['window_start_s']), float(v['window_end_s'])
        eps = 2e-9                      # stamps are the step times rounded to 1 ns
        sel = (t > start + eps) & (t <= end + eps)
        out_rows.append({
            'a': float(v['modification_a']), 'b': float(v['modification_b']),
            'torque_Nm': float(v['torque_Nm']), 'speed_rpm': float(v['speed_rpm']),
            'rms_bag_m_s2': float(np.sqrt(np.mean(a[sel] ** 2))) if sel.any() else math.nan,
            'rms_row_m_s2': float(v['rms_accel_m_s2']),
            'rms_core_m_s2': float(v['rms_accel_hb_m_s2']),
            'samples': int(sel.sum()),
            'lte_ptp_per_mesh_arcsec': float(v.get('lte_ptp_per_mesh_arcsec', 'nan')),
        })
    return out_rows


def _pairs(values):
    out = []
    for v in values:
        a, b = (float(x) for x in v.split(','))
        out.append((a, b))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='python -m gear_twin.examples.custom_sweep',
                                description=__doc__.splitlines()[0])
    p.add_argument('--out', default='bags/custom-sweep', help='bag directory')
    p.add_argument('--overwrite', action='store_true')
    p.add_argument('--loads', default='150,300', help='pinion torques N m, a,b,c')
    p.add_argument('--speeds-rpm', default='3000,5000', help='pinion speeds rpm, a,b')
    p.add_argument('--modification', action='append', default=None, metavar='A,B',
                   help='(a, b) pair, repeatable (default: scheme 4 and unmodified)')
    p.add_argument('--steady', action='store_true',
                   help='start each point at its periodic state (faster)')
    p.add_argument('--config', default=None)
    args = p.parse_args(argv)
    mods = _pairs(args.modification or ['0.00745,0.00254', '0.0,0.0'])
    loads = [float(x) for x in args.loads.split(',')]
    speeds = [float(x) for x in args.speeds_rpm.split(',')]
    rows = custom_sweep(args.out, loads, speeds, mods, steady=args.steady,
                        config=args.config, overwrite=args.overwrite,
                        progress=lambda m: print(m, file=sys.stderr))
    lte = 'LTE ptp"'
    print(f"{'a':>9} {'b':>9} {'load N m':>9} {'rpm':>7} {'RMS bag':>10} {'RMS core':>10} "
          f"{'diff %':>7} {lte:>9}")
    for r in rows:
        print(f"{r['a']:9.5g} {r['b']:9.5g} {r['torque_Nm']:9.1f} {r['speed_rpm']:7.0f} "
              f"{r['rms_bag_m_s2']:10.4g} {r['rms_core_m_s2']:10.4g} "
              f"{100 * (r['rms_bag_m_s2'] / r['rms_core_m_s2'] - 1):7.3f} "
              f"{r['lte_ptp_per_mesh_arcsec']:9.4g}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
