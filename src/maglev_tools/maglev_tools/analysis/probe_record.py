"""A probing run's record per sample (no ROS): the controller's own command, the probe it
added, and whether the plant applied each answer on time; the input of `maglev response`
and `maglev identify`."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from maglev_msgs_py import contract as c
from maglev_plant.appliedlog import APPLIED_FILE, read_applied
from maglev_tools.analysis.response import Excitation, ResponseError, excitation

if TYPE_CHECKING:      # annotations only: the reader (rosbags) loads when a bag is read
    from maglev_tools.bag.read import BagData


@dataclass
class ProbeRecord:
    """A probing run's signals per sample from stamp 0: the controller's own command and
    the probe, (N, 2) [V] (NaN: no command recorded); the sample period [s]; whether each
    sample's answer was applied on time (N,), and where that came from."""

    own: np.ndarray
    probe: np.ndarray
    sample_s: float
    applied: np.ndarray
    source: str
    excitation: Excitation
    warnings: list[str] = field(default_factory=list)

    @property
    def period_ns(self) -> int:
        return int(round(self.sample_s * 1e9))

    @property
    def command(self) -> np.ndarray:
        """What the plant got: own + probe, (N, 2) [V]."""
        return self.own + self.probe


def probe_record(bag: BagData) -> ProbeRecord:
    """The command and probe of ``bag`` per sample (:class:`ProbeRecord`); what the plant
    applied on time from the run folder's applied.bin where it lies beside the bag (both
    plants write it), else every sample with a recorded command counts as applied."""
    if c.PROBE.name not in bag.columns or not len(bag.columns[c.PROBE.name].stamp_ns):
        raise ResponseError(f'{bag.path}: no probe messages; record a probing run, e.g. '
                            '`maglev run --duration 30 --param controller.probe_axes=a`')
    if c.COMMAND.name not in bag.columns:
        raise ResponseError(f'{bag.path}: no command messages')
    try:
        rate = float(bag.context['rate_hz'])
    except (KeyError, ValueError):
        raise ResponseError(f'{bag.path}: the bag context has no rate_hz (not a maglev run '
                            'bag?)') from None
    period_ns = int(round(1e9 / rate))
    cmd, probe = bag.columns[c.COMMAND.name], bag.columns[c.PROBE.name]
    n = int(np.rint(cmd.stamp_ns.max() / period_ns)) + 1
    u, r = cmd.per_sample(period_ns, n), probe.per_sample(period_ns, n)
    ex = excitation(r)
    applied = ~np.isnan(u).any(axis=1) & ~ex.deviant(r)     # clipped: not the probe
    r = ex.fill(r)
    path = Path(bag.path).parent / APPLIED_FILE
    source = 'the recorded commands (no applied.bin beside the bag)'
    if path.exists():
        applied &= read_applied(path).answered_on_time(n)
        source = f'{path}'
    return ProbeRecord(u - r, r, 1.0 / rate, applied, source, ex)
