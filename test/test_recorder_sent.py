"""A loss is never silent: the recorder compares the publishers' own counts
(``published_<topic>`` in the statuses it records) with its bag at the close.

The pure part (:mod:`gear_twin.io.bag.sent_counts`) against hand-counted cases; the
recorder node in one process with a stand-in publisher whose announcement is exact or
larger than what it published (a loss planted by announcing 10 more than it sent: the
recorder cannot tell the two apart, which is the point). ROS tests inside the
loopback-only network namespace.
"""
from __future__ import annotations

import json

import pytest

from gear_twin.io.bag.sent_counts import (Announcements, missing, missing_line,
                                          short_name)


def test_short_names_of_the_contract_topics():
    """Every contract topic has its own short name (no two collide)."""
    from gear_twin.io import topics as T
    names = [short_name(t) for t in T.TOPIC_TYPES]
    assert len(set(names)) == len(names)
    assert short_name(T.LTE_BLOCK) == 'lte_block' and short_name(T.CLOCK) == 'clock'


def test_announcements_largest_per_node_summed_over_nodes():
    """Two statuses of one node count the same messages (the largest counts); two nodes
    on one topic add; ``published_status`` is the topic it came on; a non-number, a
    negative count and a key naming a topic outside ``topics`` announce nothing."""
    a = Announcements()
    topics = ['/rig/gratings', '/rig/dynamics/status', '/rig/lte']
    a.add('/rig/dynamics/status', 'gear_dynamics: state',
          [('published_gratings', '90'), ('state', 'held')], topics)
    a.add('/rig/dynamics/status', 'gear_dynamics: mesh period',
          [('published_gratings', '100'), ('published_status', '7'),
           ('published_truth', '100')], topics)
    a.add('/rig/dynamics/status', 'gear_dynamics: state', [('published_gratings', '95')],
          topics)
    a.add('/rig/lte/summary', 'lte_estimator: LTE summary',
          [('published_lte', 'many'), ('published_lte', '-3')], topics)
    a.add('/rig_b/status', 'other_source: status', [('published_gratings', '5')], topics)
    assert a.sent() == {'/rig/dynamics/status': 7, '/rig/gratings': 105}
    assert a.by_topic()['/rig/gratings'] == ['gear_dynamics', 'other_source']


def test_missing_names_only_the_short_topics_with_both_numbers():
    """recorded >= sent is no loss (a recorder also gets what another publisher sent);
    each short topic gets its numbers and its publishers in one line."""
    lost = missing({'/rig/lte': 95, '/rig/gratings': 120, '/clock': 0},
                   {'/rig/lte': 100, '/rig/gratings': 100, '/clock': 4},
                   {'/rig/lte': ['lte_estimator'], '/clock': ['gear_dynamics']})
    assert lost == {'/clock': {'recorded': 0, 'sent': 4, 'missing': 4,
                               'by': ['gear_dynamics']},
                    '/rig/lte': {'recorded': 95, 'sent': 100, 'missing': 5,
                                 'by': ['lte_estimator']}}
    line = missing_line(lost)
    assert '\n' not in line
    assert '/clock 0 of 4 (4 missing; sent by gear_dynamics)' in line
    assert '/rig/lte 95 of 100 (5 missing; sent by lte_estimator)' in line
    assert missing_line({}) == ''


def test_a_topic_the_recorder_does_not_record_is_not_lost():
    """A publisher announces /rig/truth, but this recorder records only /rig/lte (its
    ``topics`` parameter): no shortfall for /rig/truth; /rig/lte is still checked."""
    sent = {'/rig/lte': 10, '/rig/truth': 7}
    assert missing({'/rig/lte': 10}, sent, topics=['/rig/lte']) == {}
    assert list(missing({'/rig/lte': 9}, sent, topics=['/rig/lte'])) == ['/rig/lte']
    assert set(missing({'/rig/lte': 10}, sent)) == {'/rig/truth'}   # without the filter



