"""The nodes as a real rig sees them: a stand-in rig driver with the default QoS or
SensorDataQoS and its own joint names, two namespaced graphs in one domain started as
the launch file starts them, bag_player on a bag with a type that is not installed.

ROS tests (``@pytest.mark.ros``), inside the loopback-only network namespace.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml


pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
Z1, Z2 = 22, 59
ARC = math.pi / 648000


def _env() -> dict:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))


def _executable(name: str) -> str:
    """The installed console script (next to the interpreter running the tests)."""
    exe = Path(sys.executable).parent / name
    return str(exe) if exe.exists() else shutil.which(name) or name


# --------------------------------------------------------------------------- launch
def _start(specs, cwd):
    procs = {}
    for s in specs:
        procs[s.name] = subprocess.Popen(s.command(_executable(s.executable)), env=_env(),
                                         cwd=cwd, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, text=True)
    return procs


def _end_as_launch_does(procs, kind: str, timeout_s: float = 120.0) -> dict:
    """Wait for the driver to exit by itself, then walk the stop chain exactly as the
    launch file's OnProcessExit handlers do; returns {name: (status, output)}."""
    from gear_twin.nodes.launch_plan import DRIVER, STOP_CHAIN
    out = {}
    try:
        drv = procs[DRIVER[kind]]
        text, _ = drv.communicate(timeout=timeout_s)
        out[DRIVER[kind]] = (drv.returncode, text)
        for name in STOP_CHAIN[kind]:
            p = procs[name]
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
            text, _ = p.communicate(timeout=30)
            out[name] = (p.returncode, text)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(5)
    return out


def _metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_two_namespaced_graphs_end_by_themselves_without_cross_talk(tmp_path) -> None:
    """Two live graphs, /rig_a (100 N m) and /rig_b (300 N m), in ONE ROS domain, each
    started process by process with the launch plan's commands (the installed console
    scripts; ros2launch is not installed here): each optimizer ends by itself with status
    0 when its LTE experiment is done, the stop chain ends the rest with status 0, and
    each bag is complete (metadata.yaml; every /rig/gratings sample has its /rig/lte)
    and holds only its own graph: the recorded sources are the nodes of its namespace,
    no mixed sources, the LTE row's torque is its own. Exact counts (lossless flow
    control), torques exact (set values)."""
    from gear_twin.config.loader import load_config
    from gear_twin.core.rig.scenario import scenario_parameters
    from gear_twin.io import topics as T
    from gear_twin.io.bag.reader import bag_counts
    from gear_twin.nodes.launch_plan import plan

    cfg = load_config()
    procs, bags = {}, {}
    for ns, torque in (('rig_a', 100.0), ('rig_b', 300.0)):
        over = scenario_parameters('lte-experiment', cfg, lte_revolutions=0.05,
                                   grating_error=False, grating_noise=False)
        over['optimizer']['lte_torque_Nm'] = torque
        over['motor_torque']['torque_Nm'] = torque
        over = {k: {p: v for p, v in d.items() if not isinstance(v, (list, tuple))}
                for k, d in over.items()}
        bags[ns] = tmp_path / f'bag_{ns}'
        specs = plan(params_file=str(REPO / 'config' / 'twin_params.yaml'), namespace=ns,
                     bag=str(bags[ns]), mode='lte', overrides=over)
        procs[ns] = _start(specs, tmp_path)
    results = {ns: _end_as_launch_does(p, 'live') for ns, p in procs.items()}
    for ns, res in results.items():
        for name, (status, text) in res.items():
            assert status == 0, f'{ns}/{name} exited {status}:\n{text[-3000:]}'
        meta = _metadata(bags[ns])
        custom = meta['custom_data']
        assert custom['gear_twin.namespace'] == f'/{ns}'
        assert 'gear_twin.mixed_sources' not in custom
        sources = json.loads(custom['gear_twin.sources'])
        assert sources[T.GRATINGS] == [f'/{ns}/gear_dynamics']
        counts = bag_counts(bags[ns])
        assert counts[T.GRATINGS] == counts[T.LTE] > 0
        from gear_twin.io.bag.reader import read_bag
        rows = [s for s in read_bag(bags[ns], [T.OPTIMIZER_STATUS])[T.OPTIMIZER_STATUS]
                .statuses('optimizer: row')]
        assert rows, (f'{ns}: no row recorded\n' + res['optimizer'][1][-2500:] +
                      res['recorder'][1][-2500:])
        want = 100.0 if ns == 'rig_a' else 300.0
        assert float(rows[-1]['values']['torque_Nm']) == want


# --------------------------------------------------------------------------- rig driver
def _driver_qos(kind: str):
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    return QoSProfile(depth=10) if kind == 'default' else qos_profile_sensor_data


