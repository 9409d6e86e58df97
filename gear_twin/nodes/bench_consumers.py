"""The ROS-graph side of the consumer benchmarks: the estimator + recorder on a grating
stream from a publishing child process (:func:`consumers_case`), or behind a real
``grating_bridge`` fed by the stand-in DAQ (:func:`chain_case`).

The benchmarks :mod:`gear_twin.benchmarks.rig_consumers` and
:mod:`gear_twin.benchmarks.rig_chain` choose the cases and report (their docstrings list
the figures); rclpy is used only here (docs/ARCHITECTURE.md).

* :class:`ConsumerGraph` — ``lte_estimator`` (no summaries) and ``recorder`` (the given
  topics into a bag) on one executor of a fresh context;
* :func:`publish_stream` — the child of :func:`consumers_case`: per-sample messages
  (best effort, keep last 5, what ``grating_bridge`` offers) or 20 ms blocks (reliable,
  depth 100), paced in wall time; prints ``{"sent": n, "wall_s": s}``. Run as
  ``python -m gear_twin.nodes.bench_consumers MODE RATE DURATION``.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from gear_twin.io import sample_block, topics as T
from gear_twin.io.bag import read_grating_blocks
from gear_twin.nodes.bench_bridge import (child_env, free_port, process_cpu_s, published_from_log,
                                          start_bridge, start_daq, stop_bridge)
from gear_twin.nodes.lte_estimator import LteEstimatorNode
from gear_twin.nodes.qos import to_stamp
from gear_twin.nodes.recorder import Recorder
from gear_twin.nodes.spin import make_executor
from gear_twin.units import US

#: samples per block (s): 20 ms
BLOCK_S = 0.02


class ConsumerGraph:
    """The estimator and the recorder (``topics`` into ``bag``) on one executor."""

    def __init__(self, bag: Path, topics) -> None:


        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.est = LteEstimatorNode(context=self.ctx, parameter_overrides=[
            Parameter('summary_period_s', value=0.0)])
        self.rec = Recorder(context=self.ctx, parameter_overrides=[
            Parameter('output', value=str(bag)), Parameter('topics', value=list(topics))])
        self.ex = make_executor(self.ctx)
        self.ex.add_node(self.est)
        self.ex.add_node(self.rec)

    def spin_once(self, timeout_s: float) -> None:
        self.ex.spin_once(timeout_sec=timeout_s)

    def spin_until_quiet(self, running, quiet_s: float) -> tuple[float, float, float]:
        """Spin while ``running()`` or until no new estimated sample for ``quiet_s``;
        (process CPU s, wall s from the start to the last new sample, its monotonic
        time) from the first call."""
        cpu0, wall0 = time.process_time(), time.monotonic()
        last, since = -1, time.monotonic()
        while running() or time.monotonic() - since < quiet_s:
            self.ex.spin_once(timeout_sec=0.01)
            if self.est.estimator.accepted != last:
                last, since = self.est.estimator.accepted, time.monotonic()
        return time.process_time() - cpu0, since - wall0, wall0

    def close(self) -> None:
        for n in (self.est, self.rec):
            n.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def publish_stream(mode: str, rate: float, duration_s: float) -> int:
    """The child: publish the stream (module docstring), print {"sent": n} on stdout."""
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


def consumers_case(mode: str, rate: float, duration_s: float, tmp: Path,
                   quiet_s: float = 1.0) -> dict:
    """Estimator + recorder on ``mode`` (``sample`` / ``block``) messages from the child:
    the figures of :mod:`gear_twin.benchmarks.rig_consumers`."""
    topic = T.GRATINGS_BLOCK if mode == 'block' else T.GRATINGS
    lte = T.LTE_BLOCK if mode == 'block' else T.LTE
    g = ConsumerGraph(tmp / f'{mode}_{int(rate)}', (topic, lte))
    child = subprocess.Popen([sys.executable, '-m', 'gear_twin.nodes.bench_consumers',
                              mode, str(rate), str(duration_s)],
                             stdout=subprocess.PIPE, text=True, env=child_env())
    try:
        while g.est.received == 0 and child.poll() is None:
            g.spin_once(0.01)
        cpu, wall, _ = g.spin_until_quiet(lambda: child.poll() is None, quiet_s)
        out, _ = child.communicate(timeout=30)
        sent = json.loads(out.strip().splitlines()[-1])['sent']
        estimated = g.est.estimator.accepted
        per = max(1, int(round(rate * BLOCK_S)))
        recorded = g.rec.counts[topic] * (per if mode == 'block' else 1)
        g.rec.close()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(5)
        g.close()
    return {'sent': sent, 'estimated': estimated, 'recorded_approx': recorded,
            'lost': sent - min(estimated, recorded),
            'consumer_cpu_us_per_sample': cpu / max(1, estimated) / US,
            'consumer_cores': cpu / max(wall, 1e-9)}


def chain_case(rate: int, duration_s: float, tmp: Path, quiet_s: float = 3.0) -> dict:
    """DAQ → bridge (block topic only) → estimator + recorder: the figures of
    :mod:`gear_twin.benchmarks.rig_chain`."""
    bag = tmp / f'chain_{rate}'
    g = ConsumerGraph(bag, (T.GRATINGS_BLOCK, T.LTE_BLOCK))
    port = free_port()
    bridge = start_bridge(port, rate, block=True, samples=False)
    daq = None
    try:
        end = time.monotonic() + 60
        while g.est.count_publishers(T.relative(T.GRATINGS_BLOCK)) < 1 and \
                time.monotonic() < end:
            g.spin_once(0.05)
        for _ in range(40):                       # let the subscriptions adapt
            g.spin_once(0.025)
        daq = start_daq(port, rate, duration_s)
        while g.est.estimator.accepted == 0 and daq.poll() is None:
            g.spin_once(0.01)
        b0 = process_cpu_s(bridge.pid)
        cpu, wall, _ = g.spin_until_quiet(lambda: daq.poll() is None, quiet_s)
        cpu += process_cpu_s(bridge.pid) - b0
        estimated = int(g.est.estimator.accepted)
        g.rec.close()
    finally:
        if daq is not None and daq.poll() is None:
            daq.kill()
        log = stop_bridge(bridge)
        g.close()
    final = published_from_log(log)
    published = final[0] if final else -1
    t, _p, _g, seq = read_grating_blocks(bag, ('pinion', 'gear'))
    recorded = int(t.size)
    in_order = bool(seq is not None and np.all(np.diff(seq) > 0))
    sent = int(round(duration_s * rate))
    return {'sent': sent, 'published': published, 'estimated': estimated,
            'recorded': recorded, 'recorded_in_order': in_order,
            'lost': sent - min(published, estimated, recorded),
            'cpu_us_per_sample': cpu / max(1, sent) / US, 'cores': cpu / max(wall, 1e-9),
            'wall_s': wall}


if __name__ == '__main__':
    sys.exit(publish_stream(sys.argv[1], float(sys.argv[2]), float(sys.argv[3])))
