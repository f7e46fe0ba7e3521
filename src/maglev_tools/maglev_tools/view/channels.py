"""What the live viewer serves, described once (imports no ROS): its channels, their
schemas and units. The viewer (:mod:`maglev_tools.nodes.viewer`), the replay of a bag
(:mod:`.replay`), the shipped Foxglove layout (:mod:`.layout`) and the tests take every
name from here.

Two kinds of channel:

* **the rig's own topics, passed through** under their contract names with their ROS 2
  schemas (``ros2msg``, the text a bag's MCAP carries) and CDR bytes as published, so a
  Foxglove panel reads ``/maglev/measurement.position[0]`` alike live and in a recorded
  bag. The per-sample ones are decimated to the viewer's rate; events and diagnostics
  pass whole.
* **the viewer's own channels** (JSON, named fields, SI units), what a person needs beside
  the data and the bag does not carry as a topic: the zero-power rest predicted for the
  load being applied, the command limits, the loop timing from the nodes' diagnostics and
  the run context.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache

from maglev_msgs_py import contract as c


@dataclass(frozen=True)
class PassThrough:
    """A contract topic the viewer serves as published; ``every``: each message (events,
    diagnostics), else decimated to the viewer's rate by the sample stamp."""

    topic: c.Topic
    every: bool = False

    def name(self, namespace: str = c.DEFAULT_NAMESPACE) -> str:
        return c.resolve(self.topic, namespace)


PASS_THROUGH = (
    PassThrough(c.MEASUREMENT), PassThrough(c.STATE), PassThrough(c.INNOVATION),
    PassThrough(c.COMMAND), PassThrough(c.LOAD), PassThrough(c.TRUTH),
    PassThrough(c.SENSOR_STATUS, every=True), PassThrough(c.DIAGNOSTICS, every=True),
    PassThrough(c.PARAMETER_EVENTS, every=True),
)
# not served: the command horizon (150 points a sample, for the plant's own use), the probe
# (its effect is in the command) and /clock (the stamps carry the sample time)


def pass_through(plant: str | None = None) -> tuple[PassThrough, ...]:
    """The pass-through topics a graph whose plant side is ``plant`` ('sim' or 'hardware',
    as a run's context says; None: not known, every one) publishes: the truth only with the
    simulator (``contract.OWNERS``), so a hardware run shows no channel that stays empty."""
    if plant is None:
        return PASS_THROUGH
    absent = c.only_other_plants(plant)
    return tuple(p for p in PASS_THROUGH if p.topic.name not in absent)


@dataclass(frozen=True)
class Field:
    name: str
    kind: str          # JSON Schema type: number, string, object
    unit: str
    description: str


@dataclass(frozen=True)
class ViewChannel:
    """One of the viewer's own channels (JSON): ``name`` relative to the namespace."""

    name: str
    title: str
    fields: tuple[Field, ...]
    description: str
    open_fields: bool = False      # keys not known in advance (timing: one per node)

    def resolved(self, namespace: str = c.DEFAULT_NAMESPACE) -> str:
        ns = namespace.rstrip('/')
        return f'{ns}/{self.name}'

    @property
    def schema_name(self) -> str:
        return f'maglev_view/{self.title}'

    def json_schema(self) -> dict:
        props = {f.name: {'type': f.kind, 'description': f'{f.description} [{f.unit}]'
                          if f.unit else f.description} for f in self.fields}
        schema = {'title': self.schema_name, 'description': self.description,
                  'type': 'object', 'properties': props}
        if self.open_fields:
            schema['additionalProperties'] = {
                'type': 'object', 'additionalProperties': {'type': 'number'}}
        return schema

    def field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)


SAMPLE_TIME = Field('sample_time', 'number', 's', 'sample time of the message it comes from '
                    '(the stamp, sim time from 0)')

ZERO_POWER = ViewChannel('view/zero_power', 'ZeroPower', (
    SAMPLE_TIME,
    Field('force_y', 'number', 'N', 'lateral load at the centre of gravity'),
    Field('torque_z', 'number', 'N*m', 'yaw torque of the load'),
    Field('y_a', 'number', 'm', 'predicted zero-power rest of position sensor A'),
    Field('y_b', 'number', 'm', 'predicted zero-power rest of position sensor B'),
    Field('y', 'number', 'm', 'predicted lateral rest of the centre of gravity'),
    Field('psi', 'number', 'rad', 'predicted yaw rest'),
    Field('model', 'string', '', 'nonlinear (the rest of the nonlinear plant, once the load '
          'holds) or linear (the linear model: while the load changes, or where the '
          'nonlinear plant has no rest)'),
), 'where the platform settles at zero coil power under the load being applied '
   '(maglev_plant.statics), one per decimated load')

LIMITS = ViewChannel('view/limits', 'Limits', (
    SAMPLE_TIME,
    Field('dv_max', 'number', 'V', 'largest differential command (the supply less the '
          'bias: the saturation of each command)'),
    Field('dv_min', 'number', 'V', 'smallest differential command'),
    Field('supply_voltage', 'number', 'V', 'amplifier supply'),
    Field('stop', 'number', 'm', 'lateral stop: the platform touches down beyond it'),
), 'the limits the commands and positions are drawn against, one per decimated command')

TIMING = ViewChannel('view/timing', 'Timing', (
    Field('stamp', 'number', 's', 'stamp of the diagnostics message (sim time)'),
), 'every node\'s numeric diagnostics by node name: plant_sim.latency_p99_us, '
   'controller.cpu_percent, ...; one per /diagnostics message (its level as "level": '
   '0 OK, 1 WARN, 2 ERROR, 3 STALE)', open_fields=True)

CONTEXT = ViewChannel('view/context', 'RunContext', (
    Field('rig_name', 'string', '', 'the rig'), Field('rig_digest', 'string', '', 'its digest'),
    Field('scenario_name', 'string', '', 'the load scenario'),
    Field('mode', 'string', '', 'lockstep or realtime'),
    Field('plant', 'string', '', 'sim or hardware'),
    Field('rate_hz', 'string', 'Hz', 'loop rate'),
    Field('view_rate_hz', 'number', 'Hz', 'the rate the viewer serves per-sample topics at'),
), 'the run being shown (the run folder\'s context, as in the bag\'s metadata), once a '
   'second', open_fields=False)

VIEW_CHANNELS = (ZERO_POWER, LIMITS, TIMING, CONTEXT)

# the diagnostics keys the shipped layout draws from view/timing (docs/interfaces.md)
TIMING_KEYS = ('latency_p50_us', 'latency_p99_us', 'latency_max_us', 'cpu_percent',
               'rate_hz', 'commands_late')


@cache
def ros2_schema(msgtype: str) -> str:
    """The ``ros2msg`` schema text of ``msgtype``, as a bag's MCAP carries it."""
    from maglev_tools.bag.columns import STORE
    return STORE.generate_msgdef(msgtype, ros_version=2)[0]


def json_schema_text(ch: ViewChannel) -> str:
    return json.dumps(ch.json_schema())
