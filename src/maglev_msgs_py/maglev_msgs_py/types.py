"""Typed samples exchanged on the rig topics (plain dataclasses, SI units, no ROS)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Measurement:
    stamp_ns: int
    values: np.ndarray        # (6,) y_a, y_b [m], i_1..i_4 [A]

    def vector(self) -> np.ndarray:
        """[Δi_a, Δi_b, y_a, y_b] for the observer."""
        v = self.values
        return np.array([v[2] - v[3], v[4] - v[5], v[0], v[1]])


@dataclass
class StateEstimate:
    stamp_ns: int
    z: np.ndarray             # (8,) see contract.STATE_CHANNELS


@dataclass
class Innovation:
    stamp_ns: int
    values: np.ndarray        # (2,) m


@dataclass
class Command:
    stamp_ns: int
    dv: np.ndarray            # (2,) V


@dataclass
class CommandHorizon:
    stamp_ns: int             # the measurement answered (as the command's)
    offsets_ns: np.ndarray    # (n,) int: point j answers the sample at stamp + offsets_ns[j]
    dv: np.ndarray            # (n, 2) V: dv_a, dv_b
    # (n, 4) A, A, m, m: the measurements [Δi_a, Δi_b, y_a, y_b] the prediction expects at
    # the points (contract.HORIZON_EXPECTED_CHANNELS); None: not sent
    expected: np.ndarray | None = None

    def offsets(self, period_ns: int) -> np.ndarray:
        """The points' sample offsets (int, ascending, ≥ 1) at the loop period [ns].

        A read-only ``offsets_ns`` is a layout's shared times (a decoded message's, from
        its wire layout; a sender's own): its offsets are computed once per period and
        shared, read-only, by every horizon of that layout."""
        t = self.offsets_ns
        if t.flags.writeable:
            return np.rint(t / period_ns).astype(np.int64)
        key = (id(t), int(period_ns))
        hit = _LAYOUT_OFFSETS.get(key)
        if hit is not None and hit[0] is t:
            return hit[1]
        out = np.rint(t / period_ns).astype(np.int64)
        out.flags.writeable = False
        if len(_LAYOUT_OFFSETS) >= 64:        # layouts are few; never let it grow
            _LAYOUT_OFFSETS.clear()
        _LAYOUT_OFFSETS[key] = (t, out)       # the array is kept: its id stays its own
        return out


# (id of a read-only offsets_ns, period) -> (that array, its sample offsets)
_LAYOUT_OFFSETS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


@dataclass
class Load:
    stamp_ns: int
    force_y: float            # N, at the centre of gravity
    torque_z: float           # N*m


@dataclass
class Truth:
    stamp_ns: int
    x: np.ndarray             # (20,) contract.TRUTH_CHANNELS: the state, x, vx, the rail


@dataclass
class SensorStatus:
    stamp_ns: int
    invalid: np.ndarray       # (2,) bool: y_a, y_b reading not used at this sample
    fault: bool               # sensor fault declared (latched)
