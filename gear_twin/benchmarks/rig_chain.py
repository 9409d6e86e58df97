"""The whole rig path at real rates: stand-in DAQ → ``grating_bridge`` → estimator + recorder.

For each rate (10, 20, 50 kHz by default) the stand-in DAQ (``gear_twin.examples.fake_daq``
with its sequence column, RPN 886 counts, its own process) streams ``duration_s`` of lines
over TCP on loopback to a ``grating_bridge`` process publishing the block topic only
(``rig/gratings/block``, :mod:`gear_twin.io.sample_block`); the ``lte_estimator`` and the
``recorder`` (recording the block topic and ``rig/lte/block``) run in this process on one
executor. Reported per rate:

* ``sent`` lines, ``published`` samples (the bridge's last log line), ``estimated`` (the
  estimator's accepted samples), ``recorded`` (samples in the bag's blocks, read back with
  :func:`gear_twin.io.bag.blocks.read_grating_blocks`), ``recorded_in_order`` (the DAQ's
  sequence numbers strictly increasing in the bag) and ``lost`` = sent − min(published,
  estimated, recorded);
* ``cpu_us_per_sample`` — bridge process CPU (``/proc``) + this process's CPU, per sample
  sent; ``cores`` — the same CPU over the wall time of the stream (target: ≤ 1 core at
  50 kHz on the 2-core machine).

The graph side is :func:`gear_twin.nodes.bench_consumers.chain_case`. Run (discovery on
loopback only)::

    scripts/in-loopback-netns .venv/bin/python -m gear_twin.benchmarks.rig_chain --duration 20
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from gear_twin.core.rig import check_network_env
from gear_twin.nodes import chain_case

RATES_HZ = (10000, 20000, 50000)
#: quiet time after the last estimated sample before a case ends (s)
QUIET_S = 3.0


def run(repeats: int = 1, duration_s: float = 60.0, rates=RATES_HZ) -> dict:
    """Every rate once, ``duration_s`` each (module docstring; ``repeats`` is not used:
    one long run per rate is the measurement); keys ``chain_<k>khz_<figure>``."""
    del repeats
    out: dict = {'chain_duration_s': float(duration_s),
                 'load_average_before': os.getloadavg()[0]}
    tmp = Path(tempfile.mkdtemp(prefix='gear_twin_bench_chain_'))
    for rate in rates:
        for k, v in chain_case(int(rate), float(duration_s), tmp, QUIET_S).items():
            out[f'chain_{int(rate) // 1000}khz_{k}'] = v
    out['load_average_after'] = os.getloadavg()[0]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='python -m gear_twin.benchmarks.rig_chain',
                                description=__doc__.splitlines()[0])
    p.add_argument('--duration', type=float, default=60.0, help='seconds per rate')
    p.add_argument('--rates', default=','.join(str(r) for r in RATES_HZ),
                   help='comma-separated rates (Hz)')
    args = p.parse_args(argv)
    check_network_env()
    rates = [int(float(r)) for r in args.rates.split(',') if r.strip()]
    json.dump(run(1, args.duration, rates), sys.stdout, indent=2)
    sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
