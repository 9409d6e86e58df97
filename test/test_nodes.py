"""The gear_twin nodes with real rclpy / Fast DDS (loopback-only namespace): parameter
validation, the recorder (counts, decoders, SIGINT / SIGTERM in a separate process), the
bag player, the motor programme, the dynamics rebuilding its TVMS, the estimator's
rejection of bad samples, and the flow control. Every wait is bounded."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]


class Graph:
    """Nodes in one private context and executor; ``spin_until`` with a deadline."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context

        from gear_twin.runtime.rosenv import ensure_localhost_discovery

        assert ensure_localhost_discovery() == 'LOCALHOST'
        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.nodes = []
        self.executor = None

    def add(self, cls, name: str | None = None, **params):
        from rclpy.parameter import Parameter

        from gear_twin.nodes.rig import _parameter
        kw = {'context': self.ctx,
              'parameter_overrides': [_parameter(Parameter, k, v) for k, v in params.items()]}
        node = cls(name, **kw) if name else cls(**kw)
        self.nodes.append(node)
        if self.executor is not None:
            self.executor.add_node(node)
        return node

    def start(self):
        from gear_twin.nodes.spin import make_executor
        self.executor = make_executor(self.ctx)
        for n in self.nodes:
            self.executor.add_node(n)
        return self

    def spin_until(self, pred, timeout: float = 10.0) -> bool:
        if self.executor is None:
            self.start()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(pred())

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        for n in self.nodes:
            close = getattr(n, 'close', None)
            if close:
                close()
        if self.executor is not None:
            self.executor.shutdown()
        for n in self.nodes:
            n.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def _plain(graph, name):
    from rclpy.node import Node
    return graph.add(Node, name)


# --------------------------------------------------------------------------- parameters
def _bad_values(tmp_path):
    from gear_twin.nodes.bag_player import BagPlayer
    from gear_twin.nodes.gear_dynamics import GearDynamics
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.motor_torque import MotorTorque
    from gear_twin.nodes.optimizer import Optimizer
    from gear_twin.nodes.recorder import Recorder
    return [
        (MotorTorque, {}, [
            ('torque_Nm', 5000.0, 'out of range'), ('speed_rpm', -1.0, 'out of range'),
            ('publish_rate_hz', 0.0, 'out of range'),
            ('program_torques_Nm', [100.0, 3000.0], 'every value must be in [0, 2000]'),
            ('program_speeds_rpm', [100.0], 'same length'),
            ('program_dwell_s', ['x'], "program_dwell_s contains 'x'")]),
        (GearDynamics, {'flow_consumers': []}, [
            ('steps_per_mesh', 4, 'out of range'), ('modification_a', 0.5, 'out of range'),
            ('modification_b', 0.5, 'admits b <='), ('scheme', 'scheme9', 'not defined'),
            ('helix_projection', 'sideways', 'must be one of base, reference'),
            ('grating_accuracy_arcsec', -1.0, 'out of range'),
            ('mesh_damping_ratio', 1.5, 'out of range'),
            ('config_file', '/no/such.yaml', 'config_file')]),
        (LteEstimatorNode, {}, [
            ('summary_period_s', -1.0, 'out of range'),
            ('flow_report_every', 0, 'out of range'),
            ('mesh_harmonics', 9, 'read-only')]),
        (Optimizer, {}, [
            ('loads_Nm', [100.0, -5.0], 'every value must be in [0.1, 2000] N m'),
            ('speeds_rpm', [], 'must not be empty'),
            ('modifications', [0.01], 'a, b pairs'), ('schemes', ['nope'], 'not defined'),
            ('mode', 'fast', 'must be one of'), ('settle_tol', 2.0, 'out of range')]),
        (Recorder, {'output': str(tmp_path / 'pv')}, [
            ('flush_period_s', 0.0, 'out of range'),
            ('compression', 'none', 'read-only'),
            ('flow_topics', [1, 2], 'list of string')]),
        (BagPlayer, {'bag': str(_grating_bag(tmp_path / 'pvbag', n=10) and
                                tmp_path / 'pvbag')}, [
            ('rate', -1.0, 'out of range'), ('max_lag_steps', 0, 'out of range'),
            ('flow_consumers', [3], 'list of string'), ('bag', 'x', 'read-only')]),
    ]


