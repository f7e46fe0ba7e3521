"""What a bag reading gives (no ROS, no reader): the type store, the error and one topic as
columns. Its own module so that the readers (bagread, decode, direct) all import it and
none of them imports another's caller."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)


class BagError(ValueError):
    """A bag is missing, unreadable or lacks what the analysis needs."""


@dataclass
class Columns:
    """One topic as columns: receive time, header stamp and the named channels; the send
    time where the reader has it (the direct MCAP path), else None."""

    topic: str
    names: tuple[str, ...]
    receive_ns: np.ndarray
    stamp_ns: np.ndarray
    values: np.ndarray          # (N, len(names))
    send_ns: np.ndarray | None = None

    def select(self, mask: np.ndarray) -> Columns:
        """The rows where ``mask`` is true (or at the indices it lists)."""
        return Columns(self.topic, self.names, self.receive_ns[mask], self.stamp_ns[mask],
                       self.values[mask], None if self.send_ns is None else self.send_ns[mask])

    def per_sample(self, period_ns: int, n: int) -> np.ndarray:
        """The values by sample index (stamp / ``period_ns``) 0..n-1, (n, channels); NaN
        where no message was recorded (a re-sent duplicate has the same values)."""
        out = np.full((n, self.values.shape[1]), np.nan)
        k = np.rint(self.stamp_ns / period_ns).astype(np.int64)
        ok = (k >= 0) & (k < n)
        out[k[ok]] = self.values[ok]
        return out

    def col(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]
