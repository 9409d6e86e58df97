"""``lte_estimator``: loaded transmission error from the grating stream (paper Eq. 36).

Subscribes ``rig/gratings`` (JointState, measured angles, rad; the joints named by the
``joint_names`` parameter, default the twin's ``['pinion', 'gear']``, resolved per message
so their order does not matter) and publishes, per accepted sample, ``/rig/lte`` (geometry_msgs/PointStamped, same stamp):
``point.x`` = δ (rad of the gear), ``point.y`` = δ (arcsec), ``point.z`` = δ · r_b2 (µm
along the transverse line of action). δ = Δφ2 − Δφ1/i12 with the reference angles at the
start of the run (the first sample after start-up or ``~/reset``).

``/rig/lte/summary`` (diagnostic_msgs/DiagnosticArray, one status
``lte_estimator: LTE summary``) every ``summary_period_s`` of simulated time and on
``~/summarize``: peak-to-peak per mesh cycle (mean / max / min) and per gear revolution,
the mesh-order amplitudes, the window, the load / speed (from ``/rig/drive``) and scheme
(from ``/rig/dynamics/status``), the counts of rejected samples by kind (NaN / inf, duplicate, out-of-order or negative
stamps, absurd rates, missing / unknown / duplicate names or a name count that does not
match the positions, a ``frame_id`` other than the ``frame_id`` parameter — an empty one is not checked: counted, never used; ``malformed`` is the
number of messages that could not be read at all) and ``gaps``, the sample periods
missing from the stream (a best-effort driver that drops), and what it sent so far
(``published_lte``, ``published_lte_block``: the recorder compares them with its bag,
:mod:`gear_twin.io.bag.sent_counts`).

``rig/gratings/block`` (:mod:`gear_twin.io.sample_block`: n samples per message) is
subscribed too and estimated vectorised (:meth:`LteEstimator.push_block`); its δ goes
out as ``/rig/lte/block`` (the block layout, one joint ``lte``: δ in rad). A per-sample
message may carry its DAQ sequence number in ``effort`` (an integer; the blocks carry
them in theirs): a number that does not follow the previous one ends the segment, like a
gap in the stamps. The LTE is computed per gap-free segment
(:mod:`gear_twin.core.lte.summary`); the summary says how much was used (``segments``,
``segments_used``, ``samples_used``, ``samples_unused``, ``longest_segment_samples``).
An estimator that refuses every sample (10 or more, none accepted: e.g. wrong
``joint_names``) logs it once with the reason, and its summary and ``/diagnostics`` status go to ERROR with that reason.
The summary and ``/diagnostics`` are stamped with the newest sample's stamp (the
session's clock: rig time for a rig, simulated time for the twin; the node's clock only
before the first sample), so a bag of a rig session has one time base.

QoS: the grating subscription adapts to its publishers
(:class:`gear_twin.nodes.adaptive.AdaptiveSubscription`): reliable + transient-local for
the twin's producer (whose flow control then makes the stream lossless), volatile for a
driver with the default QoS, best effort for a SensorDataQoS driver. Every topic is
relative, so ``-r __ns:=/rig_a`` moves the node with its graph.

Services (std_srvs/Trigger): ``~/reset`` starts a new run; ``~/summarize`` publishes the
summary now and returns it as JSON in the response message.

It is a flow consumer (reports its progress on ``rig/flow``), so the twin's producer never
outruns it; a rig driver ignores the reports. Its status is also on ``diagnostics``.
"""
from __future__ import annotations

import json
import math
import sys
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from gear_twin.config import load_config
from gear_twin.core.lte import JointResolver, LteEstimator
from gear_twin.errors import DataError
from gear_twin.io import sample_block, topics as T
from gear_twin.io.bag import stamp_ns_from_cdr
from gear_twin.nodes.adaptive import AdaptiveSubscription
from gear_twin.nodes.diagnostics import (ERROR, OK, WARN, DiagnosticsPublisher,
                                         diagnostic, values_dict)
from gear_twin.nodes.flow import FlowReporter
from gear_twin.nodes.names import node_kwargs
from gear_twin.nodes.params import (array_param, bool_param, float_param, int_param,
                                    str_param)
from gear_twin.nodes.qos import from_stamp, sample_qos, status_qos, to_stamp
from gear_twin.nodes.spin import spin_main
from gear_twin.units import rad_s_to_rpm

SUMMARY_NAME = 'lte_estimator: LTE summary'
#: refused samples without one accepted before the estimator reports (ERROR, one log
#: line) that it refuses everything; fewer are a WARN like any refused sample
ALL_REFUSED_AFTER = 10
#: name of the one joint of /rig/lte/block
LTE_BLOCK_NAMES = ('lte',)


