"""The interface contract of the rig graph, as plain data (imports no ROS).

Every node, the recorder and the offline analysis take topic names, message types,
channel names, units and QoS from here; docs/interfaces.md is the same table in prose.
Topic names are relative (resolved in the node namespace, default ``/maglev``), except
``/diagnostics``, ``/clock`` and ``/parameter_events``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

DEFAULT_NAMESPACE = '/maglev'
FRAME_ID = 'maglev_rig'
LOAD_FRAME_ID = 'platform_cg'

MEASUREMENT_CHANNELS = ('y_a', 'y_b', 'i_1', 'i_2', 'i_3', 'i_4')   # m, m, A, A, A, A
STATE_CHANNELS = ('di_a', 'di_b', 'vy_a', 'vy_b', 'q_a', 'q_b', 'y_a', 'y_b')
INNOVATION_CHANNELS = ('y_a', 'y_b')                                 # m
COMMAND_CHANNELS = ('dv_a', 'dv_b')                                  # V
# the measurements a command horizon's prediction expects at its points (optional joints)
HORIZON_EXPECTED_CHANNELS = ('di_a', 'di_b', 'y_a', 'y_b')          # A, A, m, m
SENSOR_STATUS_CHANNELS = ('invalid_a', 'invalid_b', 'fault')         # 1 = yes
TRUTH_CHANNELS = ('y', 'z', 'phi', 'theta', 'psi', 'vy', 'vz', 'vphi', 'vtheta', 'vpsi',
                  'i1', 'i2', 'i3', 'i4', 'x', 'vx',   # x, vx: along the track (0 at rest)
                  'rail_a', 'rail_b', 'vrail_a', 'vrail_b')   # the sensors' rail there


@dataclass(frozen=True)
class QosSpec:
    """QoS as data: reliability, durability, history depth."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = 100
    reader_depth: int | None = None   # a loop node's reader, if shallower than the writer


@dataclass(frozen=True)
class Topic:
    name: str            # relative (namespaced) unless it starts with '/'
    msgtype: str         # ROS 2 type name as in a bag, e.g. sensor_msgs/msg/JointState
    channels: tuple[str, ...]
    units: tuple[str, ...]
    qos: QosSpec
    description: str


# History depth of the per-sample topics' writers [samples]: 5 s at 1 kHz. A reliable
# writer can only repair what is still in its history: a reader that lagged (the recorder,
# below the loop's priority on a busy machine) gets its missing samples re-sent later,
# sometimes seconds later; with 1000 (1 s) the recorder lost whole blocks for good.
SAMPLE_HISTORY = 5000
# The loop nodes' readers keep 1 s: after a stall a node works through at most that much
# backlog (the observer uses every queued measurement), so it cannot fall further behind
# on a busy machine; the recorder's reader keeps the writers' whole history.
LOOP_BACKLOG = 1000
CONTROL_QOS = QosSpec(reliable=True, transient_local=False, depth=SAMPLE_HISTORY,
                      reader_depth=LOOP_BACKLOG)

# A watcher's reader (the live viewer, maglev_tools.view): best effort and shallow, so a
# watcher that lags or stops never makes a writer re-send, and it sees the newest samples
WATCHER_QOS = QosSpec(reliable=False, transient_local=False, depth=10)

MEASUREMENT = Topic('measurement', 'sensor_msgs/msg/JointState', MEASUREMENT_CHANNELS,
                    ('m', 'm', 'A', 'A', 'A', 'A'), CONTROL_QOS,
                    'sensor positions and coil currents, one per sample, stamp = sample time')
STATE = Topic('state', 'sensor_msgs/msg/JointState', STATE_CHANNELS,
              ('A', 'A', 'm/s', 'm/s', 'A*s', 'A*s', 'm', 'm'), CONTROL_QOS,
              'observer output: the 8-state vector, stamp = the measurement it estimates')
INNOVATION = Topic('innovation', 'sensor_msgs/msg/JointState', INNOVATION_CHANNELS,
                   ('m', 'm'), CONTROL_QOS, 'observer position prediction error')
COMMAND = Topic('command', 'sensor_msgs/msg/JointState', COMMAND_CHANNELS, ('V', 'V'),
                CONTROL_QOS, 'differential voltages, stamp = the measurement they answer')
SENSOR_STATUS = Topic('sensor_status', 'sensor_msgs/msg/JointState', SENSOR_STATUS_CHANNELS,
                      ('1', '1', '1'), CONTROL_QOS,
                      'observer: position readings it did not use (coasting) and the latched '
                      'sensor fault; sent while any is set and once when all clear, stamp = '
                      'the measurement')
COMMAND_HORIZON = Topic('command_horizon', 'trajectory_msgs/msg/JointTrajectory',
                        COMMAND_CHANNELS + HORIZON_EXPECTED_CHANNELS,
                        ('V', 'V', 'A', 'A', 'm', 'm'), CONTROL_QOS,
                        'the controller\'s predicted next commands if no new measurement '
                        'came: joint_names dv_a, dv_b, then di_a, di_b, y_a, y_b (the '
                        'measurements the prediction expects at that sample; left out in '
                        'the safe state, or by a sender that has none); point j = the '
                        'sample at stamp + time_from_start (positions only); one per '
                        'command, after it, stamp = the measurement answered (empty points: '
                        'horizon off)')
