"""``grating_bridge`` as a process, fed over real loopback sockets (TCP and UDP).

The chain a real rig uses: DAQ lines → ``grating_bridge`` (SensorDataQoS, the rig's stamps,
joints by name) → best-effort subscribers in this process → the core LTE estimator.

* 10 kHz for 3 s (the 30 s case is the ``slow`` variant), the fake DAQ with its sequence
  column: **completeness**, not a wall-clock rate: the bridge published every line
  (its count = the DAQ's), the block topic delivered every sample exactly once and in
  order (sequence numbers 0 … n−1, stamps exactly 100 µs apart in rig time, one segment),
  the per-sample topic only samples in order, and the core estimator fed from the
  blocks gives the injected 6.0″ within 0.05″ (the issue's tolerance; count
  quantization is 0.0035″). A busy machine may make this slower, never make it fail.
* A DAQ that sends malformed lines and disconnects / reconnects: counted by kind on
  ``/diagnostics``, the reconnect counted and a new segment started, exit 0 on SIGINT.
* Hostile UDP input (an absurd stamp, ±1.7e308, a ``pinion=rev`` units line then 1e308,
  NaN, binary garbage, extra fields, a DAQ clock restart, a foreign sender, a second
  sender port): every valid line published, in order, everything else counted by kind.
* An idle DAQ is never OK; a bad host and a UDP port in use end the node with exit 2 and
  one line; ``host:=0.0.0.0`` warns; ``--help`` lists every parameter and exits 0.
"""
from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from reliability_helpers import RosHarness, free_port, node_env, wait_until

pytestmark = pytest.mark.ros

COUNTS = 90000 * 4096
NAMES = ['input_encoder', 'output_encoder']


def _fake_daq(port: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'gear_twin.examples.fake_daq',
                             '--port', str(port), *args], env=node_env(),
                            stderr=subprocess.PIPE, text=True)


def _bridge(port: int, tmp_path: Path, **params) -> subprocess.Popen:
    p = dict(port=port, angle_unit='counts', counts_per_rev=float(COUNTS),
             joint_names='[' + ','.join(NAMES) + ']', diagnostics_period_s=0.2)
    p.update(params)
    args = [sys.executable, '-m', 'gear_twin.nodes.grating_bridge', '--ros-args']
    for k, v in p.items():
        args += ['-p', f'{k}:={v}']
    return subprocess.Popen(args, env=node_env(), cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


class _Collector:
    """Subscriber of rig/gratings (best effort), rig/gratings/block (reliable: a consumer
    that must not lose a block asks for it) and /diagnostics."""

    def __init__(self, ros: RosHarness) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from gear_twin.nodes.qos import from_stamp

        self.from_stamp = from_stamp
        self.node = ros.node('bridge_test_collector')
        qos = QoSProfile(depth=50000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        self.samples: list[int] = []
        self.blocks: list = []
        self.diag: dict[str, str] = {}
        self.levels: list[int] = []
        self.node.create_subscription(JointState, 'rig/gratings', self._on_sample, qos)
        reliable = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, 'rig/gratings/block', self._on_block,
                                      reliable)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)

    def _on_sample(self, msg) -> None:
        self.samples.append(self.from_stamp(msg.header.stamp))

    def _on_block(self, msg) -> None:
        from gear_twin.io.sample_block import unpack

        b = unpack(self.from_stamp(msg.header.stamp) * 1e-9, msg.name, msg.position,
                   msg.velocity, msg.effort)
        self.blocks.append(b)

    @property
    def block_n(self) -> int:
        return sum(b.n for b in self.blocks)

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name == 'grating_bridge: link':
                self.diag = {kv.key: kv.value for kv in st.values}
                self.diag['_message'] = st.message
                self.levels.append(st.level[0] if isinstance(st.level, bytes) else st.level)


@pytest.fixture
def ros():
    """A harness spinning the EventsExecutor in its own thread, as a node process does."""
    from gear_twin.nodes.spin import make_executor

    h = RosHarness()
    h.executor.shutdown()
    h.executor = make_executor(h.context)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            h.executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    h.start = spinner.start
    try:
        yield h
    finally:
        stop.set()
        if spinner.is_alive():
            spinner.join(10)
        h.close()


def _stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    return proc.returncode, out


def _output_until(proc: subprocess.Popen, text: str, timeout_s: float = 60.0) -> str:
    """What ``proc`` wrote until ``text`` appeared in it (or it ended, or ``timeout_s``):
    raw reads of its stdout pipe, so nothing is left in a buffer that ``communicate``
    would not see."""
    import os
    import select
    fd, got, end = proc.stdout.fileno(), b'', time.monotonic() + timeout_s
    while text.encode() not in got and time.monotonic() < end:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            got += chunk
    return got.decode(errors='replace')


def _exit_of(proc: subprocess.Popen) -> tuple[int, str]:
    """A node that must end by itself (a start-up error)."""
    out, _ = proc.communicate(timeout=60)
    return proc.returncode, out


