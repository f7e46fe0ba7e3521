"""Command hold, command horizon and watchdog (no ROS), shared by the simulator, the
hardware driver and the board emulator.

During tick k (``[t_k, t_k+1)``) the plant applies the command that answers sample k-1: the
one-sample computation delay of the design. If it has not arrived (counted late), the plant
applies the controller's own prediction of it: the newest **command horizon**
(:mod:`maglev_controller.horizon`) whose base sample is at most ``HORIZON_LAG`` samples
older than the newest command and that reaches k-1, linearly interpolated between its points
(counted ``on_horizon``). The lag is allowed because the controller sends each command
before its horizon: a controller stopped between the two leaves its newest command without a
horizon, and the one before it is a far better guess than holding a voltage. Without one,
the newest older command is held. A command that never arrives is counted missing. The
watchdog trips when the newest command is ``max_age`` periods old or more and no horizon
covers the tick (so never before the horizon is used up; between a horizon's end and
``max_age`` its last point is held): the safe state is zero differential voltage, latched
until the node restarts (a platform that dropped onto its stops is not re-levitated
automatically).

A horizon may also carry the measurements its prediction expects at its points. Given a
:class:`~maglev_plant.horizon_feedback.HorizonFeedback` (the plant side's copy of the law's
gains) and this sample's measurement, a tick on the horizon applies the horizon's command
corrected by the deviation of the measurement from the expected one (counted
``corrected``): the designed loop, less its integral action, closed on the plant side."""
from __future__ import annotations

from collections import deque
from typing import NamedTuple

import numpy as np

# what a tick applied (``CommandHold.source``; the per-tick record, maglev_plant.appliedlog)
ON_TIME, HORIZON, HELD, ZERO, NOT_REPORTED = 0, 1, 2, 3, 4
APPLIED_KINDS = ('on_time', 'horizon', 'held', 'zero', 'not_reported')   # by code: held =
#   an older command or a horizon's last point; zero = no command yet, or the safe state;
#   not_reported = a board tick whose frame was lost, or a board that does not report it
STALE_SAMPLES = 20  # a command answering a sample this much older than the tick is dropped
KEEP_HORIZONS = 8   # the newest horizons kept: the one a tick needs may not be the newest
HORIZON_LAG = 2     # a horizon this many samples older than the newest command still covers


class _Horizon(NamedTuple):
    base: int                      # the sample it was predicted at
    offsets: np.ndarray            # (n,) sample offsets of its points
    dv: np.ndarray                 # (n, 2) V
    expected: np.ndarray | None    # (n, 4) the measurements it expects (None: not sent)


