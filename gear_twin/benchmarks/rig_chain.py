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

Run (discovery on loopback only)::

    scripts/in-loopback-netns .venv/bin/python -m gear_twin.benchmarks.rig_chain --duration 20
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gear_twin.benchmarks.rig_bridge import COUNTS, _cpu_s, _env, _free_port
from gear_twin.benchmarks.rig_consumers import check_network_env
from gear_twin.io.bag.blocks import read_grating_blocks
from gear_twin.io import topics as T
from gear_twin.units import US

RATES_HZ = (10000, 20000, 50000)
#: quiet time after the last estimated sample before a case ends (s)
QUIET_S = 3.0


def _case(rate: int, duration_s: float, tmp: Path) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.recorder import Recorder
    from gear_twin.nodes.spin import make_executor

    ctx = Context()
    rclpy.init(context=ctx)
    bag = tmp / f'chain_{rate}'
    est = LteEstimatorNode(context=ctx, parameter_overrides=[
        Parameter('summary_period_s', value=0.0)])
    rec = Recorder(context=ctx, parameter_overrides=[
        Parameter('output', value=str(bag)),
        Parameter('topics', value=[T.GRATINGS_BLOCK, T.LTE_BLOCK])])
    ex = make_executor(ctx)
    ex.add_node(est)
    ex.add_node(rec)
    port = _free_port()
    bridge = subprocess.Popen(
        [sys.executable, '-m', 'gear_twin.nodes.grating_bridge', '--ros-args',
         '-p', f'port:={port}', '-p', 'angle_unit:=counts',
         '-p', f'counts_per_rev:={float(COUNTS)}', '-p', f'sample_period_s:={1.0 / rate}',
         '-p', 'reconnect_s:=0.05', '-p', 'publish_samples:=false',
         '-p', 'block_samples:=500'],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    daq = None
    try:
        end = time.monotonic() + 60
        while est.count_publishers(T.relative(T.GRATINGS_BLOCK)) < 1 and \
                time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        for _ in range(40):                       # let the subscriptions adapt
            ex.spin_once(timeout_sec=0.025)
        daq = subprocess.Popen(
            [sys.executable, '-m', 'gear_twin.examples.fake_daq', '--port', str(port),
             '--rate-hz', str(rate), '--duration-s', str(duration_s), '--unit', 'counts',
             '--seq'], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while est.estimator.accepted == 0 and daq.poll() is None:
            ex.spin_once(timeout_sec=0.01)
        b0, c0, w0 = _cpu_s(bridge.pid), time.process_time(), time.monotonic()
        last, since = -1, time.monotonic()
        while daq.poll() is None or time.monotonic() - since < QUIET_S:
            ex.spin_once(timeout_sec=0.01)
            if est.estimator.accepted != last:
                last, since = est.estimator.accepted, time.monotonic()
        cpu = (_cpu_s(bridge.pid) - b0) + (time.process_time() - c0)
        wall = since - w0
        estimated = int(est.estimator.accepted)
        rec.close()
    finally:
        if daq is not None and daq.poll() is None:
            daq.kill()
        bridge.send_signal(2)
        try:
            log, _ = bridge.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            bridge.kill()
            log, _ = bridge.communicate(timeout=10)
        for n in (est, rec):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    final = re.search(r'published (\d+) samples', log or '')
    published = int(final.group(1)) if final else -1
    _t, _p, _g, seq = read_grating_blocks(bag, ('pinion', 'gear'))
    recorded = int(_t.size)
    in_order = bool(seq is not None and np.all(np.diff(seq) > 0))
    sent = int(round(duration_s * rate))
    return {'sent': sent, 'published': published, 'estimated': estimated,
            'recorded': recorded, 'recorded_in_order': in_order,
            'lost': sent - min(published, estimated, recorded),
            'cpu_us_per_sample': cpu / max(1, sent) / US, 'cores': cpu / max(wall, 1e-9),
            'wall_s': wall}


def run(repeats: int = 1, duration_s: float = 60.0, rates=RATES_HZ) -> dict:
    """Every rate once, ``duration_s`` each (module docstring; ``repeats`` is not used:
    one long run per rate is the measurement); keys ``chain_<k>khz_<figure>``."""
    del repeats
    out: dict = {'chain_duration_s': float(duration_s),
                 'load_average_before': os.getloadavg()[0]}
    tmp = Path(tempfile.mkdtemp(prefix='gear_twin_bench_chain_'))
    for rate in rates:
        for k, v in _case(int(rate), float(duration_s), tmp).items():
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
