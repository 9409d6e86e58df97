"""Benchmark of the rig's consumers: ``lte_estimator`` + ``recorder`` on a grating stream
at 10, 20 and 50 kHz, per-sample messages (``/rig/gratings``) vs blocks
(``/rig/gratings/block``, 20 ms per block: :mod:`gear_twin.io.sample_block`).

A stand-in DAQ in a child process publishes the stream paced in wall time (best effort,
keep last 5 — what ``grating_bridge`` offers — for per-sample messages; reliable, depth
100 for blocks) for ``duration_s``; the estimator (``publish_lte`` on) and the recorder
(the grating topic and the estimator's δ topic, into a temporary bag) run in this
process on one executor. Figures per (path, rate), all from one run:

* ``sent`` — samples the child published (a Python publisher cannot pace 50 kHz one
  message at a time: then fewer than ``rate × duration_s``), ``estimated``, ``recorded``
  (samples in the bag), ``lost`` = sent − min(estimated, recorded);
* ``consumer_cpu_us_per_sample`` — CPU time of this process (all its threads: executor
  and DDS) per estimated sample, and ``consumer_cores`` = CPU time / wall time;
* ``block_vs_sample_cpu_ratio_<rate>`` — per-sample CPU of the per-sample path over
  that of the block path, at the same rate in the same run.

Run (loopback network namespace; `gear-twin bench --only rig` runs it too)::

    scripts/in-loopback-netns .venv/bin/python -m gear_twin.benchmarks.rig_consumers

Numbers on a shared 2-core machine vary with its load; the load average is printed. The
graph side (the child publisher, the consumer nodes) is :mod:`gear_twin.nodes.bench_consumers`.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from gear_twin.core.rig import check_network_env
from gear_twin.nodes import consumers_case

RATES_HZ = (10_000, 20_000, 50_000)
PATHS = ('sample', 'block')
#: seconds without a new sample after the child ended before the counts are read
QUIET_S = 1.0


def run(repeats: int = 3, duration_s: float = 5.0) -> dict:
    """Every (path, rate) once, ``duration_s`` each (``repeats`` is not used: one long
    run per figure is the measurement)."""
    del repeats
    out: dict = {'load_average_before': os.getloadavg()[0], 'duration_s': duration_s}
    tmp = Path(tempfile.mkdtemp(prefix='gear_twin_bench_consumers_'))
    for rate in RATES_HZ:
        for mode in PATHS:
            r = consumers_case(mode, rate, duration_s, tmp, QUIET_S)
            for k, v in r.items():
                out[f'{mode}_{rate // 1000}k_{k}'] = v
        out[f'block_vs_sample_cpu_ratio_{rate // 1000}k'] = \
            out[f'sample_{rate // 1000}k_consumer_cpu_us_per_sample'] / \
            out[f'block_{rate // 1000}k_consumer_cpu_us_per_sample']
    out['load_average_after'] = os.getloadavg()[0]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m gear_twin.benchmarks.rig_consumers',
                                description=__doc__.splitlines()[0])
    p.add_argument('--duration', type=float, default=5.0, help='seconds per figure')
    args = p.parse_args(argv)
    check_network_env()
    json.dump(run(duration_s=args.duration), sys.stdout, indent=2)
    sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
