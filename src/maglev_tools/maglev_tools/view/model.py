"""What the viewer sends for each message it takes (imports no ROS): decimation by sample
stamp, and the viewer's own records (:mod:`.channels`) derived from the rig's topics.
The live viewer and the replay of a bag both feed it; time and bytes come as arguments."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from maglev_msgs_py import contract as c
from maglev_plant.rig import Rig
from maglev_plant.statics import RestPredictor
from maglev_tools.bag.topics import deserializer
from maglev_tools.bag.write import header_stamp_ns
from maglev_tools.view.channels import (
    CONTEXT,
    LIMITS,
    PASS_THROUGH,
    TIMING,
    ZERO_POWER,
    PassThrough,
)

NS = 1_000_000_000


@dataclass(frozen=True)
class Record:
    """One message for a viewer channel: ``channel`` its full name, ``data`` CDR bytes
    (a passed-through topic) or a dict (a viewer channel, JSON), ``log_ns`` the time it
    was received [ns, wall clock]."""

    channel: str
    data: bytes | dict[str, Any]
    log_ns: int


class Decimator:
    """Keeps one message per ``period_ns`` of sample time: the first at or after each
    multiple of the period, so every run and every replay of a bag keeps the same samples.
    A stamp far behind the last one kept (a plant restarted) starts over."""

    def __init__(self, period_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError(f'period_ns = {period_ns}: must be positive')
        self.period = period_ns
        self.next = None

    def __call__(self, stamp_ns: int) -> bool:
        if self.next is not None and self.next - 2 * self.period <= stamp_ns < self.next:
            return False
        self.next = (stamp_ns // self.period + 1) * self.period
        return True


class ViewModel:
    """The viewer's records for the messages of one rig in ``namespace``.

    ``dv_limit`` [V]: the command saturation (the gains file's; None: the rig's);
    ``rate_hz``: how often per second of sample time a per-sample topic is passed on;
    ``context``: the run context (strings), sent by :meth:`context`; ``passed``: the rig
    topics passed through (:func:`~maglev_tools.view.channels.pass_through`; the others'
    messages give no record)."""

    def __init__(self, rig: Rig, rate_hz: float = 50.0, namespace: str = c.DEFAULT_NAMESPACE,
                 dv_limit: float | None = None, context: dict[str, str] | None = None,
                 passed: tuple[PassThrough, ...] = PASS_THROUGH) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f'rate_hz = {rate_hz!r}: give a positive rate [Hz], e.g. 50')
        self.rig, self.rate_hz = rig, float(rate_hz)
        self.dv_limit = float(rig.dv_limit if dv_limit is None else dv_limit)
        self.names = {p.topic.name: p.name(namespace) for p in passed}
        period = max(1, int(round(NS / rate_hz)))
        self.decimate = {p.topic.name: Decimator(period) for p in passed if not p.every}
        self.own = {ch: ch.resolved(namespace) for ch in (ZERO_POWER, LIMITS, TIMING, CONTEXT)}
        self.predict = RestPredictor(rig)
        self._load = deserializer(c.LOAD.name, c.LOAD.msgtype)
        self._diag = deserializer(c.DIAGNOSTICS.name, c.DIAGNOSTICS.msgtype)
        self._last_load: tuple[float, float] | None = None
        self.context_values = {**(context or {}), 'view_rate_hz': self.rate_hz}
        self.taken = 0          # messages given to take()
        self.sent = 0           # records made
        self.undecodable = 0    # messages whose bytes did not decode (skipped, counted)

    def take(self, key: str, raw: bytes, log_ns: int) -> list[Record]:
        """The records for one message of contract topic ``key`` (its relative name, or
        '/diagnostics'), received at ``log_ns``: none if decimated away."""
        self.taken += 1
        if key not in self.names:
            return []
        try:
            if key in self.decimate and not self.decimate[key](header_stamp_ns(raw)):
                return []
            out = [Record(self.names[key], raw, log_ns)]
            if key == c.LOAD.name:
                out += self._zero_power(raw, log_ns)
            elif key == c.COMMAND.name:
                out.append(self._limits(header_stamp_ns(raw), log_ns))
            elif key == c.DIAGNOSTICS.name:
                out.append(self._timing(raw, log_ns))
        except Exception:       # bytes that are not the topic's message: skip, count
            self.undecodable += 1
            return []
        self.sent += len(out)
        return out

    def context(self, log_ns: int) -> Record:
        """The run context record (the viewer sends it once a second)."""
        self.sent += 1
        return Record(self.own[CONTEXT], dict(self.context_values), log_ns)

    def _zero_power(self, raw: bytes, log_ns: int) -> list[Record]:
        stamp, w = self._load(raw)
        if not (math.isfinite(w[0]) and math.isfinite(w[1])):
            return []                  # off the contract: the plant refuses it too
        load = (float(w[0]), float(w[1]))
        # the nonlinear rest (a few ms) once the load holds; the linear one while it moves
        p = self.predict(*load) if load == self._last_load else self.predict.linear(*load)
        self._last_load = load
        return [Record(self.own[ZERO_POWER], {
            'sample_time': stamp / NS, 'force_y': load[0], 'torque_z': load[1],
            'y_a': p.y_a, 'y_b': p.y_b, 'y': p.y, 'psi': p.psi, 'model': p.model}, log_ns)]

    def _limits(self, stamp: int, log_ns: int) -> Record:
        return Record(self.own[LIMITS], {
            'sample_time': stamp / NS, 'dv_max': self.dv_limit, 'dv_min': -self.dv_limit,
            'supply_voltage': float(self.rig.amplifier.supply_voltage),
            'stop': float(self.rig.stops.lateral)}, log_ns)

    def _timing(self, raw: bytes, log_ns: int) -> Record:
        stamp, statuses = self._diag(raw)
        out: dict[str, Any] = {'stamp': stamp / NS}
        for st in statuses:
            node = st['name'].rsplit('/', 1)[-1]
            values = {'level': float(st['level'])}
            for k, v in st['values'].items():
                number = _number(v)
                if number is not None:
                    values[k] = number
            out[node] = values
        return Record(self.own[TIMING], out, log_ns)


def _number(text: str) -> float | None:
    """A diagnostics value as a number (yes/no/true/false as 1/0); None if it is none."""
    low = text.strip().lower()
    if low in ('yes', 'true'):
        return 1.0
    if low in ('no', 'false'):
        return 0.0
    try:
        x = float(low)
    except ValueError:
        return None
    return x if math.isfinite(x) else None