class LteEstimatorNode(Node):
    """Eq. 36 estimator node."""

    def __init__(self, **kwargs) -> None:
        super().__init__('lte_estimator', **node_kwargs(kwargs))
        str_param(self, 'config_file', '', 'gear_twin config YAML (empty: the embedded '
                    'default) - gives the teeth, ratio and base radius', read_only=True)
        float_param(self, 'gear_ratio', 0.0, 0.0, 100.0,
                      'i12 of Eq. 36 (0: z2/z1 of the config)', read_only=True)
        float_param(self, 'summary_period_s', 1.0, 0.0, 1e6,
                      'summary period in simulated time (0: only on ~/summarize)')
        int_param(self, 'max_window_samples', 1 << 21, 1000, 1 << 27,
                    'samples kept for the summary (the oldest half is dropped beyond)',
                    read_only=True)
        int_param(self, 'mesh_harmonics', 5, 1, 50,
                    'mesh-order harmonics in the summary', read_only=True)
        bool_param(self, 'publish_lte', True, 'publish /rig/lte for every sample')
        int_param(self, 'flow_report_every', 256, 1, 100000,
                    'samples between progress reports on /rig/flow')
        names = array_param(self, 'joint_names', list(T.GRATING_NAMES), 'string',
                            'the (pinion, gear) joint names in rig/gratings, in any order '
                            'per message', read_only=True)
        self.frame_id = str_param(self, 'frame_id', T.FRAME_ID,
                                  'header.frame_id of the gratings (empty in a message: not '
                                  'checked; * : any)',
                                  read_only=True)
        float_param(self, 'max_rate_hz', 1e7, 1.0, 1e9,
                    'samples closer than 1/max_rate_hz to the previous are rejected',
                    read_only=True)
        self.joints = JointResolver(names)

        self.estimator = LteEstimator.from_config(
            load_config(self.get_parameter('config_file').value or None),
            gear_ratio=self.get_parameter('gear_ratio').value or None,
            max_samples=self.get_parameter('max_window_samples').value,
            mesh_harmonics=self.get_parameter('mesh_harmonics').value,
            max_rate_hz=self.get_parameter('max_rate_hz').value)
        self.published: Counter[str] = Counter()
        self.publish_lte = bool(self.get_parameter('publish_lte').value)
        self.received = 0
        self.malformed = 0
        self.resets = 0
        self.drive = (math.nan, math.nan)
        self.scheme = ''
        self.last_summary = None

        self.pub_lte = self.create_publisher(PointStamped, T.relative(T.LTE), sample_qos())
        self.pub_summary = self.create_publisher(DiagnosticArray,
                                                 T.relative(T.LTE_SUMMARY), status_qos())
        self._pt = PointStamped()
        self._pt.header.frame_id = T.FRAME_ID
        self.pub_lte_block = self.create_publisher(JointState, T.relative(T.LTE_BLOCK),
                                                   sample_qos())
        self._lte_block = JointState(name=list(LTE_BLOCK_NAMES))
        self._lte_block.header.frame_id = T.FRAME_ID
        self.blocks = 0
        self.malformed_blocks = 0
        self._all_refused_logged = False
        self._before_reset = (False, math.nan)    # (accepted any, newest stamp) before
        self._newest_ns = -1                      # newest stamp received (even refused)
        self.sub_gratings = AdaptiveSubscription(self, JointState, T.relative(T.GRATINGS),
                                                 self._on_gratings, default=sample_qos(),
                                                 order_key=stamp_ns_from_cdr)
        self.sub_blocks = AdaptiveSubscription(self, JointState,
                                               T.relative(T.GRATINGS_BLOCK),
                                               self._on_block, default=sample_qos(),
                                               order_key=stamp_ns_from_cdr)
        self.sub_drive = AdaptiveSubscription(self, JointState, T.relative(T.DRIVE),
                                              self._on_drive, default=status_qos())
        self.create_subscription(DiagnosticArray, T.relative(T.DYNAMICS_STATUS),
                                 self._on_dyn_status, status_qos())
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/summarize', self._on_summarize)
        self._timer = None
        self._make_timer()
        self.add_post_set_parameters_callback(self._applied)
        self.flow = FlowReporter(self,
                                   report_every=self.get_parameter('flow_report_every').value)
        self.diagnostics = DiagnosticsPublisher(self)

    def _make_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        period = self.get_parameter('summary_period_s').value
        if period > 0:
            self._timer = self.create_timer(period, self._on_timer)

    def _applied(self, params) -> None:
        names = {p.name for p in params}
        if 'summary_period_s' in names:
            self._make_timer()
        if 'flow_report_every' in names:
            self.flow.report_every = int(self.get_parameter('flow_report_every').value)
        if 'publish_lte' in names:
            self.publish_lte = bool(self.get_parameter('publish_lte').value)

    # ------------------------------------------------------------------ inputs
    def _on_gratings(self, msg: JointState) -> None:
        self.received += 1
        ns = from_stamp(msg.header.stamp)
        if ns > self._newest_ns:
            self._newest_ns = ns
        pos = msg.position
        where = self.joints.resolve(msg.name, len(pos))
        frame = msg.header.frame_id
        if isinstance(where, str) or (frame and self.frame_id not in ('*', frame)):
            self._refuse(where if isinstance(where, str) else 'frame_id')
            self.flow.note(ns)
            return
        eff = msg.effort        # the DAQ sequence number, when the sender gives one
        seq = None
        if len(eff) > where[0]:
            e = eff[where[0]]
            if math.isfinite(e) and e == int(e):
                seq = int(e)
        d = self.estimator.push_sample(ns * 1e-9, float(pos[where[0]]),
                                       float(pos[where[1]]), seq)
        if d is None:
            self._check_all_refused()
        elif self.publish_lte:
            pt = self._pt
            pt.header.stamp = msg.header.stamp
            pt.point.x, pt.point.y, pt.point.z = self.estimator.point(d)
            self.pub_lte.publish(pt)
            self.published[T.LTE] += 1
        self.flow.note(ns)

    def _on_block(self, msg: JointState) -> None:
        """A block of samples (:mod:`gear_twin.io.sample_block`), vectorised."""
        self.blocks += 1
        ns = from_stamp(msg.header.stamp)
        if ns > self._newest_ns:
            self._newest_ns = ns
        try:
            b = sample_block.unpack(ns * 1e-9, msg.name, msg.position, msg.velocity,
                                    msg.effort)
        except DataError as exc:
            self.malformed_blocks += 1
            if self.malformed_blocks == 1:
                self.get_logger().error(f'{self.sub_blocks.resolved}: block refused '
                                        f'({exc}); further ones counted as malformed_blocks')
            return
        self.received += b.n
        where = self.joints.resolve(b.names, len(b.names))
        frame = msg.header.frame_id
        if isinstance(where, str) or (frame and self.frame_id not in ('*', frame)):
            self._refuse(where if isinstance(where, str) else 'frame_id', b.n)
            self.flow.note(int(round(b.times_s[-1] * 1e9)))
            return
        t, d = self.estimator.push_block(b.times_s, b.angles[:, where[0]],
                                         b.angles[:, where[1]], b.sequence)
        if not t.size:
            self._check_all_refused()
        elif self.publish_lte:
            out = self._lte_block
            stamp, out.position, out.velocity, _ = sample_block.pack(t, d[:, None])
            out.header.stamp = to_stamp(int(round(stamp * 1e9)))
            self.pub_lte_block.publish(out)
            self.published[T.LTE_BLOCK] += 1
        self.flow.note(int(round(b.times_s[-1] * 1e9)))

    def _refuse(self, reason: str, count: int = 1) -> None:
        self.malformed += count
        self.estimator.reject(reason, count)
        self._check_all_refused()

    def refusal(self) -> str:
        """Why nothing was accepted ('' once a sample was), from the refused counts."""
        est = self.estimator
        refused = {k: v for k, v in est.rejected.items() if v}
        if est.accepted or self._before_reset[0] or \
                sum(refused.values()) < ALL_REFUSED_AFTER:
            return ''
        top = max(refused, key=refused.get)
        hint = (f' (joint_names = {list(self.joints.names)})' if 'names' in top else
                f' (frame_id = {self.frame_id!r})' if top == 'frame_id' else '')
        return (f'every sample refused: {sum(refused.values())} of {self.received}, '
                f'most as {top}{hint}')

    def _check_all_refused(self) -> None:
        if self._all_refused_logged or self.estimator.accepted:
            return
        if self.refusal():
            self._all_refused_logged = True
            self.get_logger().error(f'{self.sub_gratings.resolved}: {self.refusal()}')

    def session_stamp_ns(self) -> int | None:
        """The session's clock: the stamp of the newest accepted sample (rig time for a
        rig, simulated time for the twin; the newest received one while none was
        accepted), None before the first message."""
        last = self.estimator.last_stamp
        if not math.isfinite(last):
            last = self._before_reset[1]
        if math.isfinite(last):
            return int(round(last * 1e9))
        return self._newest_ns if self._newest_ns >= 0 else None

    def diagnostic_status(self):
        """/diagnostics: accepted / received, what was refused, the gaps."""
        est = self.estimator
        refused = {k: v for k, v in est.rejected.items() if v}
        level = WARN if refused or est.gaps or est.seq_gaps or self.malformed_blocks else OK
        msg = 'ok' if level == OK else (
            f'{sum(refused.values())} samples refused, {est.gaps} missing sample periods')
        if self.refusal():
            level, msg = ERROR, self.refusal()
        vals = [('received', self.received), ('accepted', est.accepted),
                ('malformed', self.malformed), ('gaps', est.gaps),
                ('seq_gaps', est.seq_gaps), ('segments', est.segment + 1),
                ('blocks', self.blocks), ('malformed_blocks', self.malformed_blocks),
                ('qos', ','.join(self.sub_gratings.policy)),
                ('publishers', ','.join(self.sub_gratings.sources))]
        vals += [(f'rejected_{k}', v) for k, v in refused.items()]
        return 'LTE estimator', level, msg, vals

    def _on_drive(self, msg: JointState) -> None:
        names = list(msg.name)
        i = names.index(T.DRIVE_NAMES[0]) if T.DRIVE_NAMES[0] in names else 0
        if len(msg.effort) > i and len(msg.velocity) > i:
            self.drive = (float(msg.effort[i]), rad_s_to_rpm(msg.velocity[i]))

    def _on_dyn_status(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            v = values_dict(st)
            if 'scheme' in v:
                self.scheme = v['scheme']

    def drain(self, executor, timeout_s: float = 3.0) -> bool:
        """On SIGINT / SIGTERM: wait (bounded) until the reliable subscribers have
        acknowledged every /rig/lte and summary message already published."""
        del executor
        ok = self.pub_lte.wait_for_all_acked(Duration(seconds=timeout_s))
        return self.pub_summary.wait_for_all_acked(Duration(seconds=1.0)) and ok

    def close(self) -> None:
        """At the end (idempotent): one warning line if samples were refused — each is a
        sample without its /rig/lte, never a silent loss."""
        refused = {k: v for k, v in self.estimator.rejected.items() if v}
        if getattr(self, '_closed', False) or not refused:
            return
        self._closed = True
        line = (f'{sum(refused.values())} of {self.received} samples refused (' +
                ', '.join(f'{k} {v}' for k, v in refused.items()) + '): no /rig/lte for them')
        if self.context.ok():
            self.get_logger().warning(line)
        else:                       # after a signal: /rosout is gone, say it plainly
            sys.stderr.write(f'[lte_estimator] WARNING: {line}\n')

    # ------------------------------------------------------------------ outputs
    def summary_values(self) -> list[tuple[str, str]]:
        s = self.estimator.summary()
        self.last_summary = s
        vals = s.key_values()
        vals += [('torque_Nm', f'{self.drive[0]:.10g}'), ('speed_rpm', f'{self.drive[1]:.10g}'),
                 ('scheme', self.scheme), ('gear_ratio', f'{self.estimator.gear_ratio:.10g}'),
                 ('received', str(self.received)), ('malformed', str(self.malformed)),
                 ('resets', str(self.resets)), ('published_lte', str(self.published[T.LTE])),
                 ('published_lte_block', str(self.published[T.LTE_BLOCK])),
                 ('seq_gaps', str(self.estimator.seq_gaps)), ('blocks', str(self.blocks)),
                 ('malformed_blocks', str(self.malformed_blocks)),
                 ('status', self.refusal() or 'ok')]
        return vals

    def _on_timer(self) -> None:
        if self.received or self.blocks:    # nothing to summarize (nor a stamp) before
            self.publish_summary()

    def publish_summary(self) -> dict[str, str]:
        vals = self.summary_values()
        stamp = self.session_stamp_ns()       # the samples' clock (one time base per bag)
        if stamp is None:
            stamp = self.get_clock().now().nanoseconds
        refusal = self.refusal()
        self.pub_summary.publish(diagnostic(stamp, SUMMARY_NAME, vals,
                                            level=ERROR if refusal else OK,
                                            message=refusal or 'ok'))
        self.published[T.LTE_SUMMARY] += 1
        return dict(vals)

    def _on_reset(self, request, response):
        del request
        last = self.estimator.last_stamp
        self._before_reset = (self._before_reset[0] or self.estimator.accepted > 0,
                              last if math.isfinite(last) else self._before_reset[1])
        self.estimator.reset()
        self.resets += 1
        response.success = True
        response.message = json.dumps({
            'reset_after_stamp_s': last if math.isfinite(last) else None,
            'note': 'LTE run restarted: the next sample is the reference'})
        return response

    def _on_summarize(self, request, response):
        del request
        vals = self.publish_summary()
        response.success = True
        response.message = json.dumps(vals)
        return response


def main(args=None) -> None:
    sys.exit(spin_main(LteEstimatorNode, args, prog='lte_estimator'))


if __name__ == '__main__':
    main()
