"""A real rig's bag analyses: a bag as a plain ``ros2 bag record`` of the rig's topics
writes it (here written with the ``rosbags`` library: no gear_twin metadata, the rig's own
joint names) is analysed with ``gear-twin analyze --joints NAME1,NAME2``; without the
option the one-line error says what to give. No ROS needed.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_twin.cli.commands.analyze import joint_names
from gear_twin.errors import GearTwinError

Z1, Z2 = 22, 59
ARC = math.pi / 648000
NAMES = ['output_encoder', 'input_encoder']       # the rig's order: gear first


def _plain_bag(path: Path, n: int = 4000, fs: float = 10_000.0) -> None:
    """/rig/gratings (JointState, the rig's names, gear first), 10 rev/s of the pinion,
    3" mesh-order LTE amplitude, written by rosbags as ros2 bag record would (MCAP)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types['sensor_msgs/msg/JointState']
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    t = 2.0 + np.arange(n) / fs
    p1 = 2 * math.pi * 10.0 * (t - t[0])
    p2 = p1 * Z1 / Z2 + 3.0 * ARC * np.sin(Z1 * p1)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection('/rig/gratings', 'sensor_msgs/msg/JointState', typestore=ts)
        for k in range(n):
            ns = int(round(t[k] * 1e9))
            msg = JointState(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9),
                                           frame_id='rig'),
                             name=NAMES, position=np.array([p2[k], p1[k]]),
                             velocity=np.zeros(0), effort=np.zeros(0))
            w.write(conn, ns, ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def _analyze(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'gear_twin.cli.main', 'analyze', *args],
                          capture_output=True, text=True, timeout=300)


def test_a_plain_ros2_bag_record_of_a_rig_analyses_with_joints(tmp_path) -> None:
    """With --joints input_encoder,output_encoder the LTE is the injected 6" ptp per mesh
    cycle (±0.02": the sine at 45 samples per mesh cycle) over all 4000 samples; without
    it, exit 2 and one line naming the bag's names and the option."""
    bag = tmp_path / 'plain'
    _plain_bag(bag)
    res = _analyze(str(bag), '--joints', 'input_encoder,output_encoder', '--settle', '0',
                   '--json')
    assert res.returncode == 0, res.stderr
    lte = json.loads(res.stdout)['segments'][0]['lte']
    assert lte['samples'] == 4000
    assert lte['ptp_arcsec'] == pytest.approx(6.0, abs=0.02)
    bad = _analyze(str(bag))
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    line = bad.stderr.strip().splitlines()[-1]
    assert line.startswith('gear-twin: error:') and '--joints' in line and \
        'output_encoder' in line


@pytest.mark.parametrize('value', ['a', 'a,a', 'a,', ',b', 'a,b,c'])
def test_bad_joints_are_refused_in_one_line(value) -> None:
    """--joints needs exactly two different non-empty names."""
    with pytest.raises(GearTwinError, match='--joints'):
        joint_names(value)