def test_parameter_validation_rejects_bad_values_with_a_reason(graph, tmp_path) -> None:
    """Every node refuses out-of-range / malformed updates, the reason names the
    parameter's limit; the value in force is unchanged."""
    from rclpy.parameter import Parameter

    from gear_twin.nodes.rig import _parameter
    for cls, overrides, cases in _bad_values(tmp_path):
        node = graph.add(cls, **overrides)
        for name, value, fragment in cases:
            before = node.get_parameter(name).value
            res = node.set_parameters([_parameter(Parameter, name, value)])[0]
            assert not res.successful, (cls.__name__, name, value)
            assert fragment in res.reason, (cls.__name__, name, res.reason)
            assert node.get_parameter(name).value == before


def test_rejection_reason_arrives_over_the_parameter_service(graph) -> None:
    """The same validation through /motor_torque/set_parameters over DDS."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from gear_twin.nodes.motor_torque import MotorTorque
    graph.add(MotorTorque)
    client_node = _plain(graph, 'param_client')
    cli = client_node.create_client(SetParameters, '/motor_torque/set_parameters')
    graph.start()
    assert graph.spin_until(cli.service_is_ready, 10)
    req = SetParameters.Request(parameters=[
        Parameter('torque_Nm', value=2500.0).to_parameter_msg(),
        Parameter('torque_Nm', value=250.0).to_parameter_msg()])
    fut = cli.call_async(req)
    assert graph.spin_until(fut.done, 10)
    bad, good = fut.result().results
    assert not bad.successful and 'out of range' in bad.reason and '2000' in bad.reason
    assert good.successful


def test_out_of_range_override_at_start_up_is_refused() -> None:
    """A params-file / launch override outside the range (descriptor) or refused by the
    node's own validation stops the node from starting, naming the parameter."""
    from rclpy.exceptions import InvalidParameterValueException

    from gear_twin.nodes.motor_torque import MotorTorque
    from gear_twin.errors import GearTwinError
    from gear_twin.nodes.gear_dynamics import GearDynamics
    from gear_twin.nodes.optimizer import Optimizer
    g = Graph()
    try:
        with pytest.raises(InvalidParameterValueException, match='torque_Nm.*out of range'):
            g.add(MotorTorque, torque_Nm=-3.0)
        # the nodes' own checks run on the start-up values too (not only on updates)
        with pytest.raises(GearTwinError, match='program_torques_Nm'):
            g.add(MotorTorque, program_torques_Nm=[-5.0], program_speeds_rpm=[14.0],
                  program_dwell_s=[1.0])
        with pytest.raises(GearTwinError, match="mode = 'bogus'"):
            g.add(Optimizer, mode='bogus')
        with pytest.raises(GearTwinError, match='loads_Nm'):
            g.add(Optimizer, loads_Nm=[0.0])
        with pytest.raises(GearTwinError, match="did you mean 'scheme1'"):
            g.add(GearDynamics, scheme='schem1', flow_consumers=[])
    finally:
        g.close()


