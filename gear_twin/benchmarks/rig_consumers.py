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

Numbers on a shared 2-core machine vary with its load; the load average is printed.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gear_twin.core.rig.scenario import check_network_env
from gear_twin.io import sample_block
from gear_twin.io import topics as T
from gear_twin.units import US

RATES_HZ = (10_000, 20_000, 50_000)
PATHS = ('sample', 'block')
#: samples per block (20 ms) at rate r
BLOCK_S = 0.02
#: seconds without a new sample after the child ended before the counts are read
QUIET_S = 1.0


def _publish(mode: str, rate: float, duration_s: float) -> int:
    """The child: publish the stream, print {"sent": n} (JSON) on stdout."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from gear_twin.nodes.qos import to_stamp

    rclpy.init()
    node = rclpy.create_node('bench_daq')
    if mode == 'block':
        pub = node.create_publisher(JointState, T.relative(T.GRATINGS_BLOCK),
                                    QoSProfile(depth=100))
    else:
        pub = node.create_publisher(JointState, T.relative(T.GRATINGS),
                                    QoSProfile(depth=5,
                                               reliability=ReliabilityPolicy.BEST_EFFORT))
    end = time.monotonic() + 20.0
    while pub.get_subscription_count() < 2 and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(1.0)                     # let the consumers adapt to the offer
    omega = 2 * math.pi * 25.0          # 1500 rpm of the pinion
    n_total = int(rate * duration_s)
    per = max(1, int(round(rate * BLOCK_S)))
    sent = 0
    t0 = time.monotonic()
    msg = JointState(name=['pinion', 'gear'])
    while sent < n_total:
        due = min(n_total, int((time.monotonic() - t0) * rate) + 1)
        if mode == 'block':
            if due - sent < per and due < n_total:
                time.sleep(BLOCK_S / 4)
                continue
            k = np.arange(sent, min(sent + per, n_total))
            t = 1.0 + k / rate
            p1 = omega * (t - 1.0)
            q = np.column_stack([p1, p1 * 22 / 59])
            stamp, msg.position, msg.velocity, msg.effort = sample_block.pack(t, q, k)
            msg.header.stamp = to_stamp(int(round(stamp * 1e9)))
            pub.publish(msg)
            sent += k.size
            continue
        if due <= sent:
            time.sleep(0.0005)
            continue
        while sent < due:
            t = 1.0 + sent / rate
            p1 = omega * (t - 1.0)
            msg.position = [p1, p1 * 22 / 59]
            msg.header.stamp = to_stamp(int(round(t * 1e9)))
            pub.publish(msg)
            sent += 1
    time.sleep(0.5)
    sys.stdout.write(json.dumps({'sent': sent, 'wall_s': time.monotonic() - t0}) + '\n')
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _one(mode: str, rate: float, duration_s: float, tmp: Path) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.recorder import Recorder
    from gear_twin.nodes.spin import make_executor

    topic = T.GRATINGS_BLOCK if mode == 'block' else T.GRATINGS
    lte = T.LTE_BLOCK if mode == 'block' else T.LTE
    ctx = Context()
    rclpy.init(context=ctx)
    bag = tmp / f'{mode}_{int(rate)}'
    est = LteEstimatorNode(context=ctx, parameter_overrides=[
        Parameter('summary_period_s', value=0.0)])
    rec = Recorder(context=ctx, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('topics', value=[topic, lte])])
    ex = make_executor(ctx)
    ex.add_node(est)
    ex.add_node(rec)
    child = subprocess.Popen([sys.executable, '-m', 'gear_twin.benchmarks.rig_consumers',
                              '--publish', mode, str(rate), str(duration_s)],
                             stdout=subprocess.PIPE, text=True)
    try:
        while est.received == 0 and child.poll() is None:
            ex.spin_once(timeout_sec=0.01)
        cpu0, wall0 = time.process_time(), time.monotonic()
        last, since = -1, time.monotonic()
        while child.poll() is None or time.monotonic() - since < QUIET_S:
            ex.spin_once(timeout_sec=0.01)
            if est.received != last:
                last, since = est.received, time.monotonic()
        cpu, wall = time.process_time() - cpu0, since - wall0
        out, _ = child.communicate(timeout=30)
        sent = json.loads(out.strip().splitlines()[-1])['sent']
        estimated = est.estimator.accepted
        per = max(1, int(round(rate * BLOCK_S)))
        recorded = rec.counts[topic] * (per if mode == 'block' else 1)
        rec.close()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(5)
        for n in (est, rec):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {'sent': sent, 'estimated': estimated, 'recorded_approx': recorded,
            'lost': sent - min(estimated, recorded),
            'consumer_cpu_us_per_sample': cpu / max(1, estimated) / US,
            'consumer_cores': cpu / max(wall, 1e-9)}


def run(repeats: int = 3, duration_s: float = 5.0) -> dict:
    """Every (path, rate) once, ``duration_s`` each (``repeats`` is not used: one long
    run per figure is the measurement)."""
    del repeats
    out: dict = {'load_average_before': os.getloadavg()[0], 'duration_s': duration_s}
    tmp = Path(tempfile.mkdtemp(prefix='gear_twin_bench_consumers_'))
    for rate in RATES_HZ:
        for mode in PATHS:
            r = _one(mode, rate, duration_s, tmp)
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
    p.add_argument('--publish', nargs=3, metavar=('MODE', 'RATE', 'DURATION'),
                   help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.publish:
        mode, rate, dur = args.publish
        return _publish(mode, float(rate), float(dur))
    check_network_env()
    json.dump(run(duration_s=args.duration), sys.stdout, indent=2)
    sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
