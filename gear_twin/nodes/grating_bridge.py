"""``grating_bridge``: a rig DAQ's grating line stream (TCP or UDP) → ``rig/gratings``.

The rig's encoder counter / DAQ sends one text line per sample, ``[seq,] t_s, pinion,
gear``, in the CSV import's column conventions (:mod:`gear_twin.io.daq_stream`: header and
``# units:`` lines, counts or any angle unit, an optional DAQ sequence number). Lines are
read in blocks and parsed with numpy; gaps (sequence numbers, stamp jumps beyond
``gap_factor`` × the sample period) end a gap-free segment and the unwrapping of the
counters restarts after each (:mod:`gear_twin.io.daq_segments`).

Published with **the rig's own time stamp** (the DAQ's t, not the receive time), joints named by
``joint_names`` (default ``['pinion', 'gear']``), angles in rad:

* ``rig/gratings/block`` (``block_samples`` > 0): blocks of samples in the convention of
  :mod:`gear_twin.io.sample_block`; a block holds at most ``block_samples`` samples and
  ``block_period_s`` of rig time, never spans a gap and is sent at the latest
  ``block_period_s`` (wall) after its first sample arrived; QoS :data:`BLOCK_QOS`
  (reliable, keep last 200: best-effort and reliable subscribers both match);
* ``rig/gratings`` (``publish_samples``): one ``JointState`` per sample, for consumers that
  want one sample per message, with **SensorDataQoS** (best effort, keep last 5: what a
  hardware driver offers).

Bad input never kills it: bad lines are counted by kind and never published; a DAQ that
disconnects is reconnected every ``reconnect_s`` (TCP); a stream without a complete line
for ``stall_timeout_s`` counts a stall. All of it is on ``diagnostics`` (status
``grating_bridge: link``: OK while samples flow; WARN when disconnected, stalled, no
samples in the last period, or bad lines, gaps, UDP drops, restarts in it) every
``diagnostics_period_s`` and in the last log line (with the TCP backlog left at stop); the
status announces ``published_gratings`` / ``published_gratings_block`` (messages sent so
far), which a recorder compares with its bag (:mod:`gear_twin.io.bag.sent_counts`). A
bad ``host`` or a UDP ``port`` in use ends the node at start with one line and exit 2.
``grating_bridge --help`` lists the parameters.
"""
from __future__ import annotations

import array
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import JointState

from gear_twin.errors import ConfigError
from gear_twin.io import (DAQ_COLUMNS, MAX_BLOCK_SAMPLES, NS_PER_S, TRANSPORTS, DaqLineParser,
                          DaqReceiver, Samples, block_ranges, topics as T)
from gear_twin.nodes.diagnostics import diagnostic
from gear_twin.nodes.names import node_kwargs
from gear_twin.nodes.params import array_param, bool_param, float_param, int_param, str_param
from gear_twin.nodes.qos import status_qos, to_stamp
from gear_twin.nodes.spin import spin_main