def _run_stream(ros, tmp_path, duration_s: float) -> None:
    port = free_port()
    col = _Collector(ros)
    ros.start()
    bridge = _bridge(port, tmp_path, reconnect_s=0.05, sample_period_s=1e-4)
    n = int(round(duration_s * 10000))
    try:
        assert wait_until(lambda: col.node.count_publishers('rig/gratings/block') >= 1, 60.0)
        time.sleep(0.5)
        daq = _fake_daq(port, '--rate-hz', '10000', '--duration-s', str(duration_s),
                        '--unit', 'counts', '--lte-ptp-arcsec', '6.0', '--seq')
        daq.wait(timeout=duration_s * 20 + 60)
        assert wait_until(lambda: col.diag.get('published') == str(n), 60.0), col.diag
        assert wait_until(lambda: col.block_n >= n, 30.0), (col.block_n, n)
    finally:
        rc, out = _stop(bridge)
    assert rc == 0, out
    d = col.diag
    assert d['rejected_total'] == '0' and d['accepted'] == str(n), d
    # the announcements a recorder checks its bag against: every per-sample message, and
    # the blocks sent by the time of this status (the last block may follow it)
    assert d['published_gratings'] == d['published'] == str(n), d
    assert 0 < int(d['published_gratings_block']) <= len(col.blocks), (d, len(col.blocks))
    assert (d['gaps'], d['segments']) == ('0', '1'), d
    seq = np.concatenate([b.sequence for b in col.blocks])
    t = np.concatenate([b.times_s for b in col.blocks])
    q = np.concatenate([b.angles for b in col.blocks])
    assert np.array_equal(seq, np.arange(n)), 'a block sample lost, repeated or reordered'
    # the rig's own clock: 100 µs steps (float s of the block layout: within 1 ns)
    assert np.max(np.abs(np.diff(t) - 1e-4)) < 1e-9
    assert all(b.n <= 500 for b in col.blocks)
    # the per-sample topic (best effort: a busy subscriber may drop some): in order
    assert all(b > a for a, b in zip(col.samples, col.samples[1:]))
    from gear_twin.core.lte.estimator import LteEstimator

    est = LteEstimator(teeth=(22, 59))
    for ti, (a, b) in zip(t.tolist(), q.tolist()):
        est.push_sample(ti, a, b)
    s = est.summary()
    print(f'bridge: {n} lines, {col.block_n} block samples in {len(col.blocks)} blocks, '
          f'{len(col.samples)} single samples received; LTE {s.ptp_per_mesh_arcsec:.4f}″')
    assert s.ptp_per_mesh_arcsec == pytest.approx(6.0, abs=0.05)
    assert f'published {n} samples' in out and 'rejected 0' in out


def test_bridge_streams_10khz_with_the_injected_lte(ros, tmp_path):
    _run_stream(ros, tmp_path, 3.0)


@pytest.mark.slow
def test_bridge_streams_10khz_for_30_s(ros, tmp_path):
    _run_stream(ros, tmp_path, 30.0)


def test_bridge_counts_bad_lines_and_survives_reconnects(ros, tmp_path):
    port = free_port()
    col = _Collector(ros)
    ros.start()
    daq = _fake_daq(port, '--rate-hz', '2000', '--duration-s', '0.5', '--clients', '2',
                    '--bad-every', '100', '--unit', 'counts')
    time.sleep(0.3)
    bridge = _bridge(port, tmp_path, reconnect_s=0.05)
    try:
        daq.wait(timeout=60)
        assert wait_until(lambda: col.diag.get('connects') == '2'
                          and col.diag.get('published') == '2000', 30.0), col.diag
        assert wait_until(lambda: col.diag.get('connected') == 'false', 10.0), col.diag
        assert bridge.poll() is None, 'the bridge died'
        d = col.diag
        assert d['rejected_malformed'] == '20' and d['rejected_total'] == '20', d
        assert int(d['disconnects']) >= 1 and int(d['connect_failures']) >= 1, d
        assert d['segments'] == '2', d          # the reconnected DAQ restarted its clock
        assert d['_message'].startswith('disconnected'), d
    finally:
        rc, out = _stop(bridge)
    assert rc == 0, out
    assert 'malformed 20' in out