class CommandHold:
    """The hold of one plant side (see the module doc).

    Parameters
    ----------
    period_ns : int
        Sample period [ns].
    max_age : int
        Command age [periods] that trips the watchdog (no horizon covering the tick).
    feedback : HorizonFeedback, optional
        Corrects the horizon's commands by the measured deviation from its expectation
        (None: the horizon's commands as sent).
    """

    def __init__(self, period_ns: int, max_age: int, feedback=None) -> None:
        self.period_ns = period_ns
        self.max_age = max_age
        self.feedback = feedback
        self.corrected = 0           # ticks on the horizon whose command the feedback corrected
        self._fb_base: int | None = None   # the horizon the feedback's history belongs to
        self._used: _Horizon | None = None  # the horizon the newest tick ran on
        self._recent: dict[int, np.ndarray] = {}
        self.newest_k: int | None = None
        self.on_time = self.late = self.missing = self.stale = 0
        self.on_horizon = 0          # ticks that ran on a horizon point
        self.horizon_run = 0         # ticks in a row on the horizon, now
        self.horizon_longest = 0     # the longest such run [ticks]
        self._horizons: deque[_Horizon] = deque(maxlen=KEEP_HORIZONS)
        self.tripped = False
        self.tripped_at: int | None = None
        self.source = ZERO           # what the newest applied() used (ON_TIME, HORIZON, ...)

    def offer(self, stamp_ns: int, dv, now_k: int | None = None) -> bool:
        """A command answering the sample at ``stamp_ns`` arrived; False if stale: not newer
        than the newest, or (given the current tick ``now_k``) more than ``STALE_SAMPLES``
        old, as after a stall of the computer side that answered a backlog."""
        k = int(round(stamp_ns / self.period_ns))
        if (self.newest_k is not None and k <= self.newest_k) or (
                now_k is not None and k < now_k - STALE_SAMPLES):
            self.stale += 1
            return False
        if self.newest_k is not None:
            self.missing += k - self.newest_k - 1
        self.newest_k = k
        self._recent[k] = np.asarray(dv, dtype=float)
        for old in [j for j in self._recent if j < k - self.max_age - 2]:
            del self._recent[old]
        return True

    def offer_horizon(self, stamp_ns: int, offsets, dv, expected=None) -> bool:
        """The controller's predicted answers to samples ``base + offsets`` (ascending
        sample offsets ≥ 1; ``dv`` (n, 2) [V]), predicted at the sample ``stamp_ns``, and
        optionally the measurements it expects at those samples (``expected`` (n, 4),
        ``[Δi_a, Δi_b, y_a, y_b]`` [A, m]; None: none sent). False if older than the
        horizon held (kept: the newer one). A non-finite expectation (the controller's safe
        state, offline) is none: there is nothing to follow."""
        k = int(round(stamp_ns / self.period_ns))
        if self._horizons and k <= self._horizons[-1].base:
            return False
        offs = np.asarray(offsets, dtype=np.int64)
        if expected is not None:
            expected = np.asarray(expected, dtype=float).reshape(len(offs), 4)
            if not np.isfinite(expected).all():
                expected = None
        self._horizons.append(_Horizon(k, offs, np.asarray(dv, dtype=float).reshape(-1, 2),
                                       expected))
        return True

    def has(self, k: int) -> bool:
        """True once the command answering sample k arrived."""
        return self.newest_k is not None and self.newest_k >= k

    def applied(self, k: int, measured=None) -> np.ndarray:
        """Voltages to hold during tick k; :attr:`source` says which kind they are.
        ``measured``: sample k's ``[Δi_a, Δi_b, y_a, y_b]`` [A, m] for the feedback (None:
        no correction this tick)."""
        dv = self._applied(k)
        fb, used = self.feedback, self._used
        if fb is None:
            return dv
        if used is None or used.expected is None or measured is None:
            if self._fb_base is not None:
                fb.reset()
                self._fb_base = None
            return dv
        if used.base != self._fb_base:          # another horizon: its own deviation
            fb.reset()
            self._fb_base = used.base
        self.corrected += 1
        return fb.corrected(dv, measured, used.offsets, used.expected, k - used.base)

    def _applied(self, k: int) -> np.ndarray:
        self._used = None
        if self.tripped or k == 0:
            self.horizon_run = 0
            self.source = ZERO
            return np.zeros(2)
        target = k - 1
        older = [j for j in self._recent if j <= target]
        j = max(older) if older else None
        if j == target:
            self.on_time += 1
            self.horizon_run = 0
            self.source = ON_TIME
            return self._recent[j]
        if j is not None:
            self.late += 1
        horizon = self._horizon_for(target, j)
        if horizon is not None:
            base, offs, dv, _ = horizon
            o = target - base
            if 1 <= o <= offs[-1]:
                self.on_horizon += 1
                self.horizon_run += 1
                self.horizon_longest = max(self.horizon_longest, self.horizon_run)
                self.source = HORIZON
                self._used = horizon
                return interpolate(offs, dv, o)
        self.horizon_run = 0
        if (j is None and k > self.max_age) or (j is not None and target - j >= self.max_age):
            self._trip(k)
            self.source = ZERO
            return np.zeros(2)
        if horizon is not None:
            self.source = HELD
            return horizon.dv[-1]                  # past the horizon: its last point
        self.source = HELD if j is not None else ZERO
        return self._recent[j] if j is not None else np.zeros(2)

    def _horizon_for(self, target: int, newest: int | None):
        """The newest horizon predicted at or before ``target`` and at most
        ``HORIZON_LAG`` samples older than the newest command (``None`` if there is none,
        or it has no points)."""
        for h in reversed(self._horizons):
            if h.base <= target:
                if (newest is not None and h.base < newest - HORIZON_LAG) or not len(h.offsets):
                    return None
                return h
        return None

    def _trip(self, k: int) -> None:
        self.tripped, self.tripped_at = True, k


def interpolate(offs: np.ndarray, dv: np.ndarray, o: int) -> np.ndarray:
    """The horizon's value at sample offset ``o`` (1 <= o <= offs[-1]): linear between
    points, the first point held before it."""
    i = int(np.searchsorted(offs, o))
    if offs[i] == o or i == 0:
        return dv[i]
    w = (o - offs[i - 1]) / (offs[i] - offs[i - 1])
    return (1 - w) * dv[i - 1] + w * dv[i]


def parse_command_faults(specs: list[str], period: float) -> list[tuple[int, int]]:
    """``drop:START:DURATION`` [s] -> sample windows ``[k0, k1)`` whose answers are treated
    as missing; raises ValueError naming the spec and the fix."""
    out = []
    for spec in specs:
        parts = spec.split(':')
        try:
            if len(parts) != 3 or parts[0] != 'drop':
                raise ValueError
            start, dur = float(parts[1]), float(parts[2])
            if not (start >= 0 and dur > 0 and np.isfinite(start + dur)):
                raise ValueError
        except ValueError:
            raise ValueError(f'command_faults: {spec!r} is not drop:START:DURATION with '
                             f'START >= 0 and DURATION > 0 in seconds, e.g. drop:2.0:0.15'
                             ) from None
        out.append((int(round(start / period)), int(round((start + dur) / period))))
    return out