LINK_STATUS = 'grating_bridge: link'
#: the block topic's offer: reliable (a best-effort subscriber matches it too), volatile,
#: the last 200 blocks (4-10 s of stream) kept for a reader that falls behind; a burst of
#: blocks from one large read does not overwrite unread ones, as keep-last-5 would
BLOCK_QOS = QoSProfile(depth=200, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
OK, WARN = 0, 1

#: (kind, name, default, lo, hi, description): the parameters, for the node and --help
PARAMS = (
    ('str', 'transport', 'tcp', None, TRANSPORTS, 'tcp: connect to the DAQ server '
     'host:port; udp: listen on host:port'),
    ('str', 'host', '127.0.0.1', None, None, 'DAQ host (tcp) or address to bind (udp; '
     'beyond loopback warns)'),
    ('int', 'port', 5555, 1, 65535, 'DAQ port'),
    ('str', 'udp_source', '127.0.0.1', None, None, 'udp: accept datagrams only from this '
     'address ("any": from every address)'),
    ('str', 'columns', ','.join(DAQ_COLUMNS), None, None, 'column order until a header '
     'line, e.g. seq,time,pinion,gear'),
    ('str', 'angle_unit', 'rad', None, None, 'unit of the angle columns until a "# units:" '
     'line: counts, rad, deg, arcsec, rev, ...'),
    ('float', 'counts_per_rev', 0.0, 0.0, 1e12, 'encoder counts per revolution (grating '
     'lines x interpolation) for angle_unit counts'),
    ('str', 'time_unit', 's', None, None, 'unit of the time column: s, ms, us, ns'),
    ('float', 'sample_period_s', 0.0, 0.0, 3600.0, 'nominal DAQ sample period (0: the '
     'median of the first 16 intervals)'),
    ('float', 'gap_factor', 1.5, 1.01, 1e6, 'an interval above gap_factor x the sample '
     'period is a gap (a new segment)'),
    ('int', 'block_samples', 500, 0, MAX_BLOCK_SAMPLES, 'most samples per message on '
     'rig/gratings/block (0: no block topic)'),
    ('float', 'block_period_s', 0.02, 0.001, 10.0, 'most rig time per block, and the '
     'longest a sample waits (wall) before its block is sent'),
    ('bool', 'publish_samples', True, None, None, 'also publish one JointState per '
     'sample on rig/gratings'),
    ('list', 'joint_names', list(T.GRATING_NAMES), None, None, 'JointState names of the '
     '(pinion, gear) gratings'),
    ('str', 'frame_id', T.FRAME_ID, None, None, 'header.frame_id'),
    ('float', 'stall_timeout_s', 1.0, 0.01, 3600.0, 'no complete line this long counts a '
     'stall'),
    ('float', 'reconnect_s', 0.5, 0.01, 60.0, 'TCP reconnect interval'),
    ('float', 'diagnostics_period_s', 1.0, 0.05, 3600.0, '/diagnostics period (wall '
     'time)'),
)


def help_text() -> str:
    """``grating_bridge --help``: usage and the parameter table."""
    rows = []
    for kind, name, default, lo, hi, text in PARAMS:
        rng = f' [{lo:g}, {hi:g}]' if kind in ('int', 'float') else \
            (f" ({'|'.join(hi)})" if hi else '')
        rows.append(f'  {name:<22} {kind:<5} default {default!r}{rng}\n'
                    f'  {"":<22} {text}')
    return ('usage: ros2 run gear_twin grating_bridge [--ros-args -p NAME:=VALUE ...]\n\n'
            + __doc__.split('\n\n')[0] + '\n\nparameters:\n' + '\n'.join(rows) + '\n')


class GratingBridge(Node):
    """DAQ lines in, JointState samples and blocks out (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('grating_bridge', **node_kwargs(kwargs))
        decl = {'str': lambda n, d, lo, hi, t: str_param(self, n, d, t, choices=hi,
                                                         read_only=True),
                'int': lambda n, d, lo, hi, t: int_param(self, n, d, lo, hi, t,
                                                         read_only=True),
                'float': lambda n, d, lo, hi, t: float_param(self, n, d, lo, hi, t,
                                                             read_only=True),
                'bool': lambda n, d, lo, hi, t: bool_param(self, n, d, t, read_only=True),
                'list': lambda n, d, lo, hi, t: array_param(self, n, d, 'string', t,
                                                            read_only=True)}
        p = {name: decl[kind](name, d, lo, hi, text)
             for kind, name, d, lo, hi, text in PARAMS}
        if p['transport'] not in TRANSPORTS:
            raise ConfigError(f"transport = {p['transport']!r}: must be one of "
                              f"{', '.join(TRANSPORTS)}")
        names = [str(n) for n in p['joint_names']]
        if len(names) != 2 or len(set(names)) != 2 or not all(names):
            raise ConfigError(f"joint_names = {names!r}: must be two different names "
                              f"(pinion grating, gear grating)")
        self.parser = DaqLineParser(
            angle_unit=p['angle_unit'], counts_per_rev=p['counts_per_rev'] or None,
            time_unit=p['time_unit'], columns=p['columns'].split(','),
            sample_period_s=p['sample_period_s'], gap_factor=p['gap_factor'])
        self._lock = threading.Lock()
        self.published = 0
        self.blocks = 0
        self.block_samples_sent = 0
        self._block_n = p['block_samples']
        self._block_ns = int(round(p['block_period_s'] * NS_PER_S))
        self._block_wall = p['block_period_s']
        self._pending: list[Samples] = []
        self._pending_since = 0.0
        self._last = {'rejected_total': 0, 'accepted': 0, 'gaps': 0, 'udp_dropped': 0,
                      'receiver_restarts': 0}
        self.pub = (self.create_publisher(JointState, T.relative(T.GRATINGS),
                                          qos_profile_sensor_data)
                    if p['publish_samples'] else None)
        self.block_pub = (self.create_publisher(JointState,
                                                T.relative(T.GRATINGS_BLOCK), BLOCK_QOS)
                          if self._block_n else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, T.relative(T.DIAGNOSTICS),
                                              status_qos(100))
        self._msg = JointState()
        self._msg.header.frame_id = p['frame_id']
        self._msg.name = names
        self._frame, self._names = p['frame_id'], names
        self.receiver = DaqReceiver(
            self._on_data, transport=p['transport'], host=p['host'], port=p['port'],
            reconnect_s=p['reconnect_s'], stall_timeout_s=p['stall_timeout_s'],
            udp_source=p['udp_source'], on_reconnect=self._on_reconnect,
            on_idle=self._on_idle).open()
        if p['transport'] == 'udp' and self.receiver.beyond_loopback:
            self.get_logger().warning(
                f"host = {p['host']!r}: the UDP socket is reachable beyond this machine "
                f"(datagrams are still accepted only from udp_source = "
                f"{p['udp_source']!r})")
        self.create_timer(p['diagnostics_period_s'], self.publish_diagnostics)
        self.receiver.start()
        outs = [t.topic_name for t in (self.pub, self.block_pub) if t is not None]
        self.get_logger().info(f"reading {p['transport']} {p['host']}:{p['port']} -> "
                               f"{', '.join(outs) or 'nothing'} {names}")

    # -------------------------------------------------------------- receive thread
    def _on_data(self, data: bytes) -> None:
        with self._lock:
            self._publish(self.parser.feed_bytes(data))

    def _on_idle(self) -> None:
        with self._lock:
            if self._pending and time.monotonic() - self._pending_since >= \
                    self._block_wall:
                self._flush_blocks(force=True)

    def _on_reconnect(self) -> None:
        with self._lock:   # a restarted DAQ may restart its clock and its counters
            self.parser.restart()

    def _publish(self, s: Samples) -> None:
        if not s.n:
            return
        if self.pub is not None:
            msg, pub = self._msg, self.pub
            for ns, (a, b) in zip(s.stamp_ns.tolist(), s.angles.tolist()):
                msg.header.stamp = to_stamp(ns)
                msg.position = [a, b]
                pub.publish(msg)
        self.published += s.n
        if self.block_pub is not None:
            if not self._pending:
                self._pending_since = time.monotonic()
            self._pending.append(s)
            self._flush_blocks(
                force=time.monotonic() - self._pending_since >= self._block_wall)

    def _flush_blocks(self, *, force: bool) -> None:
        """Send every complete block of the pending samples (all when ``force``)."""
        s = Samples.concat(self._pending)
        self._pending = []
        ranges = block_ranges(s.stamp_ns, s.segment, self._block_n, self._block_ns)
        for i, (a, z) in enumerate(ranges):
            if i == len(ranges) - 1 and z == s.n and not force and z - a < self._block_n \
                    and s.stamp_ns[z - 1] - s.stamp_ns[a] < self._block_ns:
                self._pending = [Samples(s.stamp_ns[a:z], s.angles[a:z], s.seq[a:z],
                                         s.segment[a:z])]
                return          # the open block: not full, not old enough in rig time
            self._send_block(s, a, z)

    def _send_block(self, s: Samples, a: int, z: int) -> None:
        msg = JointState()
        msg.header.frame_id = self._frame
        ns0 = int(s.stamp_ns[a])
        msg.header.stamp = to_stamp(ns0)
        msg.name = self._names
        msg.position = array.array('d', s.angles[a:z].ravel().tobytes())
        msg.velocity = array.array('d', ((s.stamp_ns[a:z] - ns0) / NS_PER_S).tobytes())
        if s.seq[a] >= 0:
            msg.effort = array.array('d', s.seq[a:z].astype(float).tobytes())
        self.block_pub.publish(msg)
        self.blocks += 1
        self.block_samples_sent += z - a
        self._pending_since = time.monotonic()

    # -------------------------------------------------------------- diagnostics
    def status_values(self) -> tuple[int, str, list[tuple[str, object]]]:
        """(level, message, key-values) of the link and the parser."""
        link = self.receiver.stats()
        with self._lock:
            parsed = self.parser.stats.to_dict()
            parsed['held'] = self.parser.tracker.pending() + \
                sum(p.n for p in self._pending)
            counts = {'published': self.published, 'blocks': self.blocks,
                      'block_samples': self.block_samples_sent}
            # the announcements a recorder compares with its bag (io.bag.sent_counts)
            if self.pub is not None:
                counts['published_gratings'] = self.published
            if self.block_pub is not None:
                counts['published_gratings_block'] = self.blocks
        kv = {**counts, **parsed, **link.to_dict()}
        new = {k: kv[k] - v for k, v in self._last.items()}
        self._last = {k: kv[k] for k in self._last}
        problems = []
        if not link.connected:
            problems.append('disconnected')
        if link.stalled:
            problems.append(f'stalled {link.seconds_since_data:.1f} s')
        elif link.connected and not new['accepted']:
            problems.append('no samples')
        for key, what in (('rejected_total', 'bad lines'), ('gaps', 'gaps'),
                          ('udp_dropped', 'datagrams dropped by the kernel'),
                          ('receiver_restarts', 'receiver restarts')):
            if new[key]:
                problems.append(f'{new[key]} {what}')
        return (WARN if problems else OK), ('; '.join(problems) or 'streaming'), \
            list(kv.items())

    def publish_diagnostics(self) -> None:
        level, message, values = self.status_values()
        self.diag_pub.publish(diagnostic(
            self.get_clock().now().nanoseconds, LINK_STATUS, values, level=level,
            message=message, hardware_id='daq'))

    def close(self) -> None:
        self.receiver.stop()
        with self._lock:
            self.parser.tracker.drop_candidate()
            if self._pending:
                self._flush_blocks(force=True)
        _level, message, values = self.status_values()
        kv = dict(values)
        rej = ', '.join(f'{k[len("rejected_"):]} {v}' for k, v in kv.items()
                        if k.startswith('rejected_') and k != 'rejected_total' and v)
        self.get_logger().info(
            f"published {kv['published']} samples ({kv['blocks']} blocks); rejected "
            f"{kv['rejected_total']}{f' ({rej})' if rej else ''}; gaps {kv['gaps']}, "
            f"segments {kv['segments']}, lost samples {kv['lost_samples']}; "
            f"udp dropped {kv['udp_dropped']}, foreign {kv['udp_foreign']}; "
            f"overlong lines {kv['overlong_lines']}; connects {kv['connects']}, "
            f"disconnects {kv['disconnects']}, stalls {kv['stalls']}; backlog left "
            f"{kv['backlog_bytes']} bytes; {message}")


def main(args=None) -> None:
    argv = sys.argv[1:] if args is None else list(args)
    ros_at = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    if any(a in ('-h', '--help') for a in argv[:ros_at]):
        sys.stdout.write(help_text())
        sys.exit(0)
    sys.exit(spin_main(GratingBridge, args, prog='grating_bridge'))


if __name__ == '__main__':
    main()