@pytest.mark.parametrize('kind', ['default', 'sensor_data'])
def test_a_rig_driver_with_standard_qos_is_recorded_and_estimated(graph, tmp_path,
                                                                  kind) -> None:
    """A stand-in rig driver publishes rig/gratings with the default QoS (reliable,
    volatile, depth 10) or SensorDataQoS (best effort), joints named
    ['output_encoder', 'input_encoder'] (the estimator is told ['input_encoder',
    'output_encoder']: the order differs), 1000 samples at 10 kHz stamps with every 50th
    left out (20 dropped by the "DAQ"). The recorder adapts its subscription
    (reliability as offered, volatile) and writes the offered profile to metadata.yaml;
    the estimator gets every sent sample (980), counts the 20 missing sample periods as
    gaps, and its LTE ptp equals the injected 6" (±0.02": the mesh-order sine sampled at
    ~45 samples per mesh cycle; the issue saw 0 of 1000 with either QoS); gear-twin
    analyze reads the bag with the rig's joint names (from the recorder's metadata)."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from gear_twin.io import topics as T
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.qos import to_stamp
    from gear_twin.nodes.recorder import Recorder

    bag = tmp_path / 'rig'
    rec = graph.add(Recorder, output=str(bag), topics=[T.GRATINGS],
                    joint_names=['input_encoder', 'output_encoder'])
    est = graph.add(LteEstimatorNode, summary_period_s=0.0,
                    joint_names=['input_encoder', 'output_encoder'])
    drv = graph.add(Node, 'rig_driver')
    pub = drv.create_publisher(JointState, T.relative(T.GRATINGS), _driver_qos(kind))
    cli = drv.create_client(Trigger, 'lte_estimator/summarize')
    graph.start()
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 2, 10), \
        'recorder and estimator never matched the driver'
    sent = 0
    for k in range(1000):
        if k % 50 == 25:
            continue
        t = 1.0 + k * 1e-4
        p1 = 2 * math.pi * 10.0 * (t - 1.0)
        p2 = p1 * Z1 / Z2 + 3.0 * ARC * math.sin(Z1 * p1)
        m = JointState(name=['output_encoder', 'input_encoder'], position=[p2, p1])
        m.header.stamp = to_stamp(int(round(t * 1e9)))
        pub.publish(m)
        sent += 1
        if sent % 5 == 0:        # a driver paced like a real one (best effort drops
            graph.executor.spin_once(timeout_sec=0)   # what a flooded queue cannot hold)
    assert graph.spin_until(lambda: est.received >= sent and
                            rec.counts[T.GRATINGS] >= sent, 10), \
        (est.received, rec.counts[T.GRATINGS], sent)
    fut = cli.call_async(Trigger.Request())
    assert graph.spin_until(fut.done, 10)
    s = json.loads(fut.result().message)
    assert int(s['samples']) == sent == 980
    assert int(s['gaps']) == 20 and int(s['malformed']) == 0
    assert float(s['ptp_arcsec']) == pytest.approx(6.0, abs=0.02)
    want = 'reliable' if kind == 'default' else 'best_effort'
    # the subscription adapts on its graph poll (every 0.25 s): it gets there
    assert graph.spin_until(lambda: est.sub_gratings.policy == (want, 'volatile'), 5), \
        est.sub_gratings.policy
    rec.close()
    meta = _metadata(bag)
    topic = next(t for t in meta['topics_with_message_count']
                 if t['topic_metadata']['name'] == T.GRATINGS)
    assert topic['message_count'] == sent
    offered = topic['topic_metadata']['offered_qos_profiles']
    assert [(o['reliability'], o['durability']) for o in offered] == [(want, 'volatile')]
    assert json.loads(meta['custom_data']['gear_twin.sources'])[T.GRATINGS] == \
        ['/rig_driver']
    from gear_twin.analysis.analyze import analyze_bag      # the rig's names, from the
    lte = analyze_bag(bag, settle=0.0)['segments'][0]['lte']   # recorder's metadata
    assert lte['samples'] == sent and lte['ptp_total_arcsec'] == pytest.approx(6.0,
                                                                               abs=0.02)


def test_bad_rig_messages_are_counted_by_kind_never_used(graph) -> None:
    """Messages without names, with unknown / missing / duplicate names, a name count
    that does not match the positions, a wrong frame, NaN, a negative stamp and a 1 ns
    step (an absurd rate) are each counted under their own kind; none reaches the state:
    the LTE of the good samples equals that of the same good samples alone (exactly) and
    the node keeps running."""
    from builtin_interfaces.msg import Time
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from gear_twin.core.lte.estimator import LteEstimator
    from gear_twin.io import topics as T
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.qos import sample_qos, to_stamp

    est = graph.add(LteEstimatorNode, summary_period_s=0.0, max_rate_hz=1e6)
    drv = graph.add(Node, 'bad_driver')
    pub = drv.create_publisher(JointState, T.relative(T.GRATINGS), sample_qos())
    cli = drv.create_client(Trigger, 'lte_estimator/summarize')
    graph.start()
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 1, 10)
    good = ['pinion', 'gear']
    bad = {'no_names': ([], [1.0, 2.0], 'rig', 0), 'unknown_names': (['a', 'b'], [1.0, 2.0],
                                                                      'rig', 0),
           'missing_names': (['pinion'], [1.0], 'rig', 0),
           'duplicate_names': (['pinion', 'pinion'], [1.0, 2.0], 'rig', 0),
           'name_count': (good, [1.0], 'rig', 0), 'frame_id': (good, [1.0, 2.0], 'map', 0),
           'nonfinite': (good, [math.nan, 2.0], 'rig', 0),
           'negative_stamp': (good, [1.0, 2.0], 'rig', -1),
           'absurd_rate': (good, [1.0, 2.0], 'rig', 1)}
    ref = LteEstimator((Z1, Z2))
    n = 0
    for k in range(400):
        t_ns = 1_000_000_000 + k * 100_000
        p1 = 2 * math.pi * 10.0 * k * 1e-4
        p2 = p1 * Z1 / Z2 + 3.0 * ARC * math.sin(Z1 * p1)
        m = JointState(name=good, position=[p1, p2])
        m.header.stamp, m.header.frame_id = to_stamp(t_ns), 'rig'
        pub.publish(m)
        ref.push_sample(t_ns * 1e-9, p1, p2)
        n += 1
        if k % 40 == 20:
            for names, pos, frame, stamp in bad.values():
                b = JointState(name=names, position=pos)
                b.header.frame_id = frame
                b.header.stamp = to_stamp(t_ns + stamp) if stamp >= 0 else \
                    Time(sec=-5)
                pub.publish(b)
                n += 1
    assert graph.spin_until(lambda: est.received >= n, 10)
    fut = cli.call_async(Trigger.Request())
    assert graph.spin_until(fut.done, 10)
    s = json.loads(fut.result().message)
    for kind in bad:
        assert s[f'rejected_{kind}'] == '10', kind
    assert s['samples'] == '400' and s['malformed'] == '60'
    assert np.array_equal(est.estimator.delta, ref.delta)


# --------------------------------------------------------------------------- bag_player
def _bag_with_tf(path: Path, n: int = 3000) -> None:
    """n gratings (+ /clock) and 5 /tf messages (tf2_msgs/msg/TFMessage: in the bag
    writer's type store, not installed as a Python package here)."""
    from gear_twin.io import topics as T
    from gear_twin.io.bag.messages import clock, joint_state
    from gear_twin.io.bag.writer import BagWriter
    with BagWriter(path) as w:
        w.add_topic(T.CLOCK, T.TOPIC_TYPES[T.CLOCK])
        w.add_topic(T.GRATINGS, T.TOPIC_TYPES[T.GRATINGS])
        w.add_topic('/tf', 'tf2_msgs/msg/TFMessage')
        for i in range(n):
            t = 1_000_000 + i * 100_000
            p1 = 2 * math.pi * 10.0 * i * 1e-4
            w.write_message(T.CLOCK, t, clock(t))
            w.write_message(T.GRATINGS, t, joint_state(t, ('pinion', 'gear'),
                                                       position=(p1, p1 * Z1 / Z2)))
            if i % 600 == 0:
                w.write('/tf', t, serialize_tf())


def serialize_tf() -> bytes:
    from gear_twin.io.bag.messages import typestore
    ts = typestore()
    msg = ts.types['tf2_msgs/msg/TFMessage'](transforms=[])
    return bytes(ts.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage'))


def test_player_skips_uninstalled_types_and_drains_without_false_alarm(graph,
                                                                         tmp_path) -> None:
    """The installed bag_player on a 3000-sample bag that also holds /tf (type not
    installed): one warning naming /tf, exit 0, no "tail may be missing", and a recorder
    (a flow consumer) has every one of the 3000 samples (the issue: exit 2; after a
    complete replay a false "tail may be missing")."""
    from gear_twin.io import topics as T
    from gear_twin.nodes.recorder import Recorder

    src, out = tmp_path / 'src', tmp_path / 'out'
    _bag_with_tf(src)
    rec = graph.add(Recorder, output=str(out), topics=[T.GRATINGS])
    graph.start()
    proc = subprocess.Popen([_executable('bag_player'), '--ros-args', '-p', f'bag:={src}',
                             '-p', 'rate:=0.0', '-p', 'flow_consumers:=[recorder]',
                             '-p', 'start_delay_s:=0.3'], env=_env(), cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        graph.spin_until(lambda: proc.poll() is not None, 60)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        text, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert proc.returncode == 0, text
    assert 'starting although' not in text, text
    assert text.count('not installed') == 1 and '/tf (tf2_msgs/msg/TFMessage)' in text
    assert 'tail may be missing' not in text, text
    assert graph.spin_until(lambda: rec.counts[T.GRATINGS] >= 3000, 5)
    assert rec.close()[T.GRATINGS] == 3000


def test_recorder_re_adapts_when_a_publisher_appears_and_obeys_overrides(graph,
                                                                          tmp_path) -> None:
    """A reliable-volatile publisher first: the recorder subscribes reliable, volatile;
    a best-effort publisher joins: it re-adapts to best effort (rosbag2's least strict
    rule), both publishers are matched, and the topic is flagged as having two
    publishers. A rosbag2 override file fixes another recorder's profile (best effort,
    depth 50) whatever the publishers offer: no adaptation."""
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from gear_twin.io import topics as T
    from gear_twin.nodes.recorder import Recorder

    over = tmp_path / 'qos.yaml'
    over.write_text('/rig/gratings:\n  reliability: best_effort\n  durability: volatile\n'
                    '  depth: 50\n')
    rec = graph.add(Recorder, output=str(tmp_path / 'a'), topics=[T.GRATINGS])
    fixed = graph.add(Recorder, output=str(tmp_path / 'b'),
                      topics=[T.GRATINGS], qos_overrides_path=str(over))
    drv = graph.add(Node, 'two_publishers')
    graph.start()
    p1 = drv.create_publisher(JointState, T.relative(T.GRATINGS), QoSProfile(depth=10))
    assert graph.spin_until(lambda: rec._subs[T.GRATINGS].policy ==
                            ('reliable', 'volatile'), 5)
    p2 = drv.create_publisher(JointState, T.relative(T.GRATINGS), qos_profile_sensor_data)
    assert graph.spin_until(lambda: rec._subs[T.GRATINGS].policy ==
                            ('best_effort', 'volatile'), 5)
    assert rec._subs[T.GRATINGS].adaptations == 2       # default -> reliable -> best effort
    assert graph.spin_until(lambda: p1.get_subscription_count() >= 2 and
                            p2.get_subscription_count() >= 2, 5)
    sub = fixed._subs[T.GRATINGS]
    assert sub.policy == ('best_effort', 'volatile') and sub.qos.depth == 50
    assert sub.adaptations == 0
    assert len(rec._subs[T.GRATINGS].publisher_gids) == 2
    assert T.GRATINGS in rec.mixed_sources()             # two publishers: flagged


def test_every_node_reports_on_diagnostics(graph, tmp_path) -> None:
    """/diagnostics (diagnostic_msgs/DiagnosticArray, the rqt_robot_monitor / Foxglove
    convention) carries one status per node named '<node>: <what>' with key-values: the
    estimator's turns WARN with the refused kind after a message without names; the
    recorder's names its bag; motor_torque's counts what it published. Exact strings."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from gear_twin.io import topics as T
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.motor_torque import MotorTorque
    from gear_twin.nodes.qos import sample_qos, status_qos, to_stamp
    from gear_twin.nodes.recorder import Recorder

    graph.add(LteEstimatorNode, summary_period_s=0.0)
    graph.add(Recorder, output=str(tmp_path / 'd'), topics=[T.GRATINGS])
    graph.add(MotorTorque)
    mon = graph.add(Node, 'monitor')
    seen: dict = {}
    mon.create_subscription(DiagnosticArray, 'diagnostics', lambda m: seen.update(
        {s.name: (s.level, s.message, {kv.key: kv.value for kv in s.values})
         for s in m.status}), status_qos(10))
    pub = mon.create_publisher(JointState, T.relative(T.GRATINGS), sample_qos())
    graph.start()
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 2, 10)
    bad = JointState(position=[1.0, 2.0])
    bad.header.stamp = to_stamp(1000)
    pub.publish(bad)
    names = ('lte_estimator: LTE estimator', 'recorder: recording', 'motor_torque: status')
    assert graph.spin_until(lambda: all(n in seen for n in names) and
                            seen[names[0]][2].get('rejected_no_names') == '1', 10), seen
    level, message, values = seen['lte_estimator: LTE estimator']
    assert level == bytes([1]) and '1 samples refused' in message
    assert values['received'] == '1' and values['malformed'] == '1'
    assert seen['recorder: recording'][2]['bag'] == str(tmp_path / 'd')
    assert int(seen['motor_torque: status'][2]['published /rig/drive']) > 0