# --------------------------------------------------------------------------- recorder
def test_recorder_records_every_message(graph, tmp_path) -> None:
    """3000 grating samples + 50 diagnostics + 30 clock ticks published as fast as rclpy
    can, reliable QoS: the bag holds exactly what was published (AnyReader index,
    metadata.yaml and the mcap-ros2-support decoder), bag time = header stamp."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from gear_twin.io.bag.reader import bag_counts, mcap_ros2_counts, read_bag
    from gear_twin.io import topics as T
    from gear_twin.nodes.diagnostics import diagnostic
    from gear_twin.nodes.qos import clock_qos, sample_qos, status_qos, to_stamp
    from gear_twin.nodes.recorder import Recorder

    bag = tmp_path / 'rec'
    rec = graph.add(Recorder, output=str(bag))
    pub_node = _plain(graph, 'test_publisher')
    pg = pub_node.create_publisher(JointState, T.GRATINGS, sample_qos())
    pd = pub_node.create_publisher(DiagnosticArray, T.LTE_SUMMARY, status_qos())
    pc = pub_node.create_publisher(Clock, T.CLOCK, clock_qos())
    graph.start()
    assert graph.spin_until(lambda: pg.get_subscription_count() >= 1 and
                            pd.get_subscription_count() >= 1 and
                            pc.get_subscription_count() >= 1, 10)
    msg = JointState(name=['pinion', 'gear'])
    for i in range(3000):
        msg.header.stamp = to_stamp(1_000_000 + 1000 * i)
        msg.position = [i * 1e-3, i * 2e-3]
        pg.publish(msg)
        if i % 100 == 0:
            pc.publish(Clock(clock=to_stamp(1_000_000 + 1000 * i)))
        if i % 60 == 0:
            pd.publish(diagnostic(1_000_000 + 1000 * i, 'x', [('i', i)]))
        if i % 500 == 0:
            graph.spin_for(0.001)
    want = {T.GRATINGS: 3000, T.CLOCK: 30, T.LTE_SUMMARY: 50}
    assert graph.spin_until(lambda: all(rec.counts[t] == n for t, n in want.items()), 20)
    counts = rec.close()
    assert {t: counts[t] for t in want} == want
    assert all(counts[t] == 0 for t in counts if t not in want)
    assert bag_counts(bag)[T.GRATINGS] == 3000
    assert mcap_ros2_counts(bag) == want
    g = read_bag(bag, [T.GRATINGS])[T.GRATINGS]
    assert np.array_equal(g.log_time_ns, 1_000_000 + 1000 * np.arange(3000))
    assert np.allclose(g.field('position')[:, 1], 2e-3 * np.arange(3000))


def _node_process(module: str, params: dict, tmp_path: Path) -> subprocess.Popen:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    args = [sys.executable, '-m', module, '--ros-args']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    return subprocess.Popen(args, env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_recorder_process_finalises_the_bag_on_a_signal(graph, tmp_path, sig) -> None:
    """``python -m gear_twin.nodes.recorder`` (the console script's code) records 500
    samples; SIGINT / SIGTERM ends it with exit status 0 and a complete bag:
    metadata.yaml with the count, readable by both decoders."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header

    from gear_twin.io.bag.reader import bag_counts, mcap_ros2_counts
    from gear_twin.io import topics as T
    from gear_twin.nodes.qos import from_stamp, sample_qos, status_qos, to_stamp

    bag = tmp_path / 'sig'
    proc = _node_process('gear_twin.nodes.recorder',
                         {'output': str(bag), 'flush_period_s': 0.2}, tmp_path)
    try:
        node = _plain(graph, 'sig_publisher')
        pub = node.create_publisher(JointState, T.GRATINGS, sample_qos())
        progress = []
        node.create_subscription(Header, T.FLOW, lambda m: progress.append(
            from_stamp(m.stamp)) if m.frame_id == 'recorder' else None, status_qos(100))
        graph.start()
        assert graph.spin_until(lambda: pub.get_subscription_count() >= 1, 20), \
            'the recorder process never subscribed'
        msg = JointState(name=['pinion', 'gear'])
        for i in range(500):
            msg.header.stamp = to_stamp(1000 * (i + 1))
            msg.position = [float(i), float(i)]
            pub.publish(msg)
        assert graph.spin_until(lambda: progress and max(progress) >= 500_000, 20)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert proc.returncode == 0, out
    assert (bag / 'metadata.yaml').is_file(), out
    assert bag_counts(bag)[T.GRATINGS] == 500
    assert mcap_ros2_counts(bag)[T.GRATINGS] == 500


# --------------------------------------------------------------------------- player
def _grating_bag(path: Path, n: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 'measured' bag: /clock + /rig/gratings of a pinion at 600 rpm, δ at mesh order."""
    from gear_twin.io.bag.messages import clock, joint_state
    from gear_twin.io.bag.writer import BagWriter
    from gear_twin.io import topics as T
    k = np.arange(n)
    t_ns = 1_000_000 + k * 500_000                    # 2 kHz for 1 s
    p1 = 20 * math.pi * (t_ns * 1e-9)
    p2 = p1 * 22 / 59 + 2e-6 * np.sin(22 * p1)
    with BagWriter(path) as w:
        w.add_topic(T.CLOCK, T.TOPIC_TYPES[T.CLOCK])
        w.add_topic(T.GRATINGS, T.TOPIC_TYPES[T.GRATINGS])
        for i in range(n):
            w.write_message(T.CLOCK, int(t_ns[i]), clock(int(t_ns[i])))
            w.write_message(T.GRATINGS, int(t_ns[i]), joint_state(
                int(t_ns[i]), T.GRATING_NAMES, position=(p1[i], p2[i])))
    return t_ns, p1, p2


def test_player_replays_a_bag_into_the_estimator_and_a_new_recording(graph, tmp_path):
    """bag_player (rate 0, flow-controlled) -> lte_estimator + recorder: every sample
    arrives, the estimator's δ equal the core estimator's on the same angles (exactly:
    the CDR doubles are passed unchanged), the player's /clock drives sim time."""
    from gear_twin.io.bag.reader import read_bag
    from gear_twin.io import topics as T
    from gear_twin.core.lte.estimator import LteEstimator
    from gear_twin.nodes.bag_player import BagPlayer
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.recorder import Recorder

    src = tmp_path / 'measured'
    t_ns, p1, p2 = _grating_bag(src)
    out = tmp_path / 'replayed'
    rec = graph.add(Recorder, output=str(out), use_sim_time=True,
                    topics=[T.CLOCK, T.GRATINGS, T.LTE])
    est = graph.add(LteEstimatorNode, use_sim_time=True, summary_period_s=0.0)
    player = graph.add(BagPlayer, bag=str(src), rate=0.0, start_delay_s=0.3,
                       flow_consumers=['lte_estimator', 'recorder'], max_lag_steps=300)
    graph.start()
    assert graph.spin_until(lambda: player.finished.done(), 30)
    assert graph.spin_until(lambda: rec.counts[T.LTE] == t_ns.size, 10)
    counts = rec.close()
    assert counts[T.GRATINGS] == t_ns.size and counts[T.LTE] == t_ns.size
    assert counts[T.CLOCK] == player.published[T.CLOCK] > 0
    ref = LteEstimator((22, 59))
    _, d = ref.push(t_ns * 1e-9, p1, p2)
    lte = read_bag(out, [T.LTE])[T.LTE]
    assert np.array_equal(lte.field('x'), d)
    assert est.get_clock().now().nanoseconds == int(t_ns[-1])


def test_player_paces_at_the_chosen_rate(graph, tmp_path) -> None:
    """A 1 s bag at rate 4 takes about 0.25 s of wall time (bounds 0.2 - 1.5 s: a loaded
    2-core machine may be slow, it may never be early)."""
    from gear_twin.nodes.bag_player import BagPlayer

    src = tmp_path / 'm'
    _grating_bag(src)
    player = graph.add(BagPlayer, bag=str(src), rate=4.0, start_delay_s=0.0)
    graph.start()
    t0 = time.monotonic()
    assert graph.spin_until(lambda: player.done, 10)
    wall = time.monotonic() - t0
    assert 0.2 <= wall <= 1.5, wall


# --------------------------------------------------------------------------- motor
def test_motor_programme_ramps_dwells_and_ripples(graph) -> None:
    """Programme 100 N m / 1000 rpm then 200 N m / 2000 rpm, ramps 500 N m/s and
    5000 rpm/s, dwell 0.3 s, on a simulated clock of 5 ms ticks: the torque passes 150 N m
    0.1 s after leaving 100 N m (500 N m/s), ends at 200 N m, brake = i12 · drive, gear
    speed = pinion / i12; the ripple (order 2, 5 N m) oscillates around the set-point."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from gear_twin.io import topics as T
    from gear_twin.nodes.qos import clock_qos, from_stamp, status_qos, to_stamp
    from gear_twin.nodes.motor_torque import MotorTorque

    motor = graph.add(MotorTorque, use_sim_time=True, torque_Nm=100.0, speed_rpm=1000.0,
                      torque_ramp_Nm_per_s=500.0, speed_ramp_rpm_per_s=5000.0,
                      program_torques_Nm=[100.0, 200.0], program_speeds_rpm=[1000.0, 2000.0],
                      program_dwell_s=[0.3, 0.3], publish_rate_hz=200.0,
                      ripple_order=2.0, ripple_amplitude_Nm=5.0)
    node = _plain(graph, 'clock_and_listener')
    clock = node.create_publisher(Clock, T.CLOCK, clock_qos())
    got = []
    node.create_subscription(JointState, T.DRIVE, lambda m: got.append(
        (from_stamp(m.header.stamp) * 1e-9, list(m.velocity), list(m.effort))),
        status_qos())
    graph.start()
    assert graph.spin_until(lambda: clock.get_subscription_count() >= 1 and got, 10)
    for k in range(1, 241):                          # 1.2 s of simulated time
        clock.publish(Clock(clock=to_stamp(k * 5_000_000)))
        graph.spin_until(lambda: got and got[-1][0] >= k * 0.005 - 1e-9, 2)
    assert motor.program_done
    t = np.array([g[0] for g in got])
    eff = np.array([g[2] for g in got])
    vel = np.array([g[1] for g in got])
    i12 = 59 / 22
    mean_t = eff[:, 1] / i12                         # brake carries the ripple-free torque
    assert mean_t[-1] == pytest.approx(200.0)
    assert np.allclose(vel[:, 1], vel[:, 0] / i12)
    assert vel[-1, 0] == pytest.approx(2000 * math.pi / 30)
    rising = (mean_t > 100.0 + 1e-9) & (mean_t < 200.0 - 1e-9)
    ts = t[rising]
    slope = np.polyfit(ts, mean_t[rising], 1)[0]
    assert slope == pytest.approx(500.0, rel=0.02)
    ripple = eff[:, 0] - mean_t
    assert 0 < np.max(np.abs(ripple)) <= 5.0 + 1e-9
    assert np.max(ripple) > 3.0 and np.min(ripple) < -3.0


# --------------------------------------------------------------------------- dynamics
def test_dynamics_rebuilds_the_tvms_when_the_modification_changes(graph) -> None:
    """scheme1 -> scheme2 -> custom (a, b) -> mesh damping change: each change is applied
    before the next step (new op_id, the TVMS / model build counters), stamps stay
    strictly increasing, and the status carries the harmonic-balance RMS of the new
    operating point."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from gear_twin.io import topics as T
    from gear_twin.nodes.diagnostics import values_dict
    from gear_twin.nodes.qos import from_stamp, sample_qos, status_qos
    from gear_twin.nodes.gear_dynamics import GearDynamics

    dyn = graph.add(GearDynamics, drive_source='parameters', torque_Nm=200.0,
                    speed_rpm=5000.0, flow_consumers=[], batch_steps=96,
                    real_time_factor=0.02, scheme='scheme1')
    node = _plain(graph, 'dyn_listener')
    status, stamps = [], []
    node.create_subscription(DiagnosticArray, T.DYNAMICS_STATUS, lambda m: status.extend(
        values_dict(s) for s in m.status if s.name == 'gear_dynamics: mesh period'),
        status_qos())
    node.create_subscription(JointState, T.GRATINGS, lambda m: stamps.append(
        from_stamp(m.header.stamp)), sample_qos())
    graph.start()
    assert graph.spin_until(lambda: len(status) >= 3, 20)
    first = status[-1]
    assert first['scheme'] == 'scheme1'
    for change, check in (
            ({'scheme': 'scheme2'}, lambda v: v['scheme'] == 'scheme2'),
            ({'scheme': '', 'modification_a': 0.005, 'modification_b': 0.002},
             lambda v: v['scheme'] == 'custom' and float(v['modification_a']) == 0.005),
            ({'mesh_damping_ratio': 0.05}, lambda v: int(v['model_builds']) == 2)):
        res = dyn.set_parameters_atomically([Parameter(k, value=v) for k, v in change.items()])
        assert res.successful, res.reason
        n0 = len(status)
        assert graph.spin_until(lambda: len(status) > n0 + 1 and check(status[-1]), 20)
    last = status[-1]
    assert int(last['tvms_builds']) == 3
    assert int(last['op_id']) > int(first['op_id'])
    assert float(last['rms_accel_hb_m_s2']) > 0
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_flow_control_keeps_the_producer_within_its_window(graph) -> None:
    """gear_dynamics waits for a flow consumer: nothing before its first report, never
    more than max_lag_steps samples beyond the last reported stamp."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header

    from gear_twin.io import topics as T
    from gear_twin.nodes.qos import from_stamp, sample_qos, status_qos, to_stamp
    from gear_twin.nodes.gear_dynamics import GearDynamics

    graph.add(GearDynamics, drive_source='parameters', torque_Nm=200.0, speed_rpm=5000.0,
              flow_consumers=['slow_consumer'], max_lag_steps=100, batch_steps=30)
    node = _plain(graph, 'slow_consumer')
    got = []
    node.create_subscription(JointState, T.GRATINGS, lambda m: got.append(
        from_stamp(m.header.stamp)), sample_qos())
    flow = node.create_publisher(Header, T.FLOW, status_qos(100))
    graph.start()
    graph.spin_for(0.5)
    assert got == []                                   # not ready: nothing published
    flow.publish(Header(frame_id='slow_consumer', stamp=to_stamp(0)))
    assert graph.spin_until(lambda: len(got) >= 100, 10)
    graph.spin_for(0.5)
    assert len(got) == 100
    flow.publish(Header(frame_id='slow_consumer', stamp=to_stamp(got[59])))
    assert graph.spin_until(lambda: len(got) >= 160, 10)
    graph.spin_for(0.5)
    assert len(got) == 160


# --------------------------------------------------------------------------- estimator
def test_estimator_node_rejects_bad_samples_and_reports_them(graph) -> None:
    """NaN, too-short, duplicate and out-of-order samples on /rig/gratings: no /rig/lte
    for them, counted in the summary (~/summarize returns it as JSON)."""
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from gear_twin.io import topics as T
    from gear_twin.nodes.qos import sample_qos, to_stamp
    from gear_twin.nodes.lte_estimator import LteEstimatorNode

    graph.add(LteEstimatorNode, summary_period_s=0.0)
    node = _plain(graph, 'feeder')
    pub = node.create_publisher(JointState, T.GRATINGS, sample_qos())
    lte = []
    node.create_subscription(PointStamped, T.LTE, lambda m: lte.append(m.point.y),
                             sample_qos())
    cli = node.create_client(Trigger, '/lte_estimator/summarize')
    graph.start()
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 1 and
                            cli.service_is_ready(), 10)
    good = 0
    for i in range(1, 201):
        m = JointState(name=['pinion', 'gear'])
        m.header.stamp = to_stamp(1000 * i)
        m.position = [i * 1e-3, i * 1e-3 * 22 / 59]
        pub.publish(m)
        good += 1
        if i % 40 == 0:
            for stamp, pos in ((1000 * i, [1.0, 2.0]), (1000 * i - 500, [1.0, 2.0]),
                               (1000 * i + 1, [math.nan, 2.0]), (1000 * i + 2, [1.0])):
                b = JointState(name=['pinion', 'gear'])
                b.header.stamp = to_stamp(stamp)
                b.position = pos
                pub.publish(b)
    assert graph.spin_until(lambda: len(lte) == good, 10)
    fut = cli.call_async(Trigger.Request())
    assert graph.spin_until(fut.done, 10)
    s = json.loads(fut.result().message)
    assert (s['rejected_duplicate'], s['rejected_out_of_order'],
            s['rejected_nonfinite'], s['rejected_name_count']) == ('5', '5', '5', '5')
    assert s['samples'] == str(good) and s['malformed'] == '5'
    assert max(abs(x) for x in lte) < 1e-6


def test_stamp_is_read_from_rclpy_serialized_bytes() -> None:
    """The recorder takes the bag time from the serialized header without decoding."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from gear_twin.io.bag.messages import stamp_ns_from_cdr
    from gear_twin.nodes.qos import to_stamp
    m = JointState(name=['pinion', 'gear'], position=[1.5, -2.25])
    m.header.stamp = to_stamp(42_000_000_007)
    assert stamp_ns_from_cdr(serialize_message(m)) == 42_000_000_007
