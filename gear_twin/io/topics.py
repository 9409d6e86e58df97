"""The twin's ROS topic contract (DESIGN.md §7, refined; docs/ros-graph.md) as constants.

Plain Python (no rclpy), so that the nodes, the recorder, the bag readers and the analysis
all name the topics, their types and their field layout from one place.

=========================  ======================================  ==========================
topic                      type                                    publisher
=========================  ======================================  ==========================
``/clock``                 rosgraph_msgs/msg/Clock                 gear_dynamics, bag_player
``/rig/drive``             sensor_msgs/msg/JointState              motor_torque
``/rig/gratings``          sensor_msgs/msg/JointState              gear_dynamics (rig driver)
``/rig/gratings/block``    sensor_msgs/msg/JointState (blocks)     grating_bridge (rig DAQ)
``/rig/truth``             sensor_msgs/msg/JointState              gear_dynamics
``/rig/loa_accel``         geometry_msgs/msg/AccelStamped          gear_dynamics
``/rig/lte``               geometry_msgs/msg/PointStamped          lte_estimator
``/rig/lte/block``         sensor_msgs/msg/JointState (blocks)     lte_estimator
``/rig/lte/summary``       diagnostic_msgs/msg/DiagnosticArray     lte_estimator
``/rig/dynamics/status``   diagnostic_msgs/msg/DiagnosticArray     gear_dynamics
``/optimizer/status``      diagnostic_msgs/msg/DiagnosticArray     optimizer
``/rig/flow``              std_msgs/msg/Header                     recorder, lte_estimator
``/rig/runup``             sensor_msgs/msg/JointState (blocks)     gear_dynamics (drive line)
``/diagnostics``           diagnostic_msgs/msg/DiagnosticArray     every node
=========================  ======================================  ==========================

The names above are the *contract* names, as written in a bag. The nodes create every
publisher and subscription with the relative name (:func:`relative`: ``rig/gratings``), so
``-r __ns:=/rig_a`` moves the whole graph to ``/rig_a/rig/gratings`` … (``/clock`` too:
every node remaps it to its namespace, see ``gear_twin.nodes.names``); the recorder writes
the contract names and the namespace in the bag's metadata (``gear_twin.namespace``).

``/rig/flow`` is our refinement of the contract: a consumer that must not lose a sample
reports ``frame_id = <its node name>``, ``stamp = <stamp of the newest sample it has
processed>``; the producer (gear_dynamics, bag_player) keeps at most ``max_lag_steps``
samples ahead of the slowest consumer it was told to wait for.

>>> TOPIC_TYPES[GRATINGS]
'sensor_msgs/msg/JointState'
>>> relative(GRATINGS), contract_name('/rig_a/rig/gratings', '/rig_a')
('rig/gratings', '/rig/gratings')
"""
from __future__ import annotations

from gear_twin.io.sample_block import GRATINGS_BLOCK, GRATINGS_BLOCK_TYPE

CLOCK = '/clock'
DRIVE = '/rig/drive'
GRATINGS = '/rig/gratings'
TRUTH = '/rig/truth'
LOA_ACCEL = '/rig/loa_accel'
LTE = '/rig/lte'
LTE_SUMMARY = '/rig/lte/summary'
#: the estimator's δ for the samples of a grating block, in the block layout
#: (:mod:`gear_twin.io.sample_block`, one joint ``lte``: δ in rad of the gear)
LTE_BLOCK = '/rig/lte/block'
DYNAMICS_STATUS = '/rig/dynamics/status'
OPTIMIZER_STATUS = '/optimizer/status'
FLOW = '/rig/flow'
RUNUP = '/rig/runup'
DIAGNOSTICS = '/diagnostics'

#: topic -> ROS 2 type name (``pkg/msg/Type``)
TOPIC_TYPES: dict[str, str] = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    DRIVE: 'sensor_msgs/msg/JointState',
    GRATINGS: 'sensor_msgs/msg/JointState',
    TRUTH: 'sensor_msgs/msg/JointState',
    LOA_ACCEL: 'geometry_msgs/msg/AccelStamped',
    LTE: 'geometry_msgs/msg/PointStamped',
    GRATINGS_BLOCK: GRATINGS_BLOCK_TYPE,
    LTE_BLOCK: 'sensor_msgs/msg/JointState',
    LTE_SUMMARY: 'diagnostic_msgs/msg/DiagnosticArray',
    DYNAMICS_STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    OPTIMIZER_STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    FLOW: 'std_msgs/msg/Header',
    RUNUP: 'sensor_msgs/msg/JointState',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}

#: the topics the recorder writes by default (every twin topic except the flow reports)
RECORDED_TOPICS: tuple[str, ...] = (CLOCK, DRIVE, GRATINGS, GRATINGS_BLOCK, TRUTH,
                                    LOA_ACCEL, LTE, LTE_BLOCK, LTE_SUMMARY,
                                    DYNAMICS_STATUS, OPTIMIZER_STATUS)

#: the high-rate (one message per simulation step) streams
SAMPLE_TOPICS: tuple[str, ...] = (GRATINGS, GRATINGS_BLOCK, TRUTH, LOA_ACCEL, LTE,
                                  LTE_BLOCK)

#: joint names of the JointState topics, in order
DRIVE_NAMES = ('input', 'output')
GRATING_NAMES = ('pinion', 'gear')
TRUTH_NAMES = ('pinion', 'gear', 'loa')

#: frame_id written in every header
FRAME_ID = 'rig'

#: types whose CDR payload starts with a builtin_interfaces/Time (a Header or Clock), so
#: the stamp can be read from bytes 4..12 of the serialized message without decoding it
STAMP_FIRST_TYPES = frozenset({
    'rosgraph_msgs/msg/Clock', 'sensor_msgs/msg/JointState',
    'geometry_msgs/msg/AccelStamped', 'geometry_msgs/msg/PointStamped',
    'diagnostic_msgs/msg/DiagnosticArray', 'std_msgs/msg/Header',
})


def relative(topic: str) -> str:
    """The relative form of a contract topic (``/rig/gratings`` -> ``rig/gratings``): the
    name a node creates, resolved against its namespace."""
    return topic.lstrip('/')


def contract_name(resolved: str, namespace: str) -> str:
    """A resolved topic name without the node's ``namespace`` (``/rig_a/rig/lte`` with
    ``/rig_a`` -> ``/rig/lte``); a name outside the namespace is returned unchanged."""
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    if ns and resolved.startswith(ns + '/'):
        return resolved[len(ns):]
    return resolved
