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


def _plain_bag(path: Path, n: int = 4000, fs: float = 10_000.0, *, blocks: int = 0,
               gap: tuple[int, int] | None = None) -> None:
    """/rig/gratings (JointState, the rig's names, gear first), 10 rev/s of the pinion,
    3" mesh-order LTE amplitude, written by rosbags as ros2 bag record would (MCAP).
    ``blocks`` > 0: /rig/gratings/block instead, that many samples per block (sequence
    numbers in effort); ``gap`` = (start, length): those samples lost, and the gear angle
    after them one revolution off (a counter unwrapped across the loss)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types['sensor_msgs/msg/JointState']
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    t = 2.0 + np.arange(n) / fs
    p1 = 2 * math.pi * 10.0 * (t - t[0])
    p2 = p1 * Z1 / Z2 + 3.0 * ARC * np.sin(Z1 * p1)
    keep = np.arange(n)
    if gap is not None:
        keep = keep[(keep < gap[0]) | (keep >= gap[0] + gap[1])]
        p2 = p2 + np.where(np.arange(n) >= gap[0], 2 * math.pi, 0.0)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        if blocks:
            from gear_twin.io.sample_block import pack
            conn = w.add_connection('/rig/gratings/block', 'sensor_msgs/msg/JointState',
                                    typestore=ts)
            runs = np.split(keep, np.flatnonzero(np.diff(keep) > 1) + 1)
            for run in runs:            # a block never spans the gap
                for a in range(0, run.size, blocks):
                    k = run[a:a + blocks]
                    stamp, pos, vel, eff = pack(t[k], np.column_stack([p2[k], p1[k]]), k)
                    ns = int(round(stamp * 1e9))
                    msg = JointState(header=Header(stamp=Time(sec=ns // 10**9,
                                                              nanosec=ns % 10**9),
                                                   frame_id='rig'),
                                     name=NAMES, position=pos, velocity=vel, effort=eff)
                    w.write(conn, ns, ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
            return
        conn = w.add_connection('/rig/gratings', 'sensor_msgs/msg/JointState', typestore=ts)
        for k in keep:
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


@pytest.mark.parametrize('blocks', [0, 250])
def test_a_rig_bag_with_a_loss_gives_the_true_lte(tmp_path, blocks) -> None:
    """Per-sample messages or blocks of 250 (sequence numbers), 1500 samples lost and
    the gear angle one revolution off after the loss: analyze cuts at the gap (stamps /
    sequence numbers), warns, and gives the injected 6" (±0.02") from the longest
    gap-free stretch (without the cut the revolution enters δ: ~1.3e6")."""
    bag = tmp_path / 'gap'
    _plain_bag(bag, n=6000, blocks=blocks, gap=(1000, 1500))
    res = _analyze(str(bag), '--joints', 'input_encoder,output_encoder', '--settle', '0',
                   '--json')
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    seg = out['segments'][0]
    assert seg['lte_gaps'] == 1 and seg['lte']['samples'] == 3500
    assert seg['lte']['ptp_arcsec'] == pytest.approx(6.0, abs=0.02)
    assert any('gap-free' in w for w in out['warnings'])


@pytest.mark.parametrize('value', ['a', 'a,a', 'a,', ',b', 'a,b,c'])
def test_bad_joints_are_refused_in_one_line(value) -> None:
    """--joints needs exactly two different non-empty names."""
    with pytest.raises(GearTwinError, match='--joints'):
        joint_names(value)


def test_every_node_prints_its_version() -> None:
    """``<node> --version`` prints '<node> (gear_twin <version>)' and exits 0 without
    starting ROS (every console script of setup.py but gear-twin)."""
    import gear_twin
    from gear_twin.nodes.spin import own_arguments
    text = (Path(__file__).resolve().parents[1] / 'setup.py').read_text()
    nodes = [line.split('=')[0].strip(" '") for line in text.splitlines()
             if 'gear_twin.nodes.' in line and ':main' in line]
    assert len(nodes) >= 7
    for name in nodes:
        module = next(line for line in text.splitlines() if line.strip(" '").startswith(
            name + ' ')).split('=')[1].split(':')[0].strip()
        res = subprocess.run([sys.executable, '-c', f'import sys; from {module} import '
                              f'main; main(["{name}", "--version"])'],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr
        assert res.stdout == f'{name} (gear_twin {gear_twin.__version__})\n'
    assert own_arguments(['x', '--version', '--ros-args', '-p', 'a:=1']) == ['--version']
    assert own_arguments(['--ros-args', '--version']) == []
