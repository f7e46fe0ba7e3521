"""What the plant applied at every tick, one byte per tick (no ROS).

The plant's counts on /diagnostics say how many ticks ran on time, on the horizon or on a
held command; this file says which ticks, so that the analysis can tell what the loop did
during each stall (docs/analysis.md, "Loop stalls"). The simulator writes it from its own
command hold; the hardware driver from what the board reports in each measurement frame
(docs/io-protocol.md, ``applied``).

Format: a 16-byte header (``b'MLAP'``, uint8 version 1, 3 bytes 0, int64 little-endian
``first``: the tick of the first code), then one byte per tick from ``first`` on: the code
of :data:`maglev_plant.watchdog.APPLIED_KINDS` (0 on time, 1 horizon, 2 held, 3 zero,
4 not reported). Tick ``k`` applies the command answering sample ``k - 1``; ticks are
numbered as the samples' stamps (stamp / period), so a board whose numbers start far from
0 still writes a small file. Files of earlier versions have no header (``first`` = 0).
Written in blocks of ``flush_every`` ticks (appended, so a killed plant leaves all but the
last block); it lies in the run folder beside the bag (``APPLIED_FILE``).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .watchdog import APPLIED_KINDS, NOT_REPORTED

APPLIED_FILE = 'applied.bin'
_HEADER = struct.Struct('<4sB3xq')
_MAGIC, _VERSION = b'MLAP', 1


class AppliedLog:
    """Writes the per-tick codes; :meth:`put` by tick (gaps: not reported), :meth:`add`
    for the next tick."""

    def __init__(self, path: str | Path, flush_every: int = 1000) -> None:
        self.path = Path(path)
        self.flush_every = flush_every
        self._buf = bytearray()
        self.next: int | None = None          # the tick the next code is for
        self.path.write_bytes(b'')            # a new run: an empty record

    def put(self, k: int, code: int) -> None:
        """The code of tick ``k``; ticks skipped since the last one are not reported, a
        tick already written is ignored."""
        if self.next is None:
            self.next = k
            with open(self.path, 'ab') as fh:
                fh.write(_HEADER.pack(_MAGIC, _VERSION, k))
        if k < self.next:
            return
        self._buf.extend(bytes([NOT_REPORTED]) * (k - self.next))
        self._buf.append(code)
        self.next = k + 1
        if len(self._buf) >= self.flush_every:
            self.flush()

    def add(self, code: int) -> None:
        """The code of the next tick (from tick 0)."""
        self.put(0 if self.next is None else self.next, code)

    def flush(self) -> None:
        if self._buf:
            with open(self.path, 'ab') as fh:
                fh.write(self._buf)
            self._buf.clear()


@dataclass(frozen=True)
class AppliedRecord:
    """The codes of ticks ``first`` … ``first + len(codes) − 1``."""

    first: int
    codes: np.ndarray          # uint8, one per tick

    def counts(self, first: int, last: int) -> dict[str, int]:
        """How many ticks ``first..last`` (inclusive) applied each kind (ticks outside the
        record are not counted)."""
        lo, hi = max(0, first - self.first), max(0, last + 1 - self.first)
        n = np.bincount(self.codes[lo:hi], minlength=len(APPLIED_KINDS))
        return {kind: int(n[i]) for i, kind in enumerate(APPLIED_KINDS)}

    def answered_on_time(self, n: int) -> np.ndarray:
        """(n,) bool: whether the answer to sample ``j`` (applied at tick ``j + 1``) was
        applied on time, for samples 0..n-1; False where the record has no tick."""
        out = np.zeros(n, bool)
        j = np.arange(n)
        idx = j + 1 - self.first
        ok = (idx >= 0) & (idx < len(self.codes))
        out[ok] = self.codes[idx[ok]] == APPLIED_KINDS.index('on_time')
        return out

    def totals(self) -> dict[str, int]:
        """How many ticks of the whole record applied each kind."""
        return self.counts(self.first, self.first + len(self.codes) - 1)


def read_applied(path: str | Path) -> AppliedRecord:
    """The record of a file; codes outside :data:`APPLIED_KINDS` are refused."""
    data = Path(path).read_bytes()
    first, body = 0, data
    if data[:4] == _MAGIC:
        if len(data) < _HEADER.size:
            raise ValueError(f'{path}: a header of {len(data)} bytes, expected {_HEADER.size}')
        _, version, first = _HEADER.unpack_from(data)
        if version != _VERSION:
            raise ValueError(f'{path}: applied record version {version}, expected {_VERSION}')
        body = data[_HEADER.size:]
    codes = np.frombuffer(body, dtype=np.uint8)
    if codes.size and codes.max() >= len(APPLIED_KINDS):
        raise ValueError(f'{path}: code {int(codes.max())} is not one of {APPLIED_KINDS}')
    return AppliedRecord(int(first), codes)