PROBE = Topic('probe', 'sensor_msgs/msg/JointState', COMMAND_CHANNELS, ('V', 'V'),
              CONTROL_QOS, 'the probing signal the controller added to each command (its '
              'part of dv_a, dv_b; maglev_controller.probe), one per command while a probe '
              'is on, after it, stamp = the measurement answered')
LOAD = Topic('load', 'geometry_msgs/msg/WrenchStamped', ('force_y', 'torque_z'),
             ('N', 'N*m'), CONTROL_QOS, 'applied load, equivalent wrench at the centre of '
             'gravity, stamp = the sample it applies from')
TRUTH = Topic('truth', 'sensor_msgs/msg/JointState', TRUTH_CHANNELS,
              ('m', 'm', 'rad', 'rad', 'rad', 'm/s', 'm/s', 'rad/s', 'rad/s', 'rad/s',
               'A', 'A', 'A', 'A', 'm', 'm/s', 'm', 'm', 'm/s', 'm/s'), CONTROL_QOS,
              'simulator only: the true plant state, the centre of gravity\'s x and speed '
              'along the track, and the electromagnets\' rail (the position sensors\' '
              'target) at axes a and b, offset and rate (0 without a track)')
DIAGNOSTICS = Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', (), (),
                    QosSpec(depth=50), 'node health, counters, watchdog state')
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', (), (),
              QosSpec(depth=SAMPLE_HISTORY, reader_depth=LOOP_BACKLOG),
              'simulation time published by the plant side (sim or driver)')
PARAMETER_EVENTS = Topic('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', (), (),
                         QosSpec(depth=1000), 'parameter changes of every node')

RIG_TOPICS = (MEASUREMENT, STATE, INNOVATION, COMMAND, COMMAND_HORIZON, LOAD, TRUTH,
              SENSOR_STATUS, PROBE)

# A per-sample stream's stamps never jump further ahead than this [s]: a message stamped
# beyond is refused (an observer would otherwise predict through years of samples)
MAX_AHEAD_S = 2.0

# Who may publish each topic: the node names of the graph (maglev_tools.run.graph names its
# nodes so; tests/test_contract.py checks both agree). A node takes a topic only from the
# publishers of these nodes in its own namespace (endpoint pinning, maglev_msgs_py.node.pinning).
PLANT_NODES = ('plant_sim', 'hardware_driver')
OWNERS = {MEASUREMENT.name: PLANT_NODES, CLOCK.name: PLANT_NODES, TRUTH.name: ('plant_sim',),
          STATE.name: ('observer',), INNOVATION.name: ('observer',),
          SENSOR_STATUS.name: ('observer',), COMMAND.name: ('controller',),
          COMMAND_HORIZON.name: ('controller',), PROBE.name: ('controller',),
          LOAD.name: ('injector',)}
ALL_TOPICS = RIG_TOPICS + (DIAGNOSTICS, CLOCK, PARAMETER_EVENTS)
PLANT_NODE = {'sim': 'plant_sim', 'hardware': 'hardware_driver'}   # by a run's `plant`


def only_other_plants(plant: str) -> frozenset[str]:
    """The topics (names) that only another plant side than ``plant`` ('sim' or
    'hardware', a run's context) publishes: a run of ``plant`` has none of them (the
    truth, for the hardware); none for a plant side not known here."""
    if plant not in PLANT_NODE:
        return frozenset()
    others = set(PLANT_NODES) - {PLANT_NODE[plant]}
    return frozenset(name for name, owners in OWNERS.items() if set(owners) <= others)


_NS_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


class NamespaceError(ValueError):
    """A namespace that ROS would refuse (rcl's rules), named with the fix."""


def check_namespace(namespace: str) -> str:
    """``namespace`` if ROS accepts it as a node namespace: absolute, tokens of letters,
    digits and underscores that do not start with a digit, no empty token (``//``) and no
    trailing slash; NamespaceError otherwise."""
    if not isinstance(namespace, str) or not namespace.startswith('/'):
        raise NamespaceError(f'namespace {namespace!r} must be absolute (start with "/"), '
                             f'e.g. {DEFAULT_NAMESPACE}')
    if namespace == '/':
        return namespace
    for token in namespace[1:].split('/'):
        if not _NS_TOKEN.fullmatch(token):
            what = ('an empty part ("//" or a trailing "/")' if not token else
                    f'the part {token!r} (letters, digits and "_", not starting with a digit)')
            raise NamespaceError(f'namespace {namespace!r} has {what}; e.g. {DEFAULT_NAMESPACE} '
                                 f'or /lab/rig_2')
    return namespace


def resolve(topic: Topic, namespace: str = DEFAULT_NAMESPACE) -> str:
    """Absolute topic name in ``namespace``."""
    if topic.name.startswith('/'):
        return topic.name
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{topic.name}'