def test_hostile_udp_input_is_counted_and_every_valid_line_published(ros, tmp_path):
    port = free_port()
    col = _Collector(ros)
    ros.start()
    bridge = _bridge(port, tmp_path, transport='udp', angle_unit='rad',
                     sample_period_s=0.001, block_samples=50, publish_samples='false')
    good = [f'{k * 1e-3:.3f},{k * 1e-3:.6f},{-k * 1e-3:.6f}' for k in range(1, 301)]
    restart = [f'{k * 1e-3:.3f},0.5,0.5' for k in range(1, 101)]
    hostile = ['1e9,0,0', '1.7e308,0,0', '-1.7e308,0,0', 'nan,0,0', '0.1,inf,0',
               '\x00\xff\xfe garbage \x01', 'time,pinion', '3e9,0,0']
    try:
        assert wait_until(lambda: col.node.count_publishers('rig/gratings/block') >= 1, 60.0)
        time.sleep(0.5)
        to = ('127.0.0.1', port)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as foreign, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as second:
            foreign.bind(('127.0.0.2', 0))
            for k, line in enumerate(good):
                s.sendto((line + '\n').encode('utf-8', 'surrogateescape'), to)
                if k % 30 == 10 and k // 30 < len(hostile):
                    s.sendto(hostile[k // 30].encode('latin-1') + b'\n', to)
                if k == 150:
                    s.sendto(b'0.1512,0.1512,-0.1512,7\n', to)      # an extra field
                    foreign.sendto(b'5e8,1,1\n', to)
                    second.sendto(b'6e8,1,1\n', to)
                    s.sendto(b'# units: pinion=rev\n', to)
                    s.sendto(b'0.1515,1e308,0\n', to)
                    s.sendto(b'# units: pinion=rad\n', to)
                time.sleep(0.0005)
            for line in restart:                                    # the DAQ clock restarts
                s.sendto((line + '\n').encode(), to)
                time.sleep(0.0005)
        n = len(good) + 1 + len(restart)
        assert wait_until(lambda: col.block_n >= n and col.diag.get('accepted') == str(n),
                          30.0), (col.block_n, col.diag)
    finally:
        rc, out = _stop(bridge)
    assert rc == 0, out
    assert bridge.returncode == 0
    d = col.diag
    t = np.concatenate([b.times_s for b in col.blocks])
    want = np.concatenate([np.arange(1, 152), [151.2], np.arange(152, 301),
                           np.arange(1, 101)]) * 1e-3
    assert np.allclose(t, want, atol=1e-9), 'valid lines lost or reordered'
    assert all(np.all(np.diff(b.times_s) > 0) for b in col.blocks)   # no block spans the restart
    kinds = {k: int(v) for k, v in d.items() if k.startswith('rejected_') and k != 'rejected_total'}
    assert {k: v for k, v in kinds.items() if v} == {
        'rejected_stamp_jump': 1, 'rejected_stamp_range': 2, 'rejected_negative_stamp': 1,
        'rejected_nonfinite': 2, 'rejected_malformed': 2, 'rejected_out_of_range': 1}, d
    assert (d['extra_fields'], d['udp_foreign'], d['udp_other_source']) == ('1', '1', '1'), d
    assert (d['segments'], d['gaps_clock_restart']) == ('2', '1'), d
    assert int(d['rejected_total']) == sum(kinds.values())


def test_an_idle_daq_is_never_ok(ros, tmp_path):
    port = free_port()
    server = socket.create_server(('127.0.0.1', port))
    col = _Collector(ros)
    ros.start()
    bridge = _bridge(port, tmp_path, stall_timeout_s=0.5)
    try:
        conn, _ = server.accept()
        assert wait_until(lambda: len(col.levels) >= 8, 30.0)
        conn.sendall(b'0.1')             # a trickle without a newline
        assert wait_until(lambda: len(col.levels) >= 14, 30.0)
        assert 0 not in col.levels, col.levels
        assert col.diag['connected'] == 'true' and col.diag['published'] == '0'
        assert 'stalled' in col.diag['_message'] or 'no samples' in col.diag['_message']
        conn.close()
    finally:
        rc, out = _stop(bridge)
        server.close()
    assert rc == 0, out


def test_bad_host_port_in_use_and_a_public_bind(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(('127.0.0.1', 0))
        port = busy.getsockname()[1]
        rc, out = _exit_of(_bridge(port, tmp_path, transport='udp'))
    assert rc == 2, out
    err = [ln for ln in out.splitlines() if 'error' in ln]
    assert err == [f'grating_bridge: error: port = {port}: cannot bind udp 127.0.0.1:{port}: '
                   f'Address already in use'], out
    rc, out = _exit_of(_bridge(free_port(), tmp_path, host='no-such-host.invalid'))
    assert rc == 2 and "grating_bridge: error: host = 'no-such-host.invalid': cannot " \
                       "resolve it" in out, out
    assert 'Traceback' not in out
    proc = _bridge(free_port(), tmp_path, transport='udp', host='0.0.0.0')
    warning = "host = '0.0.0.0': the UDP socket is reachable beyond"
    early = _output_until(proc, warning)      # the node is up once it has warned
    rc, out = _stop(proc)
    out = early + out
    assert rc == 0 and warning in out, out


def test_help_lists_every_parameter_and_exits_0():
    from gear_twin.nodes.grating_bridge import PARAMS

    r = subprocess.run([sys.executable, '-m', 'gear_twin.nodes.grating_bridge', '--help'],
                       env=node_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith('usage: ros2 run gear_twin grating_bridge')
    for name in [p[1] for p in PARAMS]:
        assert f'  {name} ' in r.stdout, name
