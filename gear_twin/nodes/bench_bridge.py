"""The ROS-graph side of the rig benchmarks: launch a ``grating_bridge`` and the stand-in
DAQ as processes, listen to what the bridge publishes, and measure one bridge case.

The benchmarks (:mod:`gear_twin.benchmarks.rig_bridge`, :mod:`~gear_twin.benchmarks.rig_chain`)
only choose the cases and report; everything that touches rclpy lives here, in
``gear_twin/nodes/`` (the one package that imports rclpy, docs/ARCHITECTURE.md).

Helpers shared by both benchmarks:

* :func:`process_cpu_s` — user + system CPU seconds of a process (``/proc/<pid>/stat``);
* :func:`free_port` — a free TCP port on loopback;
* :func:`child_env` — the environment for a child process (discovery on loopback, the
  repository on ``PYTHONPATH``);
* :func:`start_bridge` / :func:`stop_bridge` — a ``grating_bridge`` process on a port
  (counts at ``COUNTS`` per revolution, the block and/or per-sample path) and its stop
  by SIGINT, returning its log;
* :func:`start_daq` — ``gear_twin.examples.fake_daq`` streaming counts with its sequence
  column for ``duration_s`` at ``rate`` Hz;
* :func:`published_from_log` — (published samples, backlog left bytes) from the bridge's
  last log line.

:func:`run_bridge_cases` runs every (rate, path) of the bridge benchmark on one rclpy
context with two listening nodes (module :mod:`gear_twin.benchmarks.rig_bridge` lists the
figures).
"""
from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from gear_twin.nodes.spin import make_executor
from gear_twin.units import US

