"""What the plant applied at every tick, one byte per tick (no ROS).

The plant's counts on /diagnostics say how many ticks ran on time, on the horizon or on a
held command; this file says which ticks, so that the analysis can tell what the loop did
during each stall (docs/analysis.md, "Loop stalls"). Byte ``k`` of the file is the code
of tick ``k`` (:data:`maglev_plant.watchdog.APPLIED_KINDS`: 0 on time, 1 horizon,
2 held, 3 zero); the tick applies the command answering sample ``k - 1``. It is written
in blocks of ``flush_every`` ticks (appended, so a killed plant leaves all but the last
block) and lies in the run folder beside the bag (``APPLIED_FILE``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .watchdog import APPLIED_KINDS

APPLIED_FILE = 'applied.bin'


class AppliedLog:
    def __init__(self, path: str | Path, flush_every: int = 1000) -> None:
        self.path = Path(path)
        self.flush_every = flush_every
        self._buf = bytearray()
        self.path.write_bytes(b'')          # a new run: an empty record

    def add(self, code: int) -> None:
        """The code of the next tick."""
        self._buf.append(code)
        if len(self._buf) >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        if self._buf:
            with open(self.path, 'ab') as fh:
                fh.write(self._buf)
            self._buf.clear()


def read_applied(path: str | Path) -> np.ndarray:
    """The codes, by tick (uint8); codes outside :data:`APPLIED_KINDS` are refused."""
    codes = np.frombuffer(Path(path).read_bytes(), dtype=np.uint8)
    if codes.size and codes.max() >= len(APPLIED_KINDS):
        raise ValueError(f'{path}: code {int(codes.max())} is not one of {APPLIED_KINDS}')
    return codes


def applied_counts(codes: np.ndarray, first: int, last: int) -> dict[str, int]:
    """How many ticks ``first..last`` (inclusive) applied each kind (ticks past the record
    are not counted)."""
    part = codes[max(0, first):max(0, last + 1)]
    n = np.bincount(part, minlength=len(APPLIED_KINDS))
    return {kind: int(n[i]) for i, kind in enumerate(APPLIED_KINDS)}
