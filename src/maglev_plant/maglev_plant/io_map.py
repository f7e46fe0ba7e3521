"""The I/O board's channel mapping and converter offsets (the rig file's ``io`` section).

The board sends six converter channels; which signal is on which channel, and the count a
channel reads at zero signal, are wiring and calibration facts of one rig. The hardware
driver applies :meth:`IoMap.to_signals` before the sensor calibration (K_s, R_s: the
``sensors`` section); the board emulator applies :meth:`IoMap.to_channels` so it is wired
like the board. Optional in the rig file: by default signals are on channels 0..5 in the
order y_a, y_b, i_1, i_2, i_3, i_4, with zero offsets.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

SIGNALS = ('y_a', 'y_b', 'i_1', 'i_2', 'i_3', 'i_4')


@dataclass(frozen=True)
class IoMap:
    channels: tuple[str, ...] = SIGNALS        # signal on converter channel 0..5
    offsets: tuple[int, ...] = (0,) * 6        # counts at zero signal, per channel

    @property
    def _index(self) -> np.ndarray:
        """Converter channel of each signal (in SIGNALS order)."""
        return np.array([self.channels.index(s) for s in SIGNALS])

    def to_signals(self, channel_counts) -> np.ndarray:
        """Counts per signal (SIGNALS order), offsets removed, from the board's channels."""
        c = np.asarray(channel_counts, dtype=np.int64)
        idx = self._index
        return c[idx] - np.asarray(self.offsets, dtype=np.int64)[idx]

    def to_channels(self, signal_counts) -> np.ndarray:
        """What the board's converters read for the given signal counts."""
        out = np.empty(6, dtype=np.int64)
        out[self._index] = np.asarray(signal_counts, dtype=np.int64)
        return out + np.asarray(self.offsets, dtype=np.int64)

    def to_dict(self) -> dict[str, Any]:
        return {'channels': list(self.channels), 'offsets': list(self.offsets)}


def parse_io(raw: Any, source: str, error: type[Exception]) -> IoMap:
    """Validate the ``io`` section (None: the default wiring)."""
    if raw is None:
        return IoMap()
    if not isinstance(raw, dict):
        raise error(f'{source}: io must be a mapping with channels and offsets')
    extra = set(raw) - {'channels', 'offsets'}
    if extra:
        raise error(f'{source}: io: unknown field(s) {sorted(extra)}; allowed: channels, offsets')
    ch = raw.get('channels', list(SIGNALS))
    if not isinstance(ch, list) or sorted(map(str, ch)) != sorted(SIGNALS):
        raise error(f'{source}: io.channels = {ch!r}: list each of {", ".join(SIGNALS)} once, '
                    f'in the order of the converter channels 0..5')
    off = raw.get('offsets', [0] * 6)
    if (not isinstance(off, list) or len(off) != 6
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in off)):
        raise error(f'{source}: io.offsets = {off!r}: six integers, the counts each converter '
                    f'channel reads at zero signal')
    return IoMap(tuple(map(str, ch)), tuple(off))