@pytest.mark.parametrize("frame", ["", "r", "rig", "rig_", "a_longer_frame"])
@pytest.mark.parametrize("name", ["", "g", "gear_dynamics: mesh period"])
def test_status_name_read_from_the_bytes_equals_the_decoded_one(frame, name):
    """The first status name peeked from the CDR bytes equals rclpy's decoding of the
    same message, for frame ids and names of every length modulo 4 (the alignment);
    bytes that hold no status give ''."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from gear_twin.io.bag.sent_counts import status_name_from_cdr

    msg = DiagnosticArray()
    msg.header.frame_id = frame
    msg.status = [DiagnosticStatus(level=b"\x01", name=name, message="m",
                                   values=[KeyValue(key="published_lte", value="3")]),
                  DiagnosticStatus(name="second")]
    assert status_name_from_cdr(serialize_message(msg)) == name
    msg.status = []
    assert status_name_from_cdr(serialize_message(msg)) == ""
    assert status_name_from_cdr(b"\x00\x01\x00\x00") == ""


# --------------------------------------------------------------------------- the node
def _record(graph, tmp_path, name: str, n: int, announce: int) -> tuple[object, dict]:
    """A recorder of /rig/lte and /rig/lte/summary; a stand-in estimator publishes ``n``
    /rig/lte, then one summary saying it published ``announce``. Returns the recorder
    and the closed bag's custom_data."""
    from geometry_msgs.msg import PointStamped
    from rclpy.node import Node

    from gear_twin.io import topics as T
    from gear_twin.io.bag.contract import custom_data
    from gear_twin.nodes.diagnostics import diagnostic
    from gear_twin.nodes.qos import sample_qos, status_qos, to_stamp
    from gear_twin.nodes.recorder import Recorder

    bag = tmp_path / name
    rec = graph.add(Recorder, output=str(bag), topics=[T.LTE, T.LTE_SUMMARY])
    src = graph.add(Node, f'{name}_estimator')
    pub = src.create_publisher(PointStamped, T.relative(T.LTE), sample_qos())
    pub_s = src.create_publisher(type(diagnostic(0, 'x', [])), T.relative(T.LTE_SUMMARY),
                                 status_qos())
    graph.start()
    assert graph.spin_until(lambda: rec._subs[T.LTE].policy[0] == 'reliable' and
                            rec._subs[T.LTE_SUMMARY].policy[0] == 'reliable', 10)
    for i in range(n):
        m = PointStamped()
        m.header.stamp = to_stamp(1_000_000_000 + i * 1000)
        m.point.x = float(i)
        pub.publish(m)
    pub_s.publish(diagnostic(1_000_000_000 + n * 1000, f'{name}_estimator: LTE summary',
                             [('published_lte', announce), ('samples', n)]))
    assert graph.spin_until(lambda: rec.counts[T.LTE] >= n and
                            rec.counts[T.LTE_SUMMARY] >= 1, 10), rec.counts
    rec.close()
    return rec, custom_data(bag)


@pytest.mark.ros
def test_recorder_says_so_when_the_bag_holds_less_than_was_sent(graph, tmp_path, capfd):
    """50 /rig/lte recorded, the publisher says 60: one warning line with the numbers
    and the publisher on stderr, ``gear_twin.missing`` and ``gear_twin.sent`` in the
    metadata, and the bag contract reader (gear-twin analyze) repeats the line."""
    from gear_twin.io.bag.contract import read_bag_data
    from gear_twin.io.bag.sent_counts import MISSING_KEY, SENT_KEY

    rec, meta = _record(graph, tmp_path, 'short', 50, 60)
    want = '/rig/lte 50 of 60 (10 missing; sent by short_estimator)'
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if 'fewer messages in the bag' in ln]
    assert len(lines) == 1 and want in lines[0] and 'WARN' in lines[0], err
    assert json.loads(meta[MISSING_KEY]) == {'/rig/lte': {
        'recorded': 50, 'sent': 60, 'missing': 10, 'by': ['short_estimator']}}
    assert json.loads(meta[SENT_KEY]) == {'/rig/lte': 60}
    assert rec.lost['/rig/lte']['missing'] == 10
    data = read_bag_data(tmp_path / 'short')
    assert any(want in w for w in data.warnings), data.warnings


@pytest.mark.ros
def test_recorder_is_quiet_when_every_sent_message_is_in_the_bag(graph, tmp_path, capfd):
    """The publisher says 50 and 50 are recorded: no warning, no gear_twin.missing, the
    announced count in gear_twin.sent."""
    from gear_twin.io.bag.sent_counts import MISSING_KEY, SENT_KEY

    rec, meta = _record(graph, tmp_path, 'exact', 50, 50)
    assert 'fewer messages' not in capfd.readouterr().err
    assert MISSING_KEY not in meta and rec.lost == {}
    assert json.loads(meta[SENT_KEY]) == {'/rig/lte': 50}