#: counts per revolution of the stand-in DAQ (RPN 886 with a 4096× interpolator)
COUNTS = 90000 * 4096


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (Linux /proc)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def free_port() -> int:
    """A TCP port free on loopback now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def child_env() -> dict:
    """The environment of a child process: discovery on loopback, this repository first."""
    repo = str(Path(__file__).resolve().parents[2])
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONPATH=repo + os.pathsep + os.environ.get('PYTHONPATH', ''))


def wait_for(cond, timeout_s: float) -> bool:
    """Poll ``cond()`` every 20 ms for at most ``timeout_s``; its last value."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def start_bridge(port: int, rate: float, block: bool, samples: bool,
                 diagnostics_period_s: float | None = None) -> subprocess.Popen:
    """A ``grating_bridge`` process on TCP ``port`` (counts, ``1 / rate`` sample period):
    the block topic when ``block`` (500 samples a block), per-sample messages when
    ``samples``; its stdout + stderr piped (read by :func:`stop_bridge`)."""
    args = [sys.executable, '-m', 'gear_twin.nodes.grating_bridge', '--ros-args',
            '-p', f'port:={port}', '-p', 'angle_unit:=counts',
            '-p', f'counts_per_rev:={float(COUNTS)}', '-p', f'sample_period_s:={1.0 / rate}',
            '-p', 'reconnect_s:=0.05',
            '-p', f"publish_samples:={'true' if samples else 'false'}",
            '-p', f"block_samples:={500 if block else 0}"]
    if diagnostics_period_s is not None:
        args += ['-p', f'diagnostics_period_s:={diagnostics_period_s}']
    return subprocess.Popen(args, env=child_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def stop_bridge(bridge: subprocess.Popen) -> str:
    """SIGINT the bridge (it drains and logs its totals), kill it after 30 s; its log."""
    bridge.send_signal(signal.SIGINT)
    try:
        log, _ = bridge.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        bridge.kill()
        log, _ = bridge.communicate(timeout=10)
    return log or ''


def start_daq(port: int, rate: float, duration_s: float) -> subprocess.Popen:
    """The stand-in DAQ streaming counts with its sequence column to ``port``."""
    return subprocess.Popen(
        [sys.executable, '-m', 'gear_twin.examples.fake_daq', '--port', str(port),
         '--rate-hz', str(rate), '--duration-s', str(duration_s), '--unit', 'counts',
         '--seq'], env=child_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def published_from_log(log: str) -> tuple[int, int] | None:
    """(published samples, backlog left bytes) of the bridge's last log line, or None."""
    m = re.search(r'published (\d+) samples.*backlog left (\d+) bytes', log)
    if m:
        return int(m.group(1)), int(m.group(2))
    m = re.search(r'published (\d+) samples', log)
    return (int(m.group(1)), -1) if m else None


class BridgeListener:
    """Counts what the bridge publishes and its diagnostics: the block topic (reliable,
    checked in order by sequence number) and ``/diagnostics`` on ``node``, the per-sample
    topic (best effort) on ``sample_node``."""

    def __init__(self, node, sample_node) -> None:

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


def bridge_case(node, sample_node, rate: int, path: str, duration_s: float) -> dict:
    """One bridge case (``path`` ``block`` or ``samples``): the figures of
    :mod:`gear_twin.benchmarks.rig_bridge`."""
    port = free_port()
    listener = BridgeListener(node, sample_node)
    bridge = start_bridge(port, rate, block=path == 'block', samples=path == 'samples',
                          diagnostics_period_s=0.25)
    topic = 'rig/gratings/block' if path == 'block' else 'rig/gratings'
    try:
        if not wait_for(lambda: node.count_publishers(topic) >= 1 and listener.diag, 60.0):
            raise RuntimeError(f'grating_bridge ({path}) did not come up')
        time.sleep(0.5)
        daq = start_daq(port, rate, duration_s)
        wait_for(lambda: listener.diag.get('connected') == 'true', 30.0)
        cpu0, t0 = process_cpu_s(bridge.pid), time.monotonic()
        daq.wait(timeout=duration_s * 20 + 120)
        daq_wall = time.monotonic() - t0
        sent = int(round(duration_s * rate))
        last = [-1, time.monotonic()]

        def settled() -> bool:          # every line published, or no progress for 15 s
            pub = int(listener.diag.get('published', 0))
            if pub != last[0]:
                last[:] = [pub, time.monotonic()]
            return pub >= sent or time.monotonic() - last[1] > 15.0
        wait_for(settled, 600.0)
        cpu1, t1 = process_cpu_s(bridge.pid), time.monotonic()
        if path == 'block':
            wait_for(lambda: listener.received >= int(listener.diag.get('published', 0)),
                     10.0)
    finally:
        log = stop_bridge(bridge)
        listener.close()
    d = listener.diag
    final = published_from_log(log)
    published = final[0] if final else int(d.get('published', 0))
    cpu = cpu1 - cpu0
    out = {'sent': sent, 'parsed': int(d.get('accepted', 0)), 'published': published,
           'lost': sent - published, 'gaps': int(d.get('gaps', 0)), 'cpu_s': cpu,
           'cpu_us_per_line': cpu / max(1, published) / US, 'cores': cpu / (t1 - t0),
           'daq_wall_s': daq_wall, 'backlog_left_bytes': final[1] if final else -1}
    if path == 'block':
        out['received'] = listener.received
        out['received_in_order'] = listener.in_order
    else:
        out['received_best_effort'] = listener.single
    return out


def _spin(executor, stop: threading.Event) -> None:
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)


def run_bridge_cases(cases, duration_s: float) -> list[tuple[int, str, dict]]:
    """Every (rate, path) of ``cases`` on one context: [(rate, path, figures)]."""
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
    try:
        return [(int(rate), path, bridge_case(node, sample_node, int(rate), path,
                                              float(duration_s)))
                for rate, path in cases]
    finally:
        stop.set()
        for t in spinners:
            t.join(10)
        for ex in executors:
            ex.shutdown()
        node.destroy_node()
        sample_node.destroy_node()
        rclpy.try_shutdown(context=ctx)
