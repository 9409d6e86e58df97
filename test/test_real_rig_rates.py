"""A real rig at real rates, consumer side: every sample from the first, every sample at
10 kHz (per-sample messages and blocks), one time base per bag, an estimator that refuses
everything says so.

ROS tests (``@pytest.mark.ros``), inside the loopback-only network namespace. No test
measures a rate: the 10 kHz streams are checked for completeness and order only (the
publisher waits for the consumers' progress, so a busy machine cannot make it fail).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml


pytestmark = pytest.mark.ros

Z1, Z2 = 22, 59
ARC = math.pi / 648000


def _angles(t: np.ndarray, rps: float = 10.0):
    p1 = 2 * math.pi * rps * t
    return p1, p1 * Z1 / Z2 + 3.0 * ARC * np.sin(Z1 * p1)


def _ns(seconds) -> np.ndarray:
    """Stamps as integer ns (what a message carries: the comparisons are exact)."""
    return np.rint(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64)


def _driver_qos(kind: str, depth: int = 10):
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    return qos_profile_sensor_data if kind == 'sensor' else QoSProfile(depth=depth)


@pytest.mark.parametrize('kind', ['default', 'sensor'])
def test_a_250hz_driver_is_complete_from_its_first_sample(graph, tmp_path, kind,
                                                          capfd) -> None:
    """A stand-in driver at 250 Hz with the default QoS (reliable, volatile, depth 10)
    or SensorDataQoS starts publishing as soon as it sees two subscribers: the
    subscriptions start best effort / volatile (compatible with either offer) and adapt
    during the stream without a gap, so 1000 of 1000 are estimated and recorded, each
    once and in order, with no "incompatible QoS" warning (the issue measured 765-771 of
    1000 recorded). The bag (rig time) replays with bag_player at rate 10 and the player
    ends by itself."""
    import time

    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from gear_twin.io import topics as T
    from gear_twin.io.bag.reader import read_bag
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.qos import to_stamp
    from gear_twin.nodes.recorder import Recorder

    bag = tmp_path / 'rig'
    rec = graph.add(Recorder, output=str(bag), topics=[T.GRATINGS])
    est = graph.add(LteEstimatorNode, summary_period_s=0.0, publish_lte=False)
    graph.start()
    drv = graph.add(Node, 'rig_driver')
    pub = drv.create_publisher(JointState, T.relative(T.GRATINGS), _driver_qos(kind))
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 2, 10)
    t = 1.0 + np.arange(1000) / 250.0
    p1, p2 = _angles(t)
    start = time.monotonic()
    for k in range(1000):
        m = JointState(name=['pinion', 'gear'], position=[float(p1[k]), float(p2[k])])
        m.header.stamp = to_stamp(int(round(t[k] * 1e9)))
        pub.publish(m)
        graph.spin_until(lambda: time.monotonic() >= start + (k + 1) / 250.0, 1.0)
    assert graph.spin_until(lambda: est.estimator.accepted >= 1000 and
                            rec.counts[T.GRATINGS] >= 1000, 15), \
        (est.estimator.accepted, rec.counts[T.GRATINGS])
    graph.spin_for(0.5)             # anything late (a duplicate) would arrive now
    assert est.estimator.accepted == est.received == 1000
    assert sum(est.estimator.rejected.values()) == 0
    np.testing.assert_array_equal(_ns(est.estimator.stamps), _ns(t))
    rec.close()
    got = read_bag(bag)[T.GRATINGS]
    np.testing.assert_array_equal(_ns(got.stamp), _ns(t))
    want = 'reliable' if kind == 'default' else 'best_effort'
    assert est.sub_gratings.policy == rec._subs[T.GRATINGS].policy == (want, 'volatile')
    assert 'incompatible' not in capfd.readouterr().err.lower()
    if kind == 'default':       # one time base: a player at 10x ends (4 s of rig time)
        import subprocess
        import sys
        from pathlib import Path
        exe = Path(sys.executable).parent / 'bag_player'
        res = subprocess.run([str(exe), '--ros-args', '-r', '__ns:=/replay_check', '-p',
                              f'bag:={bag}', '-p', 'rate:=10.0'], capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 0, res.stderr[-2000:]


def test_10khz_per_sample_and_block_streams_are_complete_in_order(graph, tmp_path) -> None:
    """20 000 per-sample messages at 10 kHz stamps, then 20 000 samples in 200 blocks
    of 100 (sequence numbers; a 500-sample loss before block 100): the estimator accepts
    all 40 000 in order, finds 2 segments, publishes δ for every sample (per sample and
    per block) equal to the core estimator's on the same samples (exactly: one
    implementation); the recorder writes every message (the blocks as blocks), read back
    complete and in order with rosbags and the mcap reader; the bag is in one time base
    (rig time): its start and end are the first and last sample stamps."""
    from mcap.reader import make_reader
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from gear_twin.core.lte.estimator import LteEstimator
    from gear_twin.io import sample_block
    from gear_twin.io import topics as T
    from gear_twin.io.bag.reader import open_reader, read_bag
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.qos import to_stamp
    from gear_twin.nodes.recorder import Recorder

    topics = [T.GRATINGS, T.GRATINGS_BLOCK, T.LTE, T.LTE_BLOCK, T.LTE_SUMMARY]
    bag = tmp_path / 'fast'
    rec = graph.add(Recorder, output=str(bag), topics=topics)
    est = graph.add(LteEstimatorNode, summary_period_s=0.2)
    drv = graph.add(Node, 'daq')
    qos = QoSProfile(depth=5000)
    pub = drv.create_publisher(JointState, T.relative(T.GRATINGS), qos)
    pub_b = drv.create_publisher(JointState, T.relative(T.GRATINGS_BLOCK), qos)
    cli = drv.create_client(Trigger, 'lte_estimator/summarize')
    graph.start()
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 2 and
                            pub_b.get_subscription_count() >= 2, 10)
    n1, nb, per = 20000, 200, 100
    t1 = 1.0 + np.arange(n1) * 1e-4
    seq = np.arange(nb * per) + np.where(np.arange(nb * per) >= 100 * per, 500, 0)
    t2 = t1[-1] + 1e-4 + seq * 1e-4
    p1a, p2a = _angles(t1)
    p1b, p2b = _angles(t2)

    def caught_up(lag: int) -> bool:
        return (est.received >= sent - lag and rec.counts[T.GRATINGS] >=
                min(sent, n1) - lag and rec.counts[T.LTE] >= est.published[T.LTE] - lag)

    sent = 0
    for k in range(n1):
        m = JointState(name=['pinion', 'gear'], position=[float(p1a[k]), float(p2a[k])])
        m.header.stamp = to_stamp(int(round(t1[k] * 1e9)))
        pub.publish(m)
        sent += 1
        if sent % 200 == 0:
            assert graph.spin_until(lambda: caught_up(1000), 30), (est.received, sent)
    for b in range(nb):
        sl = slice(b * per, (b + 1) * per)
        stamp, pos, vel, eff = sample_block.pack(t2[sl], np.column_stack([p1b[sl],
                                                                          p2b[sl]]), seq[sl])
        m = JointState(name=['pinion', 'gear'], position=pos.tolist(),
                       velocity=vel.tolist(), effort=eff.tolist())
        m.header.stamp = to_stamp(int(round(stamp * 1e9)))
        pub_b.publish(m)
        sent += per
        assert graph.spin_until(lambda: est.received >= sent - 10 * per, 30)
    assert graph.spin_until(lambda: est.received >= sent and
                            rec.counts[T.GRATINGS_BLOCK] >= nb and
                            rec.counts[T.LTE] >= n1 and rec.counts[T.LTE_BLOCK] >= nb, 30)
    fut = cli.call_async(Trigger.Request())
    assert graph.spin_until(fut.done, 10)
    s = json.loads(fut.result().message)
    assert int(s['samples']) == est.estimator.accepted == n1 + nb * per
    assert (int(s['segments']), int(s['segments_used']), int(s['seq_gaps'])) == (2, 2, 500)
    ref = LteEstimator((Z1, Z2))
    ref.push(t1, p1a, p2a)
    ref.push(t2, p1b, p2b, seq)
    np.testing.assert_array_equal(_ns(est.estimator.stamps), _ns(np.concatenate([t1, t2])))
    np.testing.assert_array_equal(est.estimator.delta, ref.delta)
    graph.spin_for(0.5)
    rec.close()
    data = read_bag(bag)
    np.testing.assert_array_equal(_ns(data[T.GRATINGS].stamp), _ns(t1))
    np.testing.assert_array_equal(_ns(data[T.LTE].stamp), _ns(t1))
    np.testing.assert_array_equal(data[T.LTE].fields['x'], ref.delta[:n1])
    reader = open_reader(bag)                   # rosbags: the blocks, in order
    try:
        conns = {c.topic: c for c in reader.connections}
        blocks = {T.GRATINGS_BLOCK: [], T.LTE_BLOCK: []}
        for c, _, raw in reader.messages(connections=[conns[T.GRATINGS_BLOCK],
                                                      conns[T.LTE_BLOCK]]):
            msg = reader.deserialize(raw, c.msgtype)
            blocks[c.topic].append(sample_block.unpack(
                msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg.name,
                msg.position, msg.velocity, msg.effort))
        assert (reader.start_time, reader.end_time - 1) == \
            (int(round(t1[0] * 1e9)), int(round(t2[-1] * 1e9)))
    finally:
        reader.close()
    g = blocks[T.GRATINGS_BLOCK]
    assert len(g) == nb and np.concatenate([b.sequence for b in g]).tolist() == seq.tolist()
    np.testing.assert_array_equal(np.concatenate([b.angles for b in g]),
                                  np.column_stack([p1b, p2b]))
    np.testing.assert_allclose(np.concatenate([b.times_s for b in g]), t2, rtol=0,
                               atol=1e-9)     # the stamp is integer ns: rounding only
    lte = np.concatenate([b.angles[:, 0] for b in blocks[T.LTE_BLOCK]])
    np.testing.assert_array_equal(lte, ref.delta[n1:])
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data']['gear_twin.time_base'] == 'rig'
    first, last = int(round(t1[0] * 1e9)), int(round(t2[-1] * 1e9))
    mcap_file = next(bag.glob('*.mcap'))
    with open(mcap_file, 'rb') as f:             # the mcap reader: one time base
        stats = make_reader(f).get_summary().statistics
    assert (stats.message_start_time, stats.message_end_time) == (first, last)


def test_an_estimator_that_refuses_everything_says_so(graph) -> None:
    """Wrong joint names: every sample refused. The estimator logs it once, and its
    /diagnostics status and its summary are ERROR with the reason (unknown_names, the
    names it was told); the issue saw level OK with ptp nan."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from gear_twin.io import topics as T
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.qos import status_qos, to_stamp

    est = graph.add(LteEstimatorNode, summary_period_s=0.0,
                    joint_names=['input_encoder', 'output_encoder'])
    mon = graph.add(Node, 'monitor')
    seen: dict = {}
    mon.create_subscription(DiagnosticArray, 'diagnostics', lambda m: seen.update(
        {s.name: s for s in m.status}), status_qos(10))
    summaries: list = []
    mon.create_subscription(DiagnosticArray, T.relative(T.LTE_SUMMARY),
                            summaries.append, status_qos(10))
    pub = mon.create_publisher(JointState, T.relative(T.GRATINGS), 50)
    cli = mon.create_client(Trigger, 'lte_estimator/summarize')
    graph.start()
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 1, 10)
    for k in range(50):
        m = JointState(name=['pinion', 'gear'], position=[0.01 * k, 0.004 * k])
        m.header.stamp = to_stamp(10**9 + k * 10**6)
        pub.publish(m)
        graph.spin_until(lambda: est.received > k, 1.0)
    name = 'lte_estimator: LTE estimator'
    assert graph.spin_until(lambda: name in seen and seen[name].level == bytes([2]), 10)
    assert 'every sample refused' in seen[name].message
    assert 'unknown_names' in seen[name].message and 'input_encoder' in seen[name].message
    fut = cli.call_async(Trigger.Request())
    assert graph.spin_until(lambda: fut.done() and summaries, 10)
    assert summaries[-1].status[0].level == bytes([2])
    assert 'unknown_names' in summaries[-1].status[0].message
    assert est._all_refused_logged
    assert from_ns(summaries[-1].header.stamp) == 10**9 + 49 * 10**6   # rig time


def from_ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec
