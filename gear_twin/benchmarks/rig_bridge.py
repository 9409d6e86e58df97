"""The ``grating_bridge`` alone at real rates (part of ``gear-twin bench --only rig``).

For each rate (10, 20, 50 kHz by default) and each output path — ``block``
(``rig/gratings/block`` only) and ``samples`` (one message per sample on ``rig/gratings``
only) — the stand-in DAQ (``gear_twin.examples.fake_daq`` with its sequence column, RPN 886
counts, its own process) streams for ``duration_s`` to a fresh bridge process over TCP on
loopback. Reported per case:

* ``sent`` (lines the DAQ wrote), ``parsed`` (the bridge's ``accepted``), ``published``
  (samples the bridge published), ``lost`` = sent − published, ``gaps``;
* ``received`` (block path): samples a reliable subscriber in this process got, checked in
  order by sequence number (``received_in_order``); ``received_best_effort`` (per-sample
  path): what a best-effort Python subscriber (its own executor thread) got, which shows
  the subscriber's limit, not the bridge's;
* ``cpu_us_per_line``: the bridge **process** CPU time (user + system, from
  ``/proc/<pid>/stat``) from the DAQ's first line until the last sample was published,
  per line; ``cores`` the same CPU time over the wall time of the stream;
* ``backlog_left_bytes``: what the bridge's last log line reports still queued in the
  kernel after its drain at stop (published counts come from that line too);
* ``daq_wall_s``: how long the DAQ took (longer than ``duration_s`` when the bridge could
  not keep up and TCP back-pressure slowed the DAQ down);

and ``samples_vs_block_cpu_ratio_<rate>`` the per-sample path's CPU per line over the
block path's, measured in the same run.
"""
from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from gear_twin.units import US

#: default rates (Hz) and output paths
RATES = (10000, 20000, 50000)
PATHS = ('block', 'samples')
COUNTS = 90000 * 4096


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (Linux /proc)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _env() -> dict:
    repo = str(Path(__file__).resolve().parents[2])
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONPATH=repo + os.pathsep + os.environ.get('PYTHONPATH', ''))


def _wait(cond, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


class _Listener:
    """Counts what the bridge publishes and its diagnostics (a node in this process)."""

    def __init__(self, node, sample_node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.node = node
        self.received = 0
        self.in_order = True
        self._next_seq = 0
        self.diag: dict[str, str] = {}
        rel = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE)
        best = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.BEST_EFFORT)
        self.single = 0
        self._subs = [(node, node.create_subscription(JointState, 'rig/gratings/block',
                                                      self._block, rel)),
                      (node, node.create_subscription(DiagnosticArray, '/diagnostics',
                                                      self._diag, 100)),
                      (sample_node, sample_node.create_subscription(
                          JointState, 'rig/gratings', self._one, best))]

    def _block(self, msg) -> None:
        eff = msg.effort
        n = len(msg.velocity)
        if not eff or int(eff[0]) != self._next_seq or int(eff[-1]) != self._next_seq + n - 1:
            self.in_order = False
        self._next_seq = int(eff[-1]) + 1 if eff else self._next_seq + n
        self.received += n

    def _one(self, msg) -> None:
        self.single += 1

    def _diag(self, msg) -> None:
        for st in msg.status:
            if st.name == 'grating_bridge: link':
                self.diag = {kv.key: kv.value for kv in st.values}

    def close(self) -> None:
        for node, sub in self._subs:
            node.destroy_subscription(sub)


def _case(node, sample_node, rate: int, path: str, duration_s: float) -> dict:
    port = _free_port()
    listener = _Listener(node, sample_node)
    bridge = subprocess.Popen(
        [sys.executable, '-m', 'gear_twin.nodes.grating_bridge', '--ros-args',
         '-p', f'port:={port}', '-p', 'angle_unit:=counts',
         '-p', f'counts_per_rev:={float(COUNTS)}', '-p', f'sample_period_s:={1.0 / rate}',
         '-p', 'reconnect_s:=0.05', '-p', 'diagnostics_period_s:=0.25',
         '-p', f"publish_samples:={'true' if path == 'samples' else 'false'}",
         '-p', f"block_samples:={500 if path == 'block' else 0}"],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    topic = 'rig/gratings/block' if path == 'block' else 'rig/gratings'
    try:
        if not _wait(lambda: node.count_publishers(topic) >= 1 and listener.diag, 60.0):
            raise RuntimeError(f'grating_bridge ({path}) did not come up')
        time.sleep(0.5)
        daq = subprocess.Popen(
            [sys.executable, '-m', 'gear_twin.examples.fake_daq', '--port', str(port),
             '--rate-hz', str(rate), '--duration-s', str(duration_s), '--unit', 'counts',
             '--seq'], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _wait(lambda: listener.diag.get('connected') == 'true', 30.0)
        cpu0, t0 = _cpu_s(bridge.pid), time.monotonic()
        daq.wait(timeout=duration_s * 20 + 120)
        daq_wall = time.monotonic() - t0
        sent = int(round(duration_s * rate))
        last = [-1, time.monotonic()]

        def settled() -> bool:          # every line published, or no progress for 15 s
            pub = int(listener.diag.get('published', 0))
            if pub != last[0]:
                last[:] = [pub, time.monotonic()]
            return pub >= sent or time.monotonic() - last[1] > 15.0
        _wait(settled, 600.0)
        cpu1, t1 = _cpu_s(bridge.pid), time.monotonic()
        if path == 'block':
            _wait(lambda: listener.received >= int(listener.diag.get('published', 0)), 10.0)
    finally:
        bridge.send_signal(2)
        try:
            log, _ = bridge.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            bridge.kill()
            log, _ = bridge.communicate(timeout=10)
        listener.close()
    d = listener.diag
    final = re.search(r'published (\d+) samples.*backlog left (\d+) bytes', log or '')
    published = int(final.group(1)) if final else int(d.get('published', 0))
    cpu = cpu1 - cpu0
    out = {'sent': sent, 'parsed': int(d.get('accepted', 0)), 'published': published,
           'lost': sent - published, 'gaps': int(d.get('gaps', 0)), 'cpu_s': cpu,
           'cpu_us_per_line': cpu / max(1, published) / US, 'cores': cpu / (t1 - t0),
           'daq_wall_s': daq_wall,
           'backlog_left_bytes': int(final.group(2)) if final else -1}
    if path == 'block':
        out['received'] = listener.received
        out['received_in_order'] = listener.in_order
    else:
        out['received_best_effort'] = listener.single
    return out


def _spin(executor, stop: threading.Event) -> None:
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)


def run(duration_s: float = 60.0, rates=RATES, paths=PATHS) -> dict:
    """The bridge figures (module docstring), keys ``bridge_<path>_<k>khz_<figure>``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from gear_twin.nodes.spin import make_executor

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('bench_bridge_listener', context=ctx)
    sample_node = Node('bench_bridge_samples', context=ctx)
    stop = threading.Event()
    executors, spinners = [], []
    for n in (node, sample_node):     # one executor each: diagnostics never queue behind
        ex = make_executor(ctx)       # 50 000 sample callbacks a second
        ex.add_node(n)
        executors.append(ex)
        spinners.append(threading.Thread(target=_spin, args=(ex, stop), daemon=True))
        spinners[-1].start()
    out: dict = {'bridge_duration_s': float(duration_s)}
    try:
        for rate in rates:
            for path in paths:
                res = _case(node, sample_node, int(rate), path, float(duration_s))
                for k, v in res.items():
                    out[f'bridge_{path}_{int(rate) // 1000}khz_{k}'] = v
            if set(paths) >= {'block', 'samples'}:
                k = int(rate) // 1000
                out[f'bridge_samples_vs_block_cpu_ratio_{k}khz'] = \
                    out[f'bridge_samples_{k}khz_cpu_us_per_line'] / \
                    max(1e-9, out[f'bridge_block_{k}khz_cpu_us_per_line'])
    finally:
        stop.set()
        for t in spinners:
            t.join(10)
        for ex in executors:
            ex.shutdown()
        node.destroy_node()
        sample_node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return out
